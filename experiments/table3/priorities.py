"""The priority figure of Table III: who carries the motion, when, and why.

For reproduction 0 of each primitive (``bayesian``, nominal plant, deterministic), three
panels over time:

1. **per-direction share in z** of the avoidance task, for the four priority ablations:
   with ``Σ_lib(t)``, ``Σ_avo(t)`` the (3, 3) covariances the two ProMP tasks hand to the
   solver at ``t`` (both on the end-effector position, the same point),
   ``s_avo,z(t) = [Σ_avo⁻¹]_zz / ([Σ_avo⁻¹]_zz + [Σ_lib⁻¹]_zz)`` (the library's share is
   ``1 − s_avo,z``): the weight of the avoidance command in the fused z acceleration of the
   two tasks alone. It depends on the time only, not on the state.
2. **weight shares along the reproduced motion** (:func:`wbc.solvers.weight_shares` of the
   solver's problem at each recorded tick): ``s_i = tr(Λ⁻¹ J_iᵀ Σ_i⁻¹ J_i) / n`` with
   ``Λ = Σ_q⁻¹ + Σ_j J_jᵀ Σ_j⁻¹ J_j``, how many of the n = 7 joint-acceleration directions
   each task (and the prior) claims; learned priorities solid, the literal ``Σ_u/dt`` dashed.
3. **demonstrated position spread**: the sd [cm] of the end-effector position in x, y, z of
   the library primitive as demonstrated, of the same conditioned on the reproduction's target
   (what the library task follows), and of the avoidance primitive.

The dotted vertical line is when the reproduced hand passes the wall (x = 0.42 m).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig, OmegaConf

from experiments._plots import pyplot, save_figure
from experiments.table3 import library, run, scene
from wbc._io import save_json

SHARE_STRIDE = 5  # ticks between the weight shares computed along the motion
AXES = "xyz"
FIGURE_KIND = "wbc.experiments.table3.priorities"
FIGURE_VERSION = 1


def direction_shares(covs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per-direction shares of tasks on the same point: ``covs`` maps a task to its
    covariances (T, d, d); returns, per task, (T, d) with ``[Σ_i⁻¹]_kk / Σ_j [Σ_j⁻¹]_kk``."""
    prec = {n: np.diagonal(np.linalg.inv(c), axis1=1, axis2=2) for n, c in covs.items()}
    total = sum(prec.values())
    return {n: p / total for n, p in prec.items()}


def _primitive(cfg: DictConfig, robot, prims, prim: str) -> dict:
    """The curves of one primitive's panel column."""
    from experiments.table3.report import solver_defaults
    from wbc.control import simulate
    from wbc.solvers import weight_shares

    c = OmegaConf.create(OmegaConf.to_container(cfg, resolve=True))  # plain: any solver
    c.merge_with({"primitive": prim, "adapt": True, "stochastic": False, "priority": "learned"})
    c.mismatch.enabled = False
    c.solver = {"name": "bayesian", "options": solver_defaults("bayesian")}
    obj, goal, lib = run.conditioned_library(c, prims, 0)
    dt = c.dt
    grid = None
    z_share = {}
    for mode in run.PRIORITIES:
        c.priority = mode
        ctrls = run.task_controllers(c, prims, lib, 0)
        n_t = min(ctrl.grid.shape[0] for ctrl in ctrls.values())  # both primitives' times
        grid = ctrls["library"].grid[:n_t]
        covs = {n: ctrl.priority_series()[:n_t] for n, ctrl in ctrls.items()}
        z_share[mode] = direction_shares(covs)["avoidance"][:, 2]
    weights = {}
    wall_t = None
    for mode in ("learned", "literal"):
        c.priority = mode
        ctrl = run.build_controller(c, robot, prims, lib, 0)
        plant = robot.plant(
            dt=dt, spec=scene.build_spec(robot, obstacle=True, primitive=prim, obj=obj)
        )
        duration = min(lib.duration, prims[library.AVOIDANCE].duration)
        roll = simulate(plant, ctrl, duration, record=("tasks",))
        ticks = np.arange(0, roll.times.shape[0], SHARE_STRIDE)
        rows = [weight_shares(ctrl.problem(roll.times[k], roll.q[k], roll.qd[k])) for k in ticks]
        weights[mode] = {
            "t": roll.times[ticks],
            **{n: np.array([r[n] for r in rows]) for n in ("library", "avoidance", "prior")},
        }
        if mode == "learned":
            x = roll.task_positions["library"][:, 0]
            past = np.flatnonzero(x >= scene.WALL_POS[0])
            wall_t = float(roll.times[past[0]]) if past.size else None
    t_sd = np.linspace(0.0, lib.duration, 201)
    sd = {
        "library (demonstrated)": prims[prim],
        "library (conditioned)": lib,
        "avoidance (demonstrated)": prims[library.AVOIDANCE],
    }
    spread = {}
    for name, pm in sd.items():
        ts = t_sd[t_sd <= pm.duration]
        _, cov = pm.marginal(ts, (0,))
        spread[name] = (ts, 100.0 * np.sqrt(np.diagonal(cov, axis1=1, axis2=2)))
    return {
        "grid": grid,
        "z_share": z_share,
        "weights": weights,
        "spread": spread,
        "wall_t": wall_t,
        "target": goal,
    }


def _at(t: np.ndarray, y: np.ndarray, when: float) -> float:
    return float(y[int(np.argmin(np.abs(t - when)))])


def figure(cfg: DictConfig, path: Path) -> Path:
    """Draw the figure at ``path`` (PNG) and write its key numbers to ``priorities.json``
    beside it: per primitive, the avoidance task's z share per ablation and the weight shares
    when the hand passes the wall and at the end."""
    plt = pyplot()

    robot = run.robot_named(cfg.robot.name)
    prims = run.load_library(cfg)
    fig, axes = plt.subplots(3, len(scene.PRIMITIVES), figsize=(15, 10.5), squeeze=False)
    colors = {"learned": "k", "time_average": "tab:green", "equal": "tab:gray", "literal": "C3"}
    task_colors = {"library": "tab:blue", "avoidance": "tab:red", "prior": "tab:gray"}
    sd_colors = {
        "library (demonstrated)": "tab:cyan",
        "library (conditioned)": "tab:blue",
        "avoidance (demonstrated)": "tab:red",
    }
    numbers = {}
    for col, prim in enumerate(scene.PRIMITIVES):
        d = _primitive(cfg, robot, prims, prim)
        a0, a1, a2 = axes[0, col], axes[1, col], axes[2, col]
        for mode, share in d["z_share"].items():
            a0.plot(
                d["grid"],
                share,
                color=colors[mode],
                lw=1.6 if mode == "learned" else 1.1,
                label=mode,
            )
        a0.set_ylim(-0.02, 1.02)
        a0.set_ylabel("avoidance share in z")
        a0.set_title(f"{prim}: per-direction share of the avoidance task (z)")
        for mode, ls in (("learned", "-"), ("literal", "--")):
            w = d["weights"][mode]
            for n, color in task_colors.items():
                a1.plot(w["t"], w[n], ls, color=color, lw=1.2, label=f"{n} ({mode})")
        a1.set_ylim(-0.02, 1.02)
        a1.set_ylabel("weight share (of n = 7)")
        a1.set_title(f"{prim}: weight shares along reproduction 0")
        for name, (ts, s) in d["spread"].items():
            for k, ls in zip(range(3), (":", "--", "-")):
                a2.plot(ts, s[:, k], ls, color=sd_colors[name], lw=1.1, label=f"{name} {AXES[k]}")
        a2.set_yscale("log")
        a2.set_ylabel("position sd [cm]")
        a2.set_xlabel("t [s]")
        a2.set_title(f"{prim}: demonstrated spread (x dotted, y dashed, z solid)")
        for ax in (a0, a1, a2):
            if d["wall_t"] is not None:
                ax.axvline(d["wall_t"], color="0.4", ls=":", lw=1)
        if col == 0:
            a0.legend(fontsize=7, loc="best")
            a1.legend(fontsize=7, loc="best", ncol=2)
            a2.legend(fontsize=6, loc="best", ncol=1)
        t_end = float(d["grid"][-1])
        numbers[prim] = {
            "wall_t": d["wall_t"],
            "z_share_avoidance": {
                m: {
                    "wall": None if d["wall_t"] is None else _at(d["grid"], s, d["wall_t"]),
                    "end": float(s[-1]),
                }
                for m, s in d["z_share"].items()
            },
            "weight_shares": {
                mode: {
                    when: {n: _at(w["t"], w[n], t) for n in task_colors}
                    for when, t in (("wall", d["wall_t"]), ("end", t_end))
                    if t is not None
                }
                for mode, w in d["weights"].items()
            },
            "sd_cm": {
                name: {
                    when: [float(v) for v in s[int(np.argmin(np.abs(ts - t)))]]
                    for when, t in (("wall", d["wall_t"]), ("end", t_end))
                    if t is not None
                }
                for name, (ts, s) in d["spread"].items()
            },
        }
    fig.suptitle(
        "Table III priorities: the avoidance task's share (top), the weight shares along the "
        "reproduced motion (middle), the demonstrated spread (bottom); dotted line: the wall"
    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
    save_json(path.with_suffix(".json"), numbers, kind=FIGURE_KIND, version=FIGURE_VERSION)
    return path
