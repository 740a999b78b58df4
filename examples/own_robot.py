"""Bring your own robot: the xArm 7 from its URDF, registered by name, moves its hand to a
pose (position and orientation, the SE(3) error) while a weak posture task keeps the elbow.

    python examples/own_robot.py [--quick] [--urdf PATH --ee FRAME]

Any fixed-base URDF with revolute or prismatic joints works the same way (``--urdf``); see
docs/robots.md, "Your own robot". Prints the errors and, last, one JSON line with them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from wbc.control import Controller, simulate
from wbc.robots import example_robot_data_dir, get_robot, register_robot, robot_from_urdf
from wbc.tasks import DefaultPrior, PoseAttractor, Posture, pose_error

XARM7 = example_robot_data_dir() / "xarm_description/urdf/xarm7.urdf"
HOME = [0.0, -0.3, 0.0, 0.6, 0.0, 0.9, 0.0]  # [rad]


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a 1 s run instead of 3 s")
    parser.add_argument("--urdf", default=str(XARM7), help="a URDF file")
    parser.add_argument("--ee", default="link_eef", help="its end-effector frame")
    args = parser.parse_args(argv)

    home = HOME if args.urdf == str(XARM7) else None
    name = Path(args.urdf).stem
    register_robot(
        name,
        lambda: robot_from_urdf(args.urdf, name=name, ee_frames=args.ee, q_home=home, dt=0.01),
        replace=True,
    )
    robot = get_robot(name)  # as a config would: robot=xarm7
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))

    # The target: 8 cm forward and down, the hand turned 0.5 rad about its own x axis.
    T = np.eye(4)
    T[:3, :3] = model.frame_rotation(robot.ee_frame)
    T[:3, 3] = model.frame_position(robot.ee_frame)
    target = T.copy()
    target[:3, 3] += [0.08, 0.0, -0.08]
    target[:3, :3] = T[:3, :3] @ Rotation.from_rotvec([0.5, 0.0, 0.0]).as_matrix()

    hand = PoseAttractor("hand", robot.ee_frame, target, kp=50.0, cov=1e-3, error="se3")
    posture = Posture("posture", robot.q_home, kp=4.0, cov=10.0)  # low priority: large cov
    ctrl = Controller(model, DefaultPrior(kd=2.0, sigma=30.0), [hand, posture], "bayesian", dt=0.01)
    roll = simulate(robot, ctrl, duration=1.0 if args.quick else 3.0, record=("tasks",))

    model.update(roll.q[-1], roll.qd[-1])
    T_end = np.eye(4)
    T_end[:3, :3] = model.frame_rotation(robot.ee_frame)
    T_end[:3, 3] = model.frame_position(robot.ee_frame)
    e = pose_error(target, T_end, "decoupled")
    result = {
        "robot": robot.description,
        "nv": model.nv,
        "position_error_m": float(np.linalg.norm(e[:3])),
        "orientation_error_rad": float(np.linalg.norm(e[3:])),
    }
    print(robot.description)
    print(f"  hand within {1e3 * result['position_error_m']:.2f} mm of the target position")
    print(f"  and {np.degrees(result['orientation_error_rad']):.3f} deg of its orientation")
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
