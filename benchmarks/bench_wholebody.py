"""Time one whole-body control tick on the standing iCub (nv 35, two soles of four corners)
against PlaCo's ``DynamicsSolver`` with the same contacts and tasks, in one run.

Run: ``PYTHONPATH=. .venv/bin/python benchmarks/bench_wholebody.py``.

The task set (the issue's: two foot contacts, one hand position task, the centre of mass,
a posture, torque limits): a centre-of-mass attractor (cov 1e-2), the right hand
(``r_gripper``) held 5 cm forward and 5 cm up of home (cov 1e-3), a posture on the 29
actuated joints (cov 1), ``DefaultPrior``; the eight sole corners, μ = 0.8, stabilised
(kp 100, kd 20); torque limits for ``qp`` and ``hqp``. ``WholeBodyController.step(t, q,
qd)`` is split by ``last_timing`` into the model update (Pinocchio kinematics, M, h), the
terms (prior, tasks padded to x = (q̈, f), the contact rows and their reduction, the
Problem; ``last_rows_time`` of it is the rows), the solve, and the torques (τ = tau_A x +
tau_b, the equality and cone checks). The states are those of a closed-loop run (1 s
standing with a 40 N sideways push on the hip, qp), so the solvers see the states they
meet in control. Every figure is the median over ``--repeats`` rounds of the median tick
over the states; the rounds interleave the controllers.

The peer, in the same run and on the same states: :class:`wbc.control.PlacoController`
(``mirror_model=False``: PlaCo alone) on the same URDF text (the neck fixed, as
``icub_standing`` locks it: nv 35, the same joint order) with the same ContactSet (each
sole's corners become one planar contact of 155 × 60 mm, μ' = μ/√2) and the same three
tasks as soft PlaCo tasks, weighted by the precisions above (CoM 100, hand 1000, posture
1), the same gains, torque limits. Its phases: update (``robot.state.q, qd = …;
update_kinematics()``), terms (the targets), solve (``DynamicsSolver.solve(False)``),
torques (the wrenches read back, the checks). The ratios are to PlaCo's update + solve
(the ``placo`` row's tick without this library's wrapper). The issue's reference: about
105 µs per PlaCo solve; its targets ``bayesian`` ≤ 0.5×, ``qp`` ≤ 1.5×. ``--no-hand``
drops the hand task on both sides (the task set of the earlier version of this benchmark).
"""

from __future__ import annotations

import argparse
import os
import platform

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from wbc.control import WholeBodyController
from wbc.errors import SolverError
from wbc.robots import ContactSet, get_robot
from wbc.tasks import Attractor, ComAttractor, DefaultPrior, Posture

DT = 0.004  # [s]


REACH = np.array([0.05, 0.0, 0.05])  # [m] the hand's target, from home


def _contacts(robot) -> ContactSet:
    return ContactSet.from_robot(robot, ("l_sole", "r_sole"), mu=0.8, kp=100.0, kd=20.0)


def controller(robot, solver: str, with_hand: bool = True) -> WholeBodyController:
    model = robot.model
    q0 = robot.q_home
    model.update(q0, np.zeros(model.nv))
    goal = model.frame_position("r_gripper") + REACH
    tasks = [
        ComAttractor("com", model.com(), kp=100.0, cov=1e-2),
        Attractor("reach", "r_gripper", goal, kp=100.0, cov=1e-3),
        Posture("posture", q0[7:], kp=100.0, cov=1.0),
    ]
    if not with_hand:
        del tasks[1]
    prior = DefaultPrior(kd=0.0, sigma=10.0)
    return WholeBodyController(model, prior, tasks, solver, contacts=_contacts(robot), dt=DT)


def placo_controller(robot, with_hand: bool = True):
    """The same contacts and tasks under PlaCo (weights: the tasks' precisions), or None
    where placo is not installed."""
    try:
        import placo  # noqa: F401
    except ImportError:
        return None
    from wbc.control import PlacoComTask, PlacoController, PlacoPositionTask, PlacoPostureTask

    model = robot.model
    q0 = robot.q_home
    model.update(q0, np.zeros(model.nv))
    goal = model.frame_position("r_gripper") + REACH
    tasks = [
        PlacoComTask("com", model.com(), weight=100.0, kp=100.0),
        PlacoPositionTask("reach", "r_gripper", goal, weight=1000.0, kp=100.0),
        PlacoPostureTask("posture", q0[7:], weight=1.0, kp=100.0),
    ]
    if not with_hand:
        del tasks[1]
    return PlacoController(robot, tasks, contacts=_contacts(robot), dt=DT, mirror_model=False)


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
    ap.add_argument("--solvers", nargs="+", default=["bayesian", "qp", "hqp"])
    ap.add_argument(
        "--no-hand", action="store_true", help="without the hand task (CoM and posture only)"
    )
    args = ap.parse_args()
    hand = not args.no_hand
    robot = get_robot("icub_standing")
    xs = states(robot, args.ticks)
    ctrls = {s: controller(robot, s, hand) for s in args.solvers}
    rounds: dict[str, list[np.ndarray]] = {s: [] for s in ctrls}
    placo = placo_controller(robot, hand)
    if placo is not None:
        rounds["placo"] = []
        ctrls["placo"] = placo
    failed: dict[str, set[int]] = {name: set() for name in ctrls}
    for _ in range(args.repeats):
        for name, ctrl in ctrls.items():
            ctrl.reset()
            ph = np.zeros((len(xs), 7))
            for k, (q, qd) in enumerate(xs):
                try:
                    ctrl.step(k * DT, q, qd, check=False)
                except SolverError:  # counted, and left out of the medians
                    failed[name].add(k)
                    ph[k] = np.nan
                    continue
                ph[k, :4] = ctrl.last_timing
                ph[k, 4] = getattr(ctrl, "last_rows_time", 0.0)
            ph[:, 5] = ph[:, :4].sum(axis=1)
            ph[:, 6] = ph[:, 0] + ph[:, 2]  # PlaCo's own calls: update + solve
            rounds[name].append(np.nanmedian(ph, axis=0))
    print(f"# whole-body tick, icub_standing (nv 35, 8 contacts, nx 59), {platform.processor()}")
    print(f"# tasks: centre of mass, {'right hand, ' if hand else ''}posture")
    print(f"# median over {args.repeats} rounds of the median over {args.ticks} states [µs]")
    print(
        f"{'solver':10s} {'update':>8s} {'terms':>8s} {'(rows)':>8s} {'solve':>8s} "
        f"{'torques':>8s} {'tick':>8s} {'/placo':>7s}"
    )
    ref = float("nan")
    if placo is None:
        print("# placo is not installed: no ratios")
    else:
        ref = np.median(np.array(rounds["placo"]), axis=0)[6] * 1e6
    for name, rs in rounds.items():
        m = np.median(np.array(rs), axis=0) * 1e6
        print(
            f"{name:10s} {m[0]:8.1f} {m[1]:8.1f} {m[4]:8.1f} {m[2]:8.1f} {m[3]:8.1f} "
            f"{m[5]:8.1f} {m[5] / ref:6.2f}x"
        )
    if placo is not None:
        print(f"# placo's update + solve (the ratios' reference): {ref:.1f} µs")
    for name, ks in failed.items():
        if ks:
            print(f"# {name}: SolverError on {len(ks)} of {len(xs)} states (left out)")


if __name__ == "__main__":
    main()
