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

The peer, in the same run and on the same states: PlaCo's ``DynamicsSolver`` on the same
URDF text (the neck joints made fixed, as ``icub_standing`` locks them: nv 35, the same
joint order), two planar contacts on the soles (155 × 60 mm, μ 0.8, at the ``l_sole`` /
``r_sole`` frames: the frame is 4.75 cm behind the box's centre, which matters to the
forces, not to the cost), a centre-of-mass task and a joints task (soft), torque limits;
its tick is ``robot.state.q, qd = …; update_kinematics()`` (update) + ``solve(True)``.
The issue's reference: about 105 µs per solve (with a hand task too); its targets
``bayesian`` ≤ 0.5×, ``qp`` ≤ 1.5× of PlaCo's tick. Ratios below are to PlaCo's tick of
this run.
"""

from __future__ import annotations

import argparse
import os
import platform
from time import perf_counter

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from wbc.control import WholeBodyController
from wbc.robots import ContactSet, get_robot
from wbc.tasks import ComAttractor, DefaultPrior, Posture

DT = 0.004  # [s]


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


def placo_tick(robot):
    """A tick function ``(q, qd) -> (update [s], solve [s])`` of PlaCo's DynamicsSolver, or
    None where placo is not installed."""
    try:
        import placo
    except ImportError:
        return None
    import re

    from wbc.robots import _icub

    text = _icub._urdf_floating()[0]
    for joint in _icub.NECK_JOINTS:
        text = re.sub(rf'(<joint\s+name="{joint}"\s+type=")(\w+)(")', r"\1fixed\3", text)
    pr = placo.RobotWrapper("", placo.Flags.ignore_collisions, text)
    model = robot.model
    if list(pr.joint_names()) != list(model.actuated_joint_names):
        raise RuntimeError("placo's joints are not icub_standing's")
    q0 = robot.q_home
    pr.state.q = q0
    pr.state.qd = np.zeros(model.nv)
    pr.update_kinematics()
    solver = placo.DynamicsSolver(pr)
    solver.dt = DT
    solver.mask_fbase(False)
    for side in ("l_sole", "r_sole"):
        task = solver.add_frame_task(side, pr.get_T_world_frame(side))
        task.configure(side, "hard", 1.0)
        contact = solver.add_planar_contact(task)
        contact.length, contact.width, contact.mu = 0.155, 0.06, 0.8
    com = solver.add_com_task(pr.com_world())
    com.configure("com", "soft", 1.0)
    joints = solver.add_joints_task()
    joints.set_joints(dict(zip(model.actuated_joint_names, map(float, q0[7:]), strict=True)))
    joints.configure("posture", "soft", 1e-2)
    solver.enable_torque_limits(True)

    def tick(q, qd):
        t0 = perf_counter()
        pr.state.q = q
        pr.state.qd = qd
        pr.update_kinematics()
        t1 = perf_counter()
        if not solver.solve(True).success:
            raise RuntimeError("placo: no solution")
        return t1 - t0, perf_counter() - t1

    return tick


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
    placo = placo_tick(robot)
    if placo is not None:
        rounds["placo"] = []
    for _ in range(args.repeats):
        if placo is not None:
            ph = np.zeros((len(xs), 6))
            for k, (q, qd) in enumerate(xs):
                ph[k, 0], ph[k, 2] = placo(q, qd)
            ph[:, 5] = ph[:, 0] + ph[:, 2]
            rounds["placo"].append(np.median(ph, axis=0))
        for name, ctrl in ctrls.items():
            ctrl.reset()
            ph = np.empty((len(xs), 6))
            for k, (q, qd) in enumerate(xs):
                ctrl.step(k * DT, q, qd)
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
    ref = np.median(np.array(rounds["placo"]), axis=0)[5] * 1e6 if placo else float("nan")
    if placo is None:
        print("# placo is not installed: no ratios")
    for name, rs in rounds.items():
        m = np.median(np.array(rs), axis=0) * 1e6
        print(
            f"{name:10s} {m[0]:8.1f} {m[1]:8.1f} {m[4]:8.1f} {m[2]:8.1f} {m[3]:8.1f} "
            f"{m[5]:8.1f} {m[5] / ref:6.2f}x"
        )


if __name__ == "__main__":
    main()
