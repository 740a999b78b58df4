"""Which covariance should a ProMP task hand to the solver? The 1-D measurement behind the
default priority model (docs/math.md §3.2).

Two primitives on one point: ``A`` demonstrated precisely (sd 1 mm) at 0.3 s and loosely
(5 cm) at the end, ``B`` the reverse, with means 3 cm apart at 0.3 s and 10 cm at the end.
For each priority model, regularisation target and ``cov_reg``: the ratio of the loose to the
precise primitive's covariance at each precise time (the precise one should weigh far more),
and the closed-loop errors of a point mass under the ``bayesian`` combination against the
precise primitive's mean there, with and without robust tracking.

    python -m experiments.priority_models      # prints the table, writes
                                               # results/priority_models/summary.json
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wbc._io import save_json
from wbc.promp import ProMP, ProMPController, ablate_priorities
from wbc.solvers import Gaussian, Problem, TaskTerm, get_solver

T_PRECISE = {"A": 0.3, "B": 1.0}
SLOPE = {"A": 0.1, "B": 0.2}
TIMES = np.linspace(0.0, 1.0, 201)
DT = 1e-3


def demonstrations(name: str, rng: np.random.Generator, n: int = 10):
    """``n`` demonstrations of primitive ``name``: (times (201,) [s], positions (201, 1) [m])."""
    sd = 0.001 + 0.049 * ((TIMES - T_PRECISE[name]) / 0.7) ** 2
    out = []
    for _ in range(n):
        a, c = rng.standard_normal(2)
        shape = (a + 0.5 * c * np.cos(2 * np.pi * TIMES)) / np.sqrt(1.25)
        out.append((TIMES, (SLOPE[name] * TIMES + sd * shape)[:, None]))
    return out


def closed_loop(controllers: dict, sigma_prior: float = 30.0) -> np.ndarray:
    """x(t) [m] of a point mass under the bayesian combination, prior N(0, σ²) on xdd."""
    solver = get_solver("bayesian")
    x, xd = 0.0, 0.15
    xs = [x]
    prior = Gaussian(np.zeros(1), np.array([[sigma_prior**2]]))
    for j in range(round(1.0 / DT)):
        y = np.array([x, xd])
        tasks = [
            TaskTerm(k, np.ones((1, 1)), np.zeros(1), c.acceleration(j * DT, y))
            for k, c in controllers.items()
        ]
        qdd = float(solver.solve(Problem(prior, tasks)).qdd[0])
        x += DT * xd + 0.5 * DT * DT * qdd
        xd += DT * qdd
        xs.append(x)
    return np.array(xs)


def main() -> None:
    rows = []
    print(
        f"{'target':>9} {'cov_reg':>7} {'priority':>12}  ratio@0.3s ratio@end  "
        "err A@0.3 [cm] err B@end [cm] (robust / plain)"
    )
    for target in ("diagonal", "isotropic"):
        for reg in (1e-2, 1e-4):
            rng = np.random.default_rng(0)
            pms = {
                k: ProMP.fit(demonstrations(k, rng), 15, cov_reg=reg, cov_reg_target=target)
                for k in ("A", "B")
            }
            for model in ("spread", "command", "literal", "time_average", "equal"):
                errs = {}
                for robust in (True, False):
                    base = [
                        ProMPController(pms[k], DT, robust=robust, priority="spread")
                        for k in ("A", "B")
                    ]
                    if model in ("spread", "command", "literal"):
                        ctrls = [c.with_priority(model) for c in base]
                    else:
                        ctrls = ablate_priorities(base, model)
                    c = dict(zip(("A", "B"), ctrls))
                    xs = closed_loop(c)
                    errs[robust] = (
                        100 * abs(xs[300] - SLOPE["A"] * 0.3),
                        100 * abs(xs[-1] - SLOPE["B"]),
                    )
                r03 = float(c["B"].priority_cov(0.3)[0, 0] / c["A"].priority_cov(0.3)[0, 0])
                r10 = float(c["A"].priority_cov(0.99)[0, 0] / c["B"].priority_cov(0.99)[0, 0])
                row = {
                    "cov_reg_target": target,
                    "cov_reg": reg,
                    "priority": model,
                    "ratio_at_0.3": r03,
                    "ratio_at_end": r10,
                    "err_A_0.3_cm_robust": errs[True][0],
                    "err_B_end_cm_robust": errs[True][1],
                    "err_A_0.3_cm_plain": errs[False][0],
                    "err_B_end_cm_plain": errs[False][1],
                }
                rows.append(row)
                print(
                    f"{target:>9} {reg:7.0e} {model:>12}  {r03:9.3g} {r10:9.3g}  "
                    f"{errs[True][0]:5.2f} / {errs[False][0]:5.2f}   "
                    f"{errs[True][1]:5.2f} / {errs[False][1]:5.2f}"
                )
    out = Path("results/priority_models")
    out.mkdir(parents=True, exist_ok=True)
    save_json(out / "summary.json", {"rows": rows}, kind="wbc.priority_models", version=1)
    print(f"wrote {out / 'summary.json'}")


if __name__ == "__main__":
    main()
