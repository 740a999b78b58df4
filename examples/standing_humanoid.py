"""The iCub standing on its feet, pushed, under a whole-body controller (floating base,
contact forces, friction cones), with the solver one word apart.

    python examples/standing_humanoid.py [--solver qp|hqp|bayesian] [--push 60] [--quick]

The decision variable is (q̈, f): the joint accelerations with the forces of the eight
corner points of the two soles (``wbc.robots.ContactSet``). The dynamics of the unactuated
base and the contact rows are equalities; the friction pyramids and the torque limits are
inequalities (``qp``, ``hqp``; ``bayesian`` keeps the equalities and counts the ticks whose
forces leave the cones). The tasks: the centre of mass held where it is at home, a weak
posture. After 0.2 s a sideways push [N] on the hip for 0.15 s; then it recovers. Prints,
last, one JSON line with the results.
"""

from __future__ import annotations

import argparse
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from wbc.control import WholeBodyController, simulate
from wbc.robots import ContactSet, get_robot
from wbc.tasks import ComAttractor, DefaultPrior, Posture

DT = 0.004  # [s] the control step
SOLES = ("l_sole", "r_sole")


def controller(robot, solver: str) -> WholeBodyController:
    model, q0 = robot.model, robot.q_home
    model.update(q0, np.zeros(model.nv))
    contacts = ContactSet.from_robot(robot, SOLES, mu=0.8, kp=100.0, kd=20.0)
    tasks = [
        ComAttractor("com", model.com(), kp=100.0, cov=1e-2),  # [m], [1/s^2], [(m/s^2)^2]
        Posture("posture", q0[7:], kp=100.0, cov=1.0),
    ]
    prior = DefaultPrior(kd=0.0, sigma=10.0)
    return WholeBodyController(model, prior, tasks, solver, contacts=contacts, dt=DT)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--solver", default="qp", help="qp, hqp or bayesian")
    parser.add_argument("--push", type=float, default=60.0, help="sideways push on the hip [N]")
    parser.add_argument("--quick", action="store_true", help="1 s after the push, not 2 s")
    args = parser.parse_args(argv)
    robot = get_robot("icub_standing")
    ctrl = controller(robot, args.solver)
    plant = robot.plant(DT)
    hip = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "root_link")
    rolls = [simulate(plant, ctrl, 0.2)]
    plant.data.xfrc_applied[hip, 1] = args.push  # [N] along +y, world frame
    rolls.append(simulate(plant, ctrl, 0.15))
    plant.data.xfrc_applied[hip] = 0.0
    rolls.append(simulate(plant, ctrl, 1.0 if args.quick else 2.0))
    com = np.concatenate([r.task_positions["com"] for r in rolls])
    base_z = np.concatenate([r.q[:, 2] for r in rolls])
    forces = np.concatenate([r.forces for r in rolls])
    margins = np.array([ctrl.contacts.cone_margin(f) for f in forces])
    result = {
        "solver": args.solver,
        "push_N": args.push,
        "com_peak_shift_m": float(np.abs(com[:, 1] - com[0, 1]).max()),
        "com_final_error_m": float(np.abs(com[-1] - com[0]).max()),
        "base_drop_m": float(robot.q_home[2] - base_z.min()),
        "min_cone_margin_N": float(margins.min()),
        "cone_violation_ticks": int(sum(r.n_cone_violations for r in rolls)),
        "ticks": int(forces.shape[0]),
    }
    print(
        f"{args.solver}: a {args.push:g} N push moved the centre of mass by "
        f"{100 * result['com_peak_shift_m']:.1f} cm; {1e3 * result['com_final_error_m']:.1f} mm "
        f"off at the end; the base dropped {1e3 * result['base_drop_m']:.1f} mm; "
        f"{result['cone_violation_ticks']} of {result['ticks']} ticks outside the friction cones"
    )
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
