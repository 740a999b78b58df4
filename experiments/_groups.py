"""Grouping the runs of one output folder for a report: the runs that differ only in the
experiment's cell keys form one group (one method, one seed, ...), and each group is named
by the config values that set it apart (``qp``, ``damped λ=0.01``, ``bayesian, seed=1``).

A report shows every group: a run is never dropped because its config is not the base one.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

#: Keys of a run's config that never name a group (where results go, which experiment).
NEVER = ("out", "experiment", "hydra")
#: Solver options always shown in a label (the paper's λ of ``damped``).
ALWAYS_SHOWN = {"lam": "λ"}
#: Line styles and markers cycled over the groups of a figure (colours are the cases').
LINESTYLES = ("-", "--", ":", "-.", (0, (5, 1, 1, 1)), (0, (1, 1)))
MARKERS = ("o", "s", "^", "v", "D", "P", "X", "*")


def flatten(d: Mapping, prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` as ``{"a.b": 1}``; lists are leaves."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping) and v:
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out


def _ignored(key: str, ignore: Iterable[str]) -> bool:
    return any(key == p or key.startswith(p + ".") for p in ignore)


def _canon(v: Any) -> str:
    return json.dumps(v, sort_keys=True, default=str)


def varying_keys(flats: Sequence[Mapping[str, Any]], ignore: Iterable[str] = ()) -> list[str]:
    """The dotted keys, sorted, whose value differs between the flattened configs ``flats``
    (a key missing from one counts as ``None`` there), less ``ignore`` and any key below
    them."""
    ignore = tuple(ignore)
    keys = sorted({k for f in flats for k in f if not _ignored(k, ignore)})
    return [k for k in keys if len({_canon(f.get(k)) for f in flats}) > 1]


@dataclass(frozen=True)
class Group:
    """Runs that differ only in cell keys. ``values``: the group's value of every config key
    that differs between the groups of the folder (a key missing from a run's config is
    ``None``); ``label``: a short name for tables and legends; ``runs``: its runs."""

    values: dict
    label: str
    runs: tuple

    def record(self, **match) -> Any:
        """The record of the run whose config has every ``key=value`` of ``match`` (dotted
        keys), or None."""
        for r in self.runs:
            f = flatten(r.config)
            if all(f.get(k) == v for k, v in match.items()):
                return r.record
        return None


def solver_label(config: Mapping, shown: Sequence[str] = ()) -> str:
    """``damped λ=0.01``: the solver's name, its ``lam`` if it has one, and the options in
    ``shown`` (those that differ between runs of the same solver)."""
    solver = config.get("solver", {}) or {}
    opts = solver.get("options", {}) or {}
    parts = [str(solver.get("name", "?"))]
    for k, v in opts.items():
        if k in ALWAYS_SHOWN:
            parts.append(f"{ALWAYS_SHOWN[k]}={v:g}" if isinstance(v, float) else f"{k}={v}")
        elif f"solver.options.{k}" in shown:
            parts.append(f"{k}={v}")
    return " ".join(parts)


def group_runs(
    runs: Sequence, cell_keys: Iterable[str], not_in_key: Iterable[str] = (), *, solver=True
) -> list:
    """The runs as :class:`Group` s, ordered by solver (as registered) and then by the values
    that differ. ``cell_keys``: the config keys the experiment's cells set (they vary within
    a group); ``not_in_key``: the experiment's keys that do not change a record; ``solver``:
    whether the label starts with the solver (False for an experiment that uses none; its
    label is then the differing values, or ``"default"``)."""
    from wbc.solvers import available_solvers

    ignore = (*NEVER, *cell_keys, *not_in_key)
    flat = [{k: v for k, v in flatten(r.config).items() if not _ignored(k, ignore)} for r in runs]
    varying = varying_keys(flat)
    # solver options that differ between runs of one solver (not just between solvers)
    by_solver: dict[str, list[dict]] = {}
    for f in flat:
        by_solver.setdefault(str(f.get("solver.name")), []).append(f)
    shown = [
        k
        for k in varying
        if k.startswith("solver.options.")
        and any(len({_canon(f.get(k)) for f in fs}) > 1 for fs in by_solver.values())
    ]
    groups: dict[str, list] = {}
    values: dict[str, dict] = {}
    for r, f in zip(runs, flat):
        v = {k: f.get(k) for k in varying}
        groups.setdefault(_canon(v), []).append(r)
        values[_canon(v)] = v
    order = list(available_solvers())
    out = []
    for key, rs in groups.items():
        v = values[key]
        rest = [
            f"{k}={_canon(v[k]) if isinstance(v[k], list | dict) else v[k]}"
            for k in varying
            if not k.startswith("solver.")
        ]
        head = [solver_label(rs[0].config, shown)] if solver else []
        label = ", ".join([*head, *rest]) or "default"
        out.append(Group(values=v, label=label, runs=tuple(rs)))
    name = lambda g: str(flatten(g.runs[0].config).get("solver.name"))  # noqa: E731
    out.sort(key=lambda g: (order.index(name(g)) if name(g) in order else len(order), g.label))
    return out
