"""Time one whole-body control tick on the standing iCub (nv 35, two soles of four corners).

Run: ``.venv/bin/python benchmarks/bench_wholebody.py``.

``WholeBodyController.step(t, q, qd)`` with the tests' standing task set (a centre-of-mass
attractor, a posture on the 29 actuated joints, ``DefaultPrior``; the eight corner contacts,
μ = 0.8, stabilised; torque limits for ``qp``), split by ``last_timing`` into the model
update (Pinocchio kinematics, M, h), the terms (prior, tasks padded to x = (q̈, f), the
contact rows and their reduction, the Problem; ``last_rows_time`` of it is the rows), the
solve, and the torques (τ = tau_A x + tau_b, the equality and cone checks). The states are
those of a closed-loop run (1 s standing with a 40 N sideways push on the hip, qp), so the
solvers see the states they meet in control. Every figure is the median over ``--repeats``
rounds of the median tick over the states; the rounds interleave the solvers.

The issue's reference (measured by its author, not in this run): PlaCo's ``DynamicsSolver``
on ``icub_reduced`` (nv 35, two planar foot contacts, a hand task, centre of mass, posture,
torque limits) takes about 105 µs per solve; targets ``bayesian`` ≤ 0.5×, ``qp`` ≤ 1.5×.
"""

from __future__ import annotations

import argparse
import os
import platform

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from wbc.control import WholeBodyController
from wbc.robots import ContactSet, get_robot
from wbc.tasks import ComAttractor, DefaultPrior, Posture

DT = 0.004  # [s]
PLACO_US = 105.0  # [µs], the measurement of PlaCo's DynamicsSolver


def controller(robot, solver: str) -> WholeBodyController:
    model = robot.model
    q0 = robot.q_home
    model.update(q0, np.zeros(model.nv))
    contacts = ContactSet.from_robot(robot, ("l_sole", "r_sole"), mu=0.8, kp=100.0, kd=20.0)
    tasks = [
        ComAttractor("com", model.com(), kp=100.0, cov=1e-2),
        Posture("posture", q0[7:], kp=100.0, cov=1.0),
    ]
    prior = DefaultPrior(kd=0.0, sigma=10.0)
    return WholeBodyController(model, prior, tasks, solver, contacts=contacts, dt=DT)


def states(robot, n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` states of a closed-loop qp run: standing, pushed sideways at 0.2–0.35 s."""
    ctrl = controller(robot, "qp")
    plant = robot.plant(DT)
    body = mujoco.mj_name2id(plant.model, mujoco.mjtObj.mjOBJ_BODY, "root_link")
    out = []
    for k in range(n):
        t = k * DT
        plant.data.xfrc_applied[body, 1] = 40.0 if 0.2 <= t < 0.35 else 0.0
        q, qd = plant.q, plant.qd
        out.append((q, qd))
        plant.step(ctrl.step(t, q, qd).tau)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=250, help="states per round")
    ap.add_argument("--repeats", type=int, default=7, help="rounds")
    ap.add_argument("--solvers", nargs="+", default=["bayesian", "qp", "nullspace"])
    args = ap.parse_args()
    robot = get_robot("icub_standing")
    xs = states(robot, args.ticks)
    ctrls = {s: controller(robot, s) for s in args.solvers}
    rounds: dict[str, list[np.ndarray]] = {s: [] for s in ctrls}
    for _ in range(args.repeats):
        for name, ctrl in ctrls.items():
            ctrl.reset()
            ph = np.empty((len(xs), 6))
            for k, (q, qd) in enumerate(xs):
                ctrl.step(k * DT, q, qd, check=False)
                ph[k, :4] = ctrl.last_timing
                ph[k, 4] = ctrl.last_rows_time
            ph[:, 5] = ph[:, :4].sum(axis=1)
            rounds[name].append(np.median(ph, axis=0))
    print(f"# whole-body tick, icub_standing (nv 35, 8 contacts, nx 59), {platform.processor()}")
    print(f"# median over {args.repeats} rounds of the median over {args.ticks} states [µs]")
    print(
        f"{'solver':10s} {'update':>8s} {'terms':>8s} {'(rows)':>8s} {'solve':>8s} "
        f"{'torques':>8s} {'tick':>8s} {'/placo':>7s}"
    )
    for name, rs in rounds.items():
        m = np.median(np.array(rs), axis=0) * 1e6
        print(
            f"{name:10s} {m[0]:8.1f} {m[1]:8.1f} {m[4]:8.1f} {m[2]:8.1f} {m[3]:8.1f} "
            f"{m[5]:8.1f} {m[5] / PLACO_US:6.2f}x"
        )


if __name__ == "__main__":
    main()
