"""Planar robots in the vertical x-y plane, built for Pinocchio and MuJoCo from one description.

Every link is a uniform solid cylinder along its local x axis, of length ``LINK_LENGTH``,
radius ``LINK_RADIUS`` and mass ``LINK_MASS``, turning about a revolute joint on the world z
axis at its start. The world y axis points up; gravity is ``-GRAVITY`` along y in both models.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc.robots._pin import pin

LINK_LENGTH = 1.0  # [m]
LINK_RADIUS = 0.05  # [m]
LINK_MASS = 1.0  # [kg]
VISUAL_RADIUS = 0.08  # [m], of the drawn capsules (drawing only: no mass, no contacts)
GRAVITY = 9.81  # [m/s^2]
TIMESTEP = 0.001  # [s], MuJoCo integration step


@dataclass(frozen=True)
class Link:
    """One link of a planar tree.

    ``parent`` is the index of the parent link (-1: the fixed base at the world origin); the
    joint sits at the parent's tip (or at the origin), turned by ``angle`` [rad] about z from
    the parent's axis (or from the world x axis).
    """

    body: str
    joint: str
    parent: int
    angle: float = 0.0
    length: float = LINK_LENGTH
    mass: float = LINK_MASS
    radius: float = LINK_RADIUS


@dataclass(frozen=True)
class PlanarTree:
    """Links (parents before children) and the named frames at link tips."""

    name: str
    links: tuple[Link, ...]
    tips: dict[str, int]  # frame name -> index of the link whose tip it is
    camera_center: tuple[float, float]  # [m], where the default camera looks in the plane
    camera_distance: float  # [m], from the plane


def rod_inertia(mass: float, length: float, radius: float) -> np.ndarray:
    """Principal inertia (3,) [kg m^2] about the centre of a solid cylinder along x."""
    axial = 0.5 * mass * radius**2
    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    return np.array([axial, transverse, transverse])


def chain(n_links: int) -> PlanarTree:
    """The ``planar`` robot: a serial chain of ``n_links`` links along x at q = 0."""
    links = tuple(
        Link(body=f"link{i + 1}", joint=f"joint{i + 1}", parent=i - 1) for i in range(n_links)
    )
    reach = n_links * LINK_LENGTH
    return PlanarTree(
        name="planar",
        links=links,
        tips={"ee": n_links - 1},
        camera_center=(0.0, 0.0),
        camera_distance=2.0 * reach + 1.0,
    )


def two_arm(n_torso: int = 3, n_arm: int = 5) -> PlanarTree:
    """The ``planar_two_arm`` robot: a torso up the y axis and two arms at its top.

    At q = 0 the torso points up (+y), the right arm along +x and the left arm along -x.
    """
    links: list[Link] = []
    for i in range(n_torso):
        angle = math.pi / 2 if i == 0 else 0.0
        links.append(Link(f"torso_link{i + 1}", f"torso_joint{i + 1}", i - 1, angle))
    top = n_torso - 1
    tips = {"hip": top}
    for side, angle in (("left", math.pi / 2), ("right", -math.pi / 2)):
        first = len(links)
        for i in range(n_arm):
            parent = top if i == 0 else first + i - 1
            links.append(
                Link(
                    f"{side}_link{i + 1}", f"{side}_joint{i + 1}", parent, angle if i == 0 else 0.0
                )
            )
        tips[f"{side}_hand"] = len(links) - 1
    height = n_torso * LINK_LENGTH
    return PlanarTree(
        name="planar_two_arm",
        links=tuple(links),
        tips=tips,
        camera_center=(0.0, 0.5 * height + 1.0),
        camera_distance=1.8 * (height + n_arm * LINK_LENGTH),
    )


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def build_pinocchio(tree: PlanarTree) -> pin.Model:
    """The Pinocchio model of a planar tree.

    Frames: a JOINT frame per joint, a BODY frame per link (named as the MuJoCo body, at the
    joint) and an OP_FRAME per tip.
    """
    model = pin.Model()
    model.name = tree.name
    model.gravity = pin.Motion(np.array([0.0, -GRAVITY, 0.0]), np.zeros(3))
    jids: list[int] = []
    fids: list[int] = []
    for link in tree.links:
        if link.parent < 0:
            parent_jid, offset = 0, np.zeros(3)
        else:
            parent = tree.links[link.parent]
            parent_jid, offset = jids[link.parent], np.array([parent.length, 0.0, 0.0])
        placement = pin.SE3(_rot_z(link.angle), offset)
        jid = model.addJoint(parent_jid, pin.JointModelRZ(), placement, link.joint)
        jframe = model.addJointFrame(jid, -1)
        inertia = pin.Inertia(
            link.mass,
            np.array([0.5 * link.length, 0.0, 0.0]),
            np.diag(rod_inertia(link.mass, link.length, link.radius)),
        )
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        fids.append(model.addBodyFrame(link.body, jid, pin.SE3.Identity(), jframe))
        jids.append(jid)
    for name, idx in tree.tips.items():
        link = tree.links[idx]
        tip = pin.SE3(np.eye(3), np.array([link.length, 0.0, 0.0]))
        model.addFrame(pin.Frame(name, jids[idx], fids[idx], tip, pin.FrameType.OP_FRAME))
    return model


def _f(x: float) -> str:
    return repr(float(x))


def build_mjcf(tree: PlanarTree) -> str:
    """The MJCF text of a planar tree: the same links, joints and tip sites (no contacts)."""
    children: dict[int, list[int]] = {}
    for i, link in enumerate(tree.links):
        children.setdefault(link.parent, []).append(i)
    tip_of: dict[int, list[str]] = {}
    for name, idx in tree.tips.items():
        tip_of.setdefault(idx, []).append(name)

    def body(i: int, indent: str) -> list[str]:
        link = tree.links[i]
        x = 0.0 if link.parent < 0 else tree.links[link.parent].length
        half = 0.5 * link.angle
        quat = f"{_f(math.cos(half))} 0 0 {_f(math.sin(half))}"
        inertia = " ".join(_f(v) for v in rod_inertia(link.mass, link.length, link.radius))
        lines = [
            f'{indent}<body name="{link.body}" pos="{_f(x)} 0 0" quat="{quat}">',
            f'{indent}  <joint name="{link.joint}" type="hinge" axis="0 0 1"/>',
            f'{indent}  <inertial pos="{_f(0.5 * link.length)} 0 0" mass="{_f(link.mass)}" '
            f'diaginertia="{inertia}"/>',
            f'{indent}  <geom name="{link.body}_rod" type="capsule" '
            f'fromto="0 0 0 {_f(link.length)} 0 0" size="{_f(VISUAL_RADIUS)}" '
            'rgba="0.35 0.55 0.85 1"/>',
            f'{indent}  <geom name="{link.body}_hub" type="cylinder" '
            f'size="{_f(1.5 * VISUAL_RADIUS)} {_f(1.2 * VISUAL_RADIUS)}" rgba="0.2 0.2 0.2 1"/>',
        ]
        for name in tip_of.get(i, []):
            lines.append(
                f'{indent}  <site name="{name}" pos="{_f(link.length)} 0 0" '
                f'size="{_f(1.6 * VISUAL_RADIUS)}" rgba="0.9 0.3 0.2 1"/>'
            )
        for c in children.get(i, []):
            lines += body(c, indent + "  ")
        lines.append(f"{indent}</body>")
        return lines

    cx, cy = tree.camera_center
    dist = tree.camera_distance
    xml = [
        f'<mujoco model="{tree.name}">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{_f(TIMESTEP)}" gravity="0 {_f(-GRAVITY)} 0" '
        'integrator="implicitfast"/>',
        "  <visual>",
        '    <global offwidth="1920" offheight="1080"/>',
        "  </visual>",
        "  <default>",
        '    <geom contype="0" conaffinity="0"/>',
        "  </default>",
        "  <worldbody>",
        f'    <light name="top" pos="{_f(cx)} {_f(cy)} {_f(dist)}" dir="0 0 -1" '
        'directional="true"/>',
        f'    <camera name="front" pos="{_f(cx)} {_f(cy)} {_f(dist)}" xyaxes="1 0 0 0 1 0" '
        'fovy="45"/>',
        '    <geom name="base" type="box" size="0.3 0.1 0.1" pos="0 -0.1 0" rgba="0.3 0.3 0.3 1"/>',
        f'    <geom name="backdrop" type="plane" size="{_f(dist)} {_f(dist)} 0.1" '
        f'pos="{_f(cx)} {_f(cy)} -0.5" rgba="0.85 0.87 0.9 1"/>',
    ]
    for root in children.get(-1, []):
        xml += body(root, "    ")
    xml += ["  </worldbody>", "  <actuator>"]
    for link in tree.links:
        xml.append(f'    <motor name="{link.joint}" joint="{link.joint}"/>')
    xml += ["  </actuator>", "</mujoco>"]
    return "\n".join(xml) + "\n"
