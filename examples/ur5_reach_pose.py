"""A UR5, built from its URDF, reaches a pose: a ProMP learned from a few generated
demonstrations moves the tool, an attractor turns it.

    python examples/ur5_reach_pose.py [--quick] [--solver qp]

The ProMP (3-D, the tool position) is learned from reaches that spread out in the middle and
meet at the end: its priority (the demonstrated spread through the reference PD law) is low
mid-way and high at the goal. The orientation task turns the tool 0.4 rad about the
vertical. Both act on the same frame, combined by the solver with a weak joint prior.
Prints the errors at the end and, last, one JSON line with them.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass

import numpy as np
from common import DT, reach_demos, ur5
from scipy.spatial.transform import Rotation

from wbc.control import Controller, simulate
from wbc.promp import ProMP, ProMPController
from wbc.robots import Robot
from wbc.tasks import DefaultPrior, FrameProMPTask, OrientationAttractor, orientation_error


@dataclass
class Reach:
    """The problem: the robot, its prior and tasks, and what the result is measured against."""

    robot: Robot
    prior: DefaultPrior
    tasks: list
    promp: ProMP
    R_goal: np.ndarray  # (3, 3)
    duration: float  # [s] of the ProMP
    n_demos: int


def build(quick: bool = False) -> Reach:
    robot = ur5()
    model = robot.model
    model.update(robot.q_home, np.zeros(model.nv))
    start = model.frame_position("tool0")
    R_home = model.frame_rotation("tool0")

    rng = np.random.default_rng(0)
    duration = 1.0 if quick else 2.0
    goal = start + [0.15, 0.2, -0.1]
    demos = reach_demos(start, goal, 6 if quick else 20, duration, rng)
    promp = ProMP.fit(demos, n_basis=10)
    reach = FrameProMPTask("reach", "tool0", ProMPController(promp, DT, robust=True))

    R_goal = Rotation.from_rotvec([0.0, 0.0, 0.4]).as_matrix() @ R_home
    turn = OrientationAttractor("turn", "tool0", R_goal, kp=40.0, cov=1e-2)
    prior = DefaultPrior(kd=2.0, sigma=30.0)  # weak against the tasks (docs/tasks.md)
    return Reach(robot, prior, [reach, turn], promp, R_goal, duration, len(demos))


def run(problem: Reach, solver: str = "bayesian", **solver_options) -> dict:
    """Simulate the reach with one solver; the errors at the end and the solve time."""
    robot, model = problem.robot, problem.robot.model
    ctrl = Controller(
        model, problem.prior, problem.tasks, solver, dt=DT, solver_options=solver_options
    )
    roll = simulate(robot, ctrl, duration=problem.duration + 0.5, record=("tasks", "timing"))
    x = roll.task_positions["reach"]  # (N, 3) [m]
    mean = problem.promp.mean(np.minimum(roll.times, problem.duration))[:, :3]
    model.update(roll.q[-1], roll.qd[-1])
    turn = orientation_error(problem.R_goal, model.frame_rotation("tool0"))
    return {
        "solver": solver,
        "goal_error_m": float(np.linalg.norm(x[-1] - problem.promp.mean(problem.duration)[:3])),
        "max_path_error_m": float(np.abs(x - mean).max()),
        "orientation_error_rad": float(np.linalg.norm(turn)),
        "solve_time_us": float(1e6 * np.mean(roll.solve_time)),
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer demonstrations, a 1 s reach")
    parser.add_argument("--solver", default="bayesian", help="a name of wbc.solvers")
    args = parser.parse_args(argv)
    problem = build(args.quick)
    result = run(problem, args.solver)
    nv = problem.robot.model.nv
    print(f"UR5 ({nv} joints) from its URDF, {problem.n_demos} demonstrations, {args.solver}:")
    print(f"  tool at the goal within {1e3 * result['goal_error_m']:.2f} mm")
    print(f"  path within {1e3 * result['max_path_error_m']:.1f} mm of the ProMP mean")
    print(f"  orientation within {np.degrees(result['orientation_error_rad']):.3f} deg")
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
