"""Time one ``solve`` of each solver, and of ``qp`` on each backend, against daqp.

Run: ``make bench`` (or ``.venv/bin/python benchmarks/bench_solvers.py``). Two sizes:
n = 7 with two tasks of m = 3, and n = 29 with four tasks (m = 6, 6, 3, 3); and a third,
near-exact problem (n = 10, three 6-D tasks of covariance 1e-14 I: more task rows than
joints, the case where the covariance form loses the answer and ``bayesian`` takes its
square-root fallback, issue 10). Each time is
printed with its ratio to ``qpsolvers.solve_qp(P, q, solver="daqp")`` on the same problem
(P, q built beforehand, so the baseline is the bare QP solve), the two timed in alternating
short rounds and the ratio the median of the rounds' ratios (:func:`paired_time`).
The target of the project is ``bayesian`` at most 0.3x daqp at both sizes.

``--hqp``: the strict hierarchy ``hqp`` (one QP per task plus one for the prior) against
``qp`` on daqp, both on the same problems with the box limits ``|qdd| <= 1``, and the bare
daqp solve of ``qp``'s objective, as ratios in the same run.
"""

from __future__ import annotations

import argparse
import platform
import sys
import timeit
from pathlib import Path

import numpy as np
import qpsolvers

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from problems import random_problem, with_covariances

from wbc.errors import SolverError
from wbc.solvers import Limits, Problem, available_backends, get_solver
from wbc.solvers._qp import qp_objective

SIZES = {
    "n=7, m=3+3": (7, [3, 3], None),
    "n=29, m=6+6+3+3": (29, [6, 6, 3, 3], None),
    "near-exact: n=10, m=6+6+6, S_i=1e-14 I": (10, [6, 6, 6], 1e-14),
}


def best_time(fn, min_time: float) -> float:
    """Median over 7 repeats of the mean time per call [s], each repeat ≥ min_time / 7."""
    fn()  # warm up (numba compilation, caches)
    timer = timeit.Timer(fn)
    number, _ = timer.autorange()
    number = max(1, int(number * min_time / 7 / 0.2))
    runs = timer.repeat(repeat=7, number=number)
    return float(np.median(runs)) / number


def paired_time(fn, base, min_time: float, rounds: int = 15) -> tuple[float, float, float]:
    """(time of ``fn``, time of ``base`` [s per call], median ratio) over ``rounds`` rounds,
    each timing ``base`` then ``fn`` for about ``min_time / rounds / 2`` s: a ratio is taken
    between two measurements a few milliseconds apart, so the slow phases of a shared
    machine (seconds long) move both and not the ratio."""
    fn(), base()  # warm up (numba compilation, caches)
    tf, tb = timeit.Timer(fn), timeit.Timer(base)
    nf = max(1, int(tf.autorange()[0] * min_time / rounds / 2 / 0.2))
    nb = max(1, int(tb.autorange()[0] * min_time / rounds / 2 / 0.2))
    f, b = [], []
    for _ in range(rounds):
        b.append(tb.timeit(nb) / nb)
        f.append(tf.timeit(nf) / nf)
    f, b = np.array(f), np.array(b)
    return float(np.median(f)), float(np.median(b)), float(np.median(f / b))


def checks_cost() -> None:
    """``--checks``: the solves whose cost the accuracy checks change (docs/performance.md),
    each the best of 7 repeats of 1000 solves [µs], on the problems of the two sizes, without
    limits and with the box limits ``|qdd| <= 1``; one line, to interleave runs of two
    versions of the library."""
    out = []
    for label, (n, dims, _) in list(SIZES.items())[:2]:
        p = random_problem(np.random.default_rng(0), n=n, dims=dims)
        box = Problem(p.prior, p.tasks, Limits(qdd_min=-np.ones(n), qdd_max=np.ones(n)))
        for name, opts, prob, tag in (
            ("bayesian", {}, p, ""),
            ("bayesian", {"form": "recursive"}, p, ""),
            ("qp", {}, p, ""),
            ("qp", {}, box, " box"),
        ):
            s = get_solver(name, **opts)
            s.solve(prob)
            t = min(timeit.repeat(lambda s=s, q=prob: s.solve(q), number=1000, repeat=7))
            out.append(f"{label.split(',')[0]} {name}{opts or ''}{tag} {t * 1e3:.1f}")
    print("; ".join(out))


def hqp_cost(min_time: float) -> None:
    """``--hqp``: one line per size, ``hqp`` and ``qp`` (daqp) with box limits [µs], and
    their ratio to the bare daqp solve of ``qp``'s objective with the same bounds."""
    for label, (n, dims, _) in list(SIZES.items())[:2]:
        p = random_problem(np.random.default_rng(0), n=n, dims=dims)
        box = Problem(p.prior, p.tasks, Limits(qdd_min=-np.ones(n), qdd_max=np.ones(n)))
        P, q = qp_objective(box)
        lo, hi = -np.ones(n), np.ones(n)
        base = best_time(
            lambda P=P, q=q, lo=lo, hi=hi: qpsolvers.solve_qp(P, q, lb=lo, ub=hi, solver="daqp"),
            min_time,
        )
        times = {}
        for name in ("qp", "hqp"):
            s = get_solver(name)
            times[name] = best_time(lambda s=s, b=box: s.solve(b), min_time)
        print(
            f"{label} box: daqp {base * 1e6:.1f} us; qp {times['qp'] * 1e6:.1f} us "
            f"({times['qp'] / base:.2f}x); hqp ({len(dims)} tasks + prior = {len(dims) + 1} "
            f"QPs) {times['hqp'] * 1e6:.1f} us ({times['hqp'] / base:.2f}x daqp, "
            f"{times['hqp'] / times['qp']:.2f}x qp)"
        )


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--min-time", type=float, default=1.0, help="seconds per measurement")
    ap.add_argument("--checks", action="store_true", help="only the cost of the checks")
    ap.add_argument("--hqp", action="store_true", help="only hqp against qp (daqp)")
    args = ap.parse_args(argv)
    if args.checks:
        checks_cost()
        return
    if args.hqp:
        hqp_cost(args.min_time)
        return
    print(
        f"# {platform.processor() or platform.machine()}, {platform.python_version()}, "
        f"numpy {np.__version__}, qpsolvers {qpsolvers.__version__}"
    )
    configs = [
        ("bayesian", {}),
        ("bayesian", {"covariance": None}),
        ("bayesian", {"form": "recursive"}),
        ("bayesian", {"covariance": "sampled"}),
        ("damped", {"lam": 1e-2}),
        ("nullspace", {}),
        ("hqp", {}),
        *[("qp", {"backend": b}) for b in available_backends()],
    ]
    for label, (n, dims, cov) in SIZES.items():
        p = random_problem(np.random.default_rng(0), n=n, dims=dims)
        if cov is not None:
            p = with_covariances(p, p.prior.cov, [cov * np.eye(m) for m in dims])
        P, q = qp_objective(p)

        def daqp(P=P, q=q):
            return qpsolvers.solve_qp(P, q, solver="daqp")

        print(f"\n## {label}: ratios to qpsolvers.solve_qp(daqp), timed beside each solver")
        print(f"{'solver':40s} {'time [us]':>10s} {'daqp [us]':>10s} {'ratio':>7s}")
        for name, opts in configs:
            solver = get_solver(name, **opts)
            try:
                solver.solve(p)
            except SolverError as err:  # a refusal is reported, not timed
                print(f"{name + str(opts):40s} refused: {err.status}")
                continue
            t, base, ratio = paired_time(lambda s=solver, p=p: s.solve(p), daqp, args.min_time)
            desc = name + (
                "" if not opts else "(" + ", ".join(f"{k}={v!r}" for k, v in opts.items()) + ")"
            )
            print(f"{desc:40s} {t * 1e6:10.1f} {base * 1e6:10.1f} {ratio:7.2f}x")


if __name__ == "__main__":
    main()
