"""The robots registered by name: ``planar``, ``planar_two_arm``, ``panda``, ``icub``."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from wbc.robots import _floating_builder, _icub, _icub_standing, _panda, _planar
from wbc.robots._args import as_int
from wbc.robots._floating import FloatingBaseModel
from wbc.robots._model import RobotModel
from wbc.robots._robot import Robot, register


def _planar_robot(
    name: str,
    tree: _planar.PlanarTree,
    ee_frames: tuple[str, ...],
    q_home: np.ndarray,
    description: str,
) -> Robot:
    model = RobotModel(_planar.build_pinocchio(tree), name=name)
    xml = _planar.build_mjcf(tree)
    return Robot(
        name=name,
        model=model,
        ee_frames=ee_frames,
        task_frames=ee_frames + tuple(f for f in tree.tips if f not in ee_frames),
        q_home=q_home,
        description=description,
        _spec_factory=lambda: mujoco.MjSpec.from_string(xml),
    )


@register("planar")
def planar(*, n_links: int = 7) -> Robot:
    """A serial planar arm of ``n_links`` 1 m links in the vertical x-y plane (y up).

    Joints ``joint1..n`` (revolute about z), bodies ``link1..n``, end effector ``"ee"`` at the
    tip of the last link. At q = 0 the arm lies along +x; the home pose points the first link
    up and curls the others by -0.3 rad each.
    """
    n = as_int("n_links", n_links, minimum=1)  # True is not one link
    q_home = np.full(n, -0.3)
    q_home[0] = math.pi / 2
    return _planar_robot(
        "planar",
        _planar.chain(n),
        ("ee",),
        q_home,
        f"{n}-link planar arm (Sec. V-A): 1 m, 1 kg links, gravity along -y.",
    )


@register("planar_two_arm")
def planar_two_arm() -> Robot:
    """The 13-DoF planar robot of Sec. V-B/C: a 3-link torso and two 5-link arms.

    The torso rises from a fixed base at the origin along +y; ``"hip"`` is its top (3 m high
    at q = 0), where both arms are attached. Frames ``"left_hand"`` and ``"right_hand"`` are
    the arms' tips; at q = 0 the left arm points along -x and the right arm along +x.
    Joint order: ``torso_joint1..3``, ``left_joint1..5``, ``right_joint1..5``.
    """
    q_torso = [0.3, -0.6, 0.3]
    q_left = [0.5, 0.3, 0.3, 0.3, 0.3]
    q_right = [-0.5, -0.3, -0.3, -0.3, -0.3]
    return _planar_robot(
        "planar_two_arm",
        _planar.two_arm(),
        ("left_hand", "right_hand"),
        np.array(q_torso + q_left + q_right),
        "13-DoF planar two-arm robot (Sec. V-B/C): 3-link torso, two 5-link arms, 1 m and "
        "1 kg links, gravity along -y.",
    )


@register("panda")
def panda() -> Robot:
    """Franka Emika Panda (7 DoF, fingers locked closed) on a table; end effector
    ``"panda_hand_tcp"`` (between the fingertips, 0.1034 m beyond the hand)."""
    model = RobotModel(_panda.build_pinocchio(), name="panda")
    joint_names, tau_max = model.joint_names, model.tau_max
    return Robot(
        name="panda",
        model=model,
        ee_frames=(_panda.EE_FRAME,),
        task_frames=_panda.TASK_FRAMES,
        q_home=_panda.Q_HOME.copy(),
        description="Franka Emika Panda from example-robot-data, fingers locked, base at the "
        "origin on a table top (z = 0), gravity along -z.",
        _spec_factory=lambda: _panda.build_spec(joint_names, tau_max),
    )


@register("icub")
def icub() -> Robot:
    """The iCub humanoid (17 DoF: torso and both arms; legs and neck locked), base fixed at
    the hip; end effectors ``"l_gripper"`` and ``"r_gripper"`` (the palms)."""
    model = RobotModel(_icub.build_pinocchio(), name="icub")
    joint_names, tau_max = model.joint_names, model.tau_max
    return Robot(
        name="icub",
        model=model,
        ee_frames=_icub.EE_FRAMES,
        task_frames=_icub.TASK_FRAMES,
        q_home=_icub.Q_HOME.copy(),
        description="iCub from example-robot-data, upper body (torso and arms, 17 DoF), base "
        f"fixed at the hip {_icub.HIP_HEIGHT} m above the floor, facing +x, a table in front; "
        "inertias repaired, primitive geometry in MuJoCo; gravity along -z.",
        _spec_factory=lambda: _icub.build_spec(joint_names, tau_max),
    )


@register("icub_standing")
def icub_standing() -> Robot:
    """The iCub standing on its feet (floating base, nv = 35: the base 6, legs 12, torso 3,
    arms 14; neck locked), soles as boxes on the floor, the V-D table in front; contact
    surfaces ``"l_sole"``, ``"r_sole"`` (four corner frames each), ``"l_hand"``, ``"r_hand"``
    (the palm frames ``l_gripper``, ``r_gripper``)."""
    model = FloatingBaseModel(_icub_standing.build_pinocchio(), name="icub_standing")
    joint_names, tau_max = model.actuated_joint_names, model.tau_max[model.n_base :]
    return Robot(
        name="icub_standing",
        model=model,
        ee_frames=_icub.EE_FRAMES,
        task_frames=_icub_standing.TASK_FRAMES,
        q_home=_icub_standing.q_home(),
        description="iCub from example-robot-data standing on the floor: free-flyer base, "
        "legs, torso and arms (29 actuated joints, neck locked), box soles, the V-D table in "
        "front; inertias repaired as for icub; gravity along -z.",
        _spec_factory=lambda: _icub_standing.build_spec(joint_names, tau_max),
        contact_frames=_icub_standing.contact_surfaces(),
    )


@register("g1")
def g1() -> Robot:
    """The Unitree G1 humanoid (floating base, 29 actuated joints), standing on the floor;
    end effectors ``"left_rubber_hand"``, ``"right_rubber_hand"``; contact surfaces
    ``"left_foot"``, ``"right_foot"`` (four points each)."""
    return _floating_builder.g1_robot()
