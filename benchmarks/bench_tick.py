"""Time one control tick on the Panda: wbc per solver, against mink and placo.

Run: ``make bench-tick`` (or ``.venv/bin/python benchmarks/bench_tick.py``).

wbc: ``Controller.step(t, q, qd)`` at a fixed state, split by ``Controller.last_timing``
into the model update (Pinocchio kinematics, M, h), the task terms (prior, terms, Problem),
the solve and the inverse dynamics (``tau = M qdd + h``). The task set is one end-effector
position task (``Attractor`` on ``panda_hand_tcp``, 3-D) and a posture task (``Posture``,
7-D) with ``DefaultPrior``, for each solver; and, for ``bayesian``, the attractor alone and a
``FrameProMPTask`` (a ProMP fitted to synthetic end-effector paths) instead of it.

Peers, in the same run, on the same robot and a comparable task set (an end-effector
position task and a posture task), at the same fixed state:

- mink: ``Configuration.update(q)`` + ``solve_ik(configuration, tasks, dt, solver="daqp")``
  on the Panda's MuJoCo model, with a position-only ``FrameTask`` on the end-effector site
  and a ``PostureTask``; with mink's default limits (a ``ConfigurationLimit``) and without.
- placo: ``robot.state.q = q``, ``robot.update_kinematics()`` + ``solver.solve(True)`` of a
  ``KinematicsSolver`` with a position task on the end-effector frame and a joints task
  (floating base and fingers masked, joint and velocity limits off).

mink and placo are kinematic (velocity-level IK); a wbc tick also computes the dynamics
(M, h, the inverse dynamics to torques). Every figure is the median over ``--repeats``
rounds of the median tick of ``--ticks`` ticks; the rounds interleave the configurations and
are short, so that the slow phases of a shared machine (seconds long, up to 2x slower) hit
them all alike and the median over rounds skips them. "best" is the fastest round's median.
Ratios (of the medians) are to the ``bayesian`` tick of the attractor + posture set and to
the default mink tick of the same run.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
from collections.abc import Callable
from importlib import metadata
from time import perf_counter

import numpy as np

from wbc.control import Controller
from wbc.promp import ProMP, ProMPController
from wbc.robots import _panda, get_robot
from wbc.tasks import Attractor, DefaultPrior, FrameProMPTask, Posture

DT = 0.002  # [s], the Panda plant's step
SOLVERS = (
    ("bayesian", {}),
    ("qp", {"backend": "daqp"}),
    ("damped", {}),
    ("nullspace", {}),
)
KP_EE = 50.0  # [1/s²]
KP_POSTURE = 10.0  # [1/s²]


class Case:
    """One row of the table: a tick ``k -> phase times [s]`` (update, terms, solve, dynamics;
    the peers give update, nan, solve) and the medians of its rounds."""

    def __init__(self, label: str, tick: Callable[[int], tuple[float, ...]]):
        self.label = label
        self.tick = tick
        self.rounds: list[np.ndarray] = []  # per round: medians (phases..., tick) [s]

    def run(self, n: int) -> None:
        rows = np.empty((n, 5))
        tick = self.tick
        for k in range(n):
            t0 = perf_counter()
            parts = tick(k)
            rows[k, 4] = perf_counter() - t0
            rows[k, : len(parts)] = parts
            rows[k, len(parts) : 4] = np.nan
        self.rounds.append(np.median(rows, axis=0))

    def result(self) -> np.ndarray:
        """Median over the rounds [µs]: (update, terms, solve, dynamics, tick, best tick)."""
        rounds = np.array(self.rounds)
        return np.append(np.median(rounds, axis=0), rounds[:, 4].min()) * 1e6


# --------------------------------------------------------------------------------- wbc


def ee_promp(x0: np.ndarray, rng: np.random.Generator) -> ProMP:
    """A ProMP fitted to 8 synthetic end-effector paths [m]: from x0 out by about 0.1 m per
    axis and back in 2 s, starting and ending at rest, 5 % spread in the amplitudes."""
    ts = np.linspace(0.0, 2.0, 201)
    s = np.sin(0.5 * np.pi * ts) ** 2  # 0 → 1 → 0
    demos = [
        (ts, x0 + np.outer(s, [0.1, 0.1, -0.1] * (1.0 + 0.05 * rng.standard_normal(3))))
        for _ in range(8)
    ]
    return ProMP.fit(demos, n_basis=10)


def wbc_cases(robot, q: np.ndarray, qd: np.ndarray) -> list[Case]:
    model = robot.model
    model.update(q, np.zeros_like(q))
    x0 = model.frame_position(robot.ee_frame)
    target = x0 + np.array([0.1, 0.05, -0.05])  # [m]
    pctrl = ProMPController(ee_promp(x0, np.random.default_rng(0)), DT)
    n_grid = pctrl.grid.shape[0]

    def reach():
        return Attractor("reach", robot.ee_frame, target, kp=KP_EE)

    def posture():
        return Posture("posture", robot.q_home, kp=KP_POSTURE)

    def case(label, tasks, solver="bayesian", options=None):
        ctrl = Controller(model, DefaultPrior(kd=2.0), tasks, solver, dt=DT, solver_options=options)

        def tick(k, step=ctrl.step):
            step((k % n_grid) * DT, q, qd)
            return ctrl.last_timing

        return Case(label, tick)

    cases = []
    for name, opts in SOLVERS:
        desc = name + "".join(f"({v})" for v in opts.values())
        cases.append(case(f"wbc {desc}: attractor + posture", [reach(), posture()], name, opts))
    cases.append(case("wbc bayesian: attractor", [reach()]))
    cases.append(
        case("wbc bayesian: FrameProMPTask", [FrameProMPTask("ee", robot.ee_frame, pctrl)])
    )
    cases.append(
        case(
            "wbc bayesian: FrameProMPTask + posture",
            [FrameProMPTask("ee", robot.ee_frame, pctrl), posture()],
        )
    )
    return cases


# --------------------------------------------------------------------------------- peers


def mink_cases(robot, q: np.ndarray) -> list[Case]:
    try:
        import mink
    except ImportError:
        print("# mink is not installed: skipped")
        return []
    conf = mink.Configuration(robot.mj_model())
    conf.update(q)
    x0 = conf.get_transform_frame_to_world(robot.ee_frame, "site").translation()
    ee = mink.FrameTask(robot.ee_frame, "site", position_cost=1.0, orientation_cost=0.0)
    ee.set_target(
        mink.SE3.from_rotation_and_translation(mink.SO3.identity(), x0 + [0.1, 0.05, -0.05])
    )
    post = mink.PostureTask(robot.mj_model(), cost=1e-2)
    post.set_target(np.array(robot.q_home))
    tasks = [ee, post]
    cases = []
    for label, limits in (
        ("mink (daqp, ConfigurationLimit)", None),
        ("mink (daqp, no limits)", []),
    ):

        def tick(k, limits=limits):
            t0 = perf_counter()
            conf.update(q)
            t1 = perf_counter()
            mink.solve_ik(conf, tasks, DT, solver="daqp", limits=limits)
            return (t1 - t0, np.nan, perf_counter() - t1)

        cases.append(Case(label, tick))
    return cases


def placo_cases(robot, q: np.ndarray) -> list[Case]:
    try:
        import placo
    except ImportError:
        print("# placo is not installed: skipped")
        return []
    # The URDF's package:// paths pointed at the installed files; collisions not loaded.
    urdf = _panda.urdf_path().read_text()
    urdf = urdf.replace(_panda._PACKAGE, str(_panda.robots_dir()) + "/")
    pr = placo.RobotWrapper("", placo.Flags.ignore_collisions, urdf)
    solver = placo.KinematicsSolver(pr)
    solver.mask_fbase(True)
    for joint in _panda.FINGER_JOINTS:
        solver.mask_dof(joint)
    solver.enable_joint_limits(False)
    solver.enable_velocity_limits(False)
    solver.dt = DT
    for name, v in zip(robot.joint_names, q, strict=True):
        pr.set_joint(name, float(v))
    pr.update_kinematics()
    state_q = np.array(pr.state.q)  # (16,) floating base (7) + 9 joints
    x0 = pr.get_T_world_frame(robot.ee_frame)[:3, 3]
    ee = solver.add_position_task(robot.ee_frame, x0 + [0.1, 0.05, -0.05])
    ee.configure("ee", "soft", 1.0)
    joints = solver.add_joints_task()
    joints.set_joints(dict(zip(robot.joint_names, map(float, robot.q_home), strict=True)))
    joints.configure("posture", "soft", 1e-2)

    def tick(k):
        t0 = perf_counter()
        pr.state.q = state_q
        pr.update_kinematics()
        t1 = perf_counter()
        solver.solve(True)
        return (t1 - t0, np.nan, perf_counter() - t1)

    return [Case("placo KinematicsSolver", tick)]


# --------------------------------------------------------------------------------- main


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "-"


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=200, help="ticks per round (default 200)")
    ap.add_argument("--repeats", type=int, default=25, help="rounds (default 25)")
    ap.add_argument("--warmup", type=int, default=300, help="ticks before timing (default 300)")
    args = ap.parse_args(argv)

    robot = get_robot("panda")
    q = np.array(robot.q_home) + 0.05  # [rad]
    qd = np.full(robot.model.nv, 0.1)  # [rad/s]
    cases = wbc_cases(robot, q, qd) + mink_cases(robot, q) + placo_cases(robot, q)
    for c in cases:
        for k in range(args.warmup):
            c.tick(k)
    for _ in range(args.repeats):
        for c in cases:
            c.run(args.ticks)

    print(
        f"# {_cpu()} ({platform.machine()}, {os.cpu_count()} CPUs), "
        f"Python {platform.python_version()}, numpy {np.__version__}, "
        f"pin {_version('pin')}, mujoco {_version('mujoco')}, mink {_version('mink')}, "
        f"placo {_version('placo')}, qpsolvers {_version('qpsolvers')}, "
        f"daqp {_version('daqp')}"
    )
    print(f"# command: {' '.join([sys.executable.rsplit('/', 1)[-1], *sys.argv])}")
    print(
        f"# Panda (n = 7), fixed state, median over {args.repeats} rounds of the median of "
        f"{args.ticks} ticks [us]"
    )
    print(
        "# mink and placo are kinematic (velocity IK: no M, h, torques); a wbc tick includes "
        "the dynamics"
    )
    print("# peers: 'update' = kinematics update, 'solve' = building and solving the QP")
    res = {c.label: c.result() for c in cases}
    base = res[cases[0].label][4]
    mink_label = next((c.label for c in cases if c.label.startswith("mink (daqp, Conf")), None)
    mink_t = res[mink_label][4] if mink_label else np.nan
    head = ("update", "terms", "solve", "dynamics", "tick", "best", "/bayesian", "/mink")
    print(f"\n{'configuration':44s}" + "".join(f"{h:>10s}" for h in head))
    for c in cases:
        r = res[c.label]
        cells = ["-" if np.isnan(v) else f"{v:.1f}" for v in r]
        cells += [f"{r[4] / base:.2f}x", "-" if np.isnan(mink_t) else f"{r[4] / mink_t:.3f}x"]
        print(f"{c.label:44s}" + "".join(f"{s:>10s}" for s in cells))


if __name__ == "__main__":
    main()
