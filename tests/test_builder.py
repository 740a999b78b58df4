"""wbc.robots.robot_from_urdf / robot_from_mjcf / register_robot: your own robot.

The robots built here (example-robot-data's UR5 from its URDF and from an MJCF file, each
with and without locked joints; the xArm 7; a small MJCF arm whose inertias come from its
geoms) go through the parity checks of
tests/test_robots.py (Pinocchio against MuJoCo: frame positions and rotations, Jacobians,
drifts, centre of mass, mass matrix, nonlinear effects, inverse dynamics reproduced in
MuJoCo), imported from there and run on the ``case`` fixture below; then the recipe's own
promises (timestep, damping, motors, mesh look-up, registration, errors).
"""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest
from test_robots import (  # the parity suite, run here on the built robots
    Case,
    test_center_of_mass,
    test_frame_bias_is_jdot_qd,
    test_frame_jacobians,
    test_frame_positions_rotations_axes,
    test_inverse_dynamics_reproduces_acceleration_in_mujoco,
    test_joint_order_and_names,
    test_limits,
    test_mass_matrix_and_nonlinear_effects,
    test_no_damping_armature_friction,
    test_task_frames_are_sites,
    test_total_mass,
)

from wbc.errors import FileFormatError, InvalidInputError, UnknownNameError
from wbc.robots import (
    Robot,
    example_robot_data_dir,
    get_robot,
    register_robot,
    robot_from_mjcf,
    robot_from_urdf,
)
from wbc.robots._robot import _REGISTRY

PARITY = (
    test_center_of_mass,
    test_frame_bias_is_jdot_qd,
    test_frame_jacobians,
    test_frame_positions_rotations_axes,
    test_inverse_dynamics_reproduces_acceleration_in_mujoco,
    test_joint_order_and_names,
    test_limits,
    test_mass_matrix_and_nonlinear_effects,
    test_no_damping_armature_friction,
    test_task_frames_are_sites,
    test_total_mass,
)

UR5 = example_robot_data_dir() / "ur_description/urdf/ur5_robot.urdf"
XARM7 = example_robot_data_dir() / "xarm_description/urdf/xarm7.urdf"
UR5_HOME = [0.0, -1.2, 1.6, -1.9, -1.5708, 0.0]
# Frames of every kind: a link, a fixed link, a joint frame, a fixed joint's frame.
UR5_FRAMES = ("tool0", "ee_link", "wrist_3_joint", "ee_fixed_joint", "forearm_link")


def _ur5_mjcf(folder) -> str:
    """An MJCF file of the UR5 as a user might have it: converted by MuJoCo from the URDF,
    with a position servo, joint armature and damping, a keyframe (all replaced by the
    builder)."""
    robots = example_robot_data_dir()
    text = UR5.read_text().replace("package://example-robot-data/robots/", f"{robots}/")
    spec = mujoco.MjSpec.from_string(text)
    spec.compiler.discardvisual = True
    spec.compiler.fusestatic = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    for joint in spec.joints:
        joint.armature = 0.1
        joint.damping = np.array([0.5, 0.0, 0.0])
    act = spec.add_actuator(name="servo", target="elbow_joint", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=100.0)
    spec.add_key(name="home", qpos=UR5_HOME)
    path = folder / "ur5.xml"
    path.write_text(spec.to_xml())
    return str(path)


#: A two-link arm whose inertias come from its geoms (no <inertial>), with a site of its own.
GEOM_ARM = """<mujoco model="geom_arm">
  <worldbody>
    <body name="upper" pos="0 0 0.1">
      <joint name="shoulder" axis="0 1 0" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.05"/>
      <body name="lower" pos="0.5 0 0">
        <joint name="elbow" axis="0 1 0" range="-2 2"/>
        <geom type="box" size="0.1 0.05 0.05" pos="0.1 0 0"/>
        <site name="tip" pos="0.2 0 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module", autouse=True)
def registered(tmp_path_factory):
    """The test robots, registered by name for the parity suite's ``Case`` (and removed)."""
    folder = tmp_path_factory.mktemp("mjcf")
    mjcf = _ur5_mjcf(folder)
    (folder / "geom_arm.xml").write_text(GEOM_ARM)
    builders = {
        "test_ur5": lambda: robot_from_urdf(
            UR5, ee_frames="tool0", task_frames=UR5_FRAMES, q_home=UR5_HOME
        ),
        "test_ur5_locked": lambda: robot_from_urdf(
            UR5,
            ee_frames="tool0",
            task_frames=UR5_FRAMES,
            locked_joints={"wrist_3_joint": 0.7, "shoulder_pan_joint": -0.4},
        ),
        "test_ur5_mjcf": lambda: robot_from_mjcf(mjcf, ee_frames="tool0", task_frames=["ee_link"]),
        "test_ur5_mjcf_locked": lambda: robot_from_mjcf(
            mjcf, ee_frames="tool0", locked_joints={"wrist_3_joint": 0.7, "elbow_joint": 0.0}
        ),
        "test_xarm7": lambda: robot_from_urdf(XARM7),
        "test_geom_arm": lambda: robot_from_mjcf(folder / "geom_arm.xml", ee_frames="tip"),
    }
    for name, builder in builders.items():
        register_robot(name, builder, replace=True)
    yield mjcf
    for name in builders:
        _REGISTRY.pop(name, None)


CASES = [
    "test_ur5",
    "test_ur5_locked",
    "test_ur5_mjcf",
    "test_ur5_mjcf_locked",
    "test_xarm7",
    "test_geom_arm",
]


@pytest.fixture(scope="module", params=CASES)
def case(request, registered) -> Case:
    return Case(request.param, {})


# ------------------------------------------------------------------------------ the recipe


def test_the_built_robots(registered):
    ur5 = get_robot("test_ur5")
    assert isinstance(ur5, Robot) and ur5.name == "test_ur5"
    assert ur5.model.nv == 6 and ur5.ee_frame == "tool0"
    assert ur5.task_frames == UR5_FRAMES  # ee first, no duplicates
    np.testing.assert_array_equal(ur5.q_home, UR5_HOME)
    locked = get_robot("test_ur5_locked")
    assert locked.model.joint_names == ur5.model.joint_names[1:5]
    np.testing.assert_array_equal(locked.q_home, np.zeros(4))  # zero is within the limits
    # The locked joints at their values: the tool where the full arm puts it.
    q = np.array([-0.4, 0.3, -0.5, 0.2, 0.9, 0.7])
    ur5.model.update(q, np.zeros(6))
    locked.model.update(q[1:5], np.zeros(4))
    np.testing.assert_allclose(
        locked.model.frame_position("tool0"), ur5.model.frame_position("tool0"), atol=1e-12
    )
    np.testing.assert_allclose(
        locked.model.frame_rotation("tool0"), ur5.model.frame_rotation("tool0"), atol=1e-12
    )
    xarm = get_robot("test_xarm7")
    assert xarm.model.nv == 7 and xarm.ee_frame == "link_eef"  # the last link by default


def test_mjcf_actuators_and_joint_dynamics_are_replaced(registered):
    robot = get_robot("test_ur5_mjcf")
    m = robot.mj_model()
    assert m.nu == 6 and m.neq == 0
    assert m.nkey == 0 or not np.any(m.key_qpos)  # the file's keyframe is gone
    assert [m.actuator(i).name for i in range(m.nu)] == list(robot.joint_names)
    np.testing.assert_array_equal(m.actuator_gainprm[:, 0], np.ones(6))
    np.testing.assert_array_equal(m.actuator_biasprm, np.zeros_like(m.actuator_biasprm))
    assert not np.any(robot.model.pin_model.armature) and not np.any(m.dof_armature)
    np.testing.assert_allclose(m.opt.timestep, 0.002)  # the file's


def test_timestep_divides_the_control_step():
    robot = robot_from_urdf(UR5, timestep=0.002, dt=0.005, geometry="none")
    assert robot.mj_model().opt.timestep == pytest.approx(0.005 / 3)
    plant = robot.plant(0.005)
    assert plant.n_substeps == 3
    assert robot_from_urdf(
        UR5, timestep=0.002, dt=0.004, geometry="none"
    ).mj_model().opt.timestep == pytest.approx(0.002)


def test_damping_and_motors():
    robot = robot_from_urdf(UR5, damping=0.7, geometry="none", floor=None)
    m = robot.mj_model()
    np.testing.assert_array_equal(m.dof_damping, np.full(6, 0.7))
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 1], robot.model.tau_max)
    assert m.ngeom == 0  # no geometry, no floor
    for bad in (-1.0, True, "0.1", np.nan):
        with pytest.raises(InvalidInputError) as info:
            robot_from_urdf(UR5, damping=bad)
        assert info.value.param == "damping"
    for key, bad in (("dt", True), ("timestep", "0.002"), ("timestep", 0.0), ("floor", True)):
        with pytest.raises(InvalidInputError) as info:
            robot_from_urdf(UR5, **{key: bad})
        assert info.value.param == key


def test_gravity_compensation_holds_the_built_robot_still(registered):
    """Contacts and limits on: tau = h(q, qd) each step keeps the UR5 at its home pose."""
    robot = get_robot("test_ur5")
    plant = robot.plant(dt=0.01)
    assert plant.contacts() == []
    for _ in range(20):
        robot.model.update(plant.q, plant.qd)
        plant.step(robot.model.nonlinear_effects())
    assert np.abs(plant.q - robot.q_home).max() < 1e-8


def test_mesh_packages_are_looked_up(tmp_path):
    text = UR5.read_text().replace(
        "package://example-robot-data/robots/ur_description/", "package://ur_description/"
    )
    path = tmp_path / "ur5.urdf"
    path.write_text(text)
    with pytest.raises(FileFormatError, match="package://ur_description"):
        robot_from_urdf(path)
    robot = robot_from_urdf(path, package_dirs=[example_robot_data_dir()])
    assert robot.mj_model().nmesh == 7
    # relative mesh paths are read against the URDF's folder
    (tmp_path / "meshes").symlink_to(example_robot_data_dir() / "ur_description/meshes")
    rel = re.sub(r"package://ur_description/", "", text)
    (tmp_path / "rel.urdf").write_text(rel)
    assert robot_from_urdf(tmp_path / "rel.urdf").mj_model().nmesh == 7


def test_unreadable_meshes_and_models_are_file_errors():
    # iCub's collision meshes are COLLADA: MuJoCo cannot read them.
    icub = example_robot_data_dir() / "icub_description/robots/icub.urdf"
    with pytest.raises(FileFormatError, match='geometry="none"'):
        robot_from_urdf(icub)
    with pytest.raises(FileFormatError, match="no such file"):
        robot_from_urdf(example_robot_data_dir() / "nope.urdf")
    with pytest.raises(InvalidInputError):
        robot_from_urdf(3)


def test_unsupported_joints_and_unknown_names(tmp_path):
    urdf = tmp_path / "wheel.urdf"
    urdf.write_text(
        """<robot name="wheel">
  <link name="base"/>
  <link name="wheel"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="arm"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="spin" type="continuous"><parent link="base"/><child link="wheel"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="lift" type="revolute"><parent link="wheel"/><child link="arm"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>"""
    )
    with pytest.raises(InvalidInputError, match="spin"):
        robot_from_urdf(urdf)
    robot = robot_from_urdf(urdf, locked_joints=["spin"])  # locked: fine
    assert robot.joint_names == ("lift",) and robot.ee_frame == "arm"
    with pytest.raises(UnknownNameError):
        robot_from_urdf(urdf, locked_joints=["nope"])
    with pytest.raises(UnknownNameError):
        robot_from_urdf(urdf, locked_joints=["spin"], ee_frames="hand")
    with pytest.raises(UnknownNameError):
        robot_from_urdf(urdf, geometry="visual")


def test_register_robot():
    calls = []

    def builder(*, locked: bool = False) -> Robot:
        calls.append(locked)
        return robot_from_urdf(
            UR5, geometry="none", locked_joints=["wrist_3_joint"] if locked else None
        )

    try:
        register_robot("test_mine", builder)
        robot = get_robot("test_mine", locked=True)
        assert robot.name == "test_mine" and robot.model.nv == 5 and calls == [True]
        with pytest.raises(InvalidInputError) as info:
            get_robot("test_mine", lockd=True)
        assert "locked" in str(info.value)
        with pytest.raises(InvalidInputError, match="already registered"):
            register_robot("test_mine", builder)
        register_robot("test_mine", lambda: "not a robot", replace=True)
        with pytest.raises(InvalidInputError, match="expected a Robot"):
            get_robot("test_mine")
    finally:
        _REGISTRY.pop("test_mine", None)
    with pytest.raises(InvalidInputError):
        register_robot("", builder)
    with pytest.raises(InvalidInputError):
        register_robot("x", "not callable")
    with pytest.raises(InvalidInputError, match="already registered"):
        register_robot("panda", builder)
