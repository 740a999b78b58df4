"""One problem, every solver: the UR5 reach of ur5_reach_pose.py solved by each solver of
the registry (``wbc.solvers.available_solvers()``), one word apart.

    python examples/solver_swap.py [--quick]

``bayesian`` and ``qp`` minimise the same objective (the QP adds limits when given some);
``nullspace`` follows the task order strictly (reach, then turn); ``damped`` is the
λI-regularised least squares on the task means, blind to the priorities. Prints a table and,
last, one JSON line with every row.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from ur5_reach_pose import build, run

from wbc.solvers import available_solvers


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer demonstrations, a 1 s reach")
    args = parser.parse_args(argv)
    problem = build(args.quick)  # built once, solved by each
    rows = [run(problem, name) for name in available_solvers()]
    head = ("solver", "goal [mm]", "path [mm]", "turn [deg]", "solve [us]")
    print(f"{head[0]:<10} {head[1]:>10} {head[2]:>10} {head[3]:>11} {head[4]:>11}")
    for r in rows:
        goal, path = 1e3 * r["goal_error_m"], 1e3 * r["max_path_error_m"]
        turn, us = np.degrees(r["orientation_error_rad"]), r["solve_time_us"]
        print(f"{r['solver']:<10} {goal:>10.2f} {path:>10.1f} {turn:>11.3f} {us:>11.1f}")
    print(json.dumps(rows))
    return rows


if __name__ == "__main__":
    main()
