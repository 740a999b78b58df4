"""Table III from every run in an output folder: the tables, the figures, ``summary.json``.

The runs are grouped into rows by their configuration without ``rep`` (one row = the
reproductions of one primitive, one method, one variant, one seed, ...): every run lands in
exactly one row of ``summary.json`` and of the "All rows" table, whatever it was made with
(another backend, another λ, another seed, another prior). The paper's layout is drawn for
each *base* found (the configuration without what a cell chooses: primitive, method,
variant; so one per seed, prior, ... that scored rows were run with), the λ of ``damped``
tuned on that base's tuning seed.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from experiments._plots import pyplot, save_figure
from experiments.table3 import scene
from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.table3.summary"
SUMMARY_VERSION = 3  # 3: every run of the folder, rows keyed by their configuration
SOLVER_CONF = Path(__file__).resolve().parent.parent / "conf" / "solver"
#: Keys that say how many cells there are or where they go, not what one computes.
IGNORED = ("rep", "n_reproductions", "solvers", "lambdas", "tune_seed", "out", "experiment")
#: Keys a cell chooses on top of its base config (besides ``solver.*``).
CELL_KEYS = ("primitive", "adapt", "stochastic", "priority", "robust", "mismatch.enabled")
METHOD_ORDER = ("before", "bayesian", "qp", "hqp", "damped", "nullspace")
TUNED = "damped"  # the solver whose λ is tuned

#: The paper's Table III (Sec. V-E), per primitive: avoidance rate before adaptation, after
#: adaptation, with the standard (λI) approaches; final end-effector error [cm] (mean, std)
#: after adaptation and with the standard approaches.
PAPER = {
    "bottle": {
        "before": 0.0,
        "after": 0.9,
        "std": 1.0,
        "err_after": (0.48, 0.23),
        "err_std": (12.83, 4.57),
    },
    "peg": {
        "before": 0.1,
        "after": 1.0,
        "std": 1.0,
        "err_after": (0.67, 0.23),
        "err_std": (3.21, 1.45),
    },
    "button": {
        "before": 0.3,
        "after": 1.0,
        "std": 1.0,
        "err_after": (0.45, 0.51),
        "err_std": (2.12, 1.53),
    },
}


# ----------------------------------------------------------------------------------------
# configurations as flat {dotted key: value} dicts, runs grouped into rows


def flat(config: dict, prefix: str = "") -> dict:
    """``config`` as {dotted key: value}; lists and empty mappings as their JSON text (so
    every value is hashable); ``hydra`` and ``defaults`` left out."""
    out = {}
    for k, v in config.items():
        if not prefix and k in ("hydra", "defaults"):
            continue
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flat(v, key + "."))
        elif isinstance(v, dict | list | tuple):
            out[key] = json.dumps(v, sort_keys=True)
        else:
            out[key] = v
    return out


def _is_cell_key(key: str) -> bool:
    return key in CELL_KEYS or key == "solver" or key.startswith("solver.")


def base_of(cfg, seed: int | None = None) -> dict:
    """The flat base config of ``cfg`` (a DictConfig or a flat dict): without what a cell
    chooses and without :data:`IGNORED`; ``seed`` replaced if given."""
    f = cfg if isinstance(cfg, dict) else flat(OmegaConf.to_container(cfg, resolve=True))
    base = {k: v for k, v in f.items() if not _is_cell_key(k) and k not in IGNORED}
    if seed is not None:
        base["seed"] = seed
    return base


@functools.lru_cache(maxsize=16)
def _solver_yaml(name: str) -> str | None:
    path = SOLVER_CONF / f"{name}.yaml"
    if not path.is_file():
        return None
    return json.dumps(OmegaConf.to_container(OmegaConf.load(path), resolve=True))


def solver_defaults(name: str) -> dict | None:
    """The ``options`` of the solver config group option ``name`` (None: no such option)."""
    text = _solver_yaml(name)
    return None if text is None else (json.loads(text).get("options") or {})


@dataclass
class Group:
    """The runs of one configuration but ``rep`` (one row), sorted by ``rep``."""

    config: dict  # flat, without IGNORED
    runs: list

    @property
    def records(self) -> list[dict]:
        return [r.record for r in self.runs]

    @property
    def reps(self) -> list[int]:
        return [int(r.config["rep"]) for r in self.runs]

    def get(self, key: str, default=None):
        return self.config.get(key, default)

    @property
    def method(self) -> str:
        return "before" if not self.config["adapt"] else str(self.config["solver.name"])

    @property
    def options(self) -> dict:
        pre = "solver.options."
        return {k[len(pre) :]: v for k, v in self.config.items() if k.startswith(pre)}


def groups(runs) -> list[Group]:
    """``runs`` grouped by their configuration without :data:`IGNORED` (a reproduction seen
    twice, e.g. from two sweeps into one folder, is kept once: same configuration, same
    record)."""
    by: dict[tuple, Group] = {}
    for r in runs:
        f = {k: v for k, v in flat(r.config).items() if k not in IGNORED}
        key = tuple(sorted(f.items(), key=lambda kv: kv[0]))
        g = by.setdefault(key, Group(f, []))
        if int(r.config["rep"]) not in g.reps:
            g.runs.append(r)
    out = list(by.values())
    for g in out:
        g.runs.sort(key=lambda r: int(r.config["rep"]))
    return out


def _want(base: dict, prim: str, method: str, *, options: dict | None = None, **sel) -> dict:
    """The flat config of the row ``method`` of ``prim`` on ``base``: the solver's group
    options (``options`` on top), learned priorities, deterministic, robust, nominal plant
    unless ``sel`` says otherwise (``sampled``, ``priority``, ``robust``, ``mismatch``)."""
    solver = "bayesian" if method == "before" else method
    want = {
        **base,
        "primitive": prim,
        "adapt": method != "before",
        "solver.name": solver,
        "stochastic": bool(sel.get("sampled", False)),
        "priority": sel.get("priority", "learned"),
        "robust": bool(sel.get("robust", True)),
        "mismatch.enabled": bool(sel.get("mismatch", False)),
    }
    opts = {**(solver_defaults(solver) or {}), **(options or {})}
    want.update(flat({"solver": {"options": opts}}) if opts else {"solver.options": "{}"})
    return want


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(_eq(a[k], b[k]) for k in a)


def _eq(x, y) -> bool:
    if isinstance(x, bool) or isinstance(y, bool):
        return x is y
    if isinstance(x, int | float) and isinstance(y, int | float):
        return float(x) == float(y)
    return x == y


def find_group(gs: list[Group], want: dict) -> Group | None:
    """The group whose configuration is ``want`` (numbers compared as numbers)."""
    return next((g for g in gs if _same(g.config, want)), None)


def sweep_groups(gs: list[Group], base: dict) -> list[Group]:
    """The damped groups of the λ sweep on ``base`` (its seed the tuning seed): the damped
    group options but λ, the nominal or the mismatched plant."""
    out = []
    for g in gs:
        if g.method != TUNED or "lam" not in g.options:
            continue
        lam = g.options["lam"]
        if not isinstance(lam, int | float) or isinstance(lam, bool):
            continue
        want = _want(
            base,
            g.config["primitive"],
            TUNED,
            options={"lam": lam},
            mismatch=g.config["mismatch.enabled"],
        )
        if _same(g.config, want):
            out.append(g)
    return out


def tuned_lambdas(gs: list[Group], base: dict, *, lambdas=None, reps=None) -> dict:
    """Per (primitive, mismatch), the λ of ``damped`` with the smallest mean final error on
    the sweep of ``base`` (a failed reproduction counts as not avoiding and is left out of
    the mean; a λ whose reproductions all failed is not chosen).

    ``lambdas``: only these λ, and a (primitive, mismatch) is tuned only once every one of
    them has a group; ``reps``: only these reproductions, and each λ's group must hold
    all of them (how ``cells`` waits for a complete sweep). None: every group found."""
    cands: dict[tuple, dict[float, list[dict]]] = {}
    for g in sweep_groups(gs, base):
        lam = float(g.options["lam"])
        if lambdas is not None and not any(_eq(lam, v) for v in lambdas):
            continue
        recs = [r.record for r in g.runs if reps is None or int(r.config["rep"]) in reps]
        if reps is not None and len(recs) != len(set(reps)):
            continue
        key = (g.config["primitive"], bool(g.config["mismatch.enabled"]))
        cands.setdefault(key, {})[lam] = recs
    best = {}
    for key, by_lam in cands.items():
        if lambdas is not None and len(by_lam) != len({float(v) for v in lambdas}):
            continue  # the sweep is not complete yet
        means = {lam: stats(recs)["final_error_cm_mean"] for lam, recs in by_lam.items()}
        means = {lam: m for lam, m in means.items() if not math.isnan(m)}
        if means:
            best[key] = min(sorted(means), key=means.get)
    return best


# ----------------------------------------------------------------------------------------
# statistics and rows


def stats(records: list[dict]) -> dict:
    """Avoidance rate and final-error statistics of one row's reproductions.

    A reproduction whose solver or simulation failed counts as not avoiding and is left out
    of the error statistics (``n_failed`` says how many)."""
    avoided = [r["contact"] is False for r in records]
    errors = np.array(
        [r["final_error_cm"] for r in records if r["contact"] is not None], dtype=float
    )
    return {
        "n_reproductions": len(records),
        "n_failed": sum(r["contact"] is None for r in records),
        "avoidance_rate": float(np.mean(avoided)) if records else math.nan,
        "final_error_cm_mean": float(np.mean(errors)) if errors.size else math.nan,
        "final_error_cm_std": float(np.std(errors, ddof=1)) if errors.size > 1 else math.nan,
        "saturated_ticks": sum(int(r.get("saturated_ticks") or 0) for r in records),
    }


def label(f: dict, reference: dict | None = None) -> str:
    """A short name of the flat config ``f``: the method, the solver options other than its
    config group's (λ always for damped), the variant, and every other key whose value
    differs from ``reference`` (a flat base config)."""
    method = "before" if not f["adapt"] else str(f["solver.name"])
    parts = [method]
    defaults = solver_defaults(str(f["solver.name"])) or {}
    dflat = flat({"solver": {"options": defaults}}) if defaults else {}
    for k in sorted(x for x in f if x.startswith("solver.options.")):
        if method == "before":
            break
        if (k == "solver.options.lam" and method == TUNED) or not _eq(f[k], dflat.get(k)):
            parts.append(
                f"{k[len('solver.options.') :]}={f[k]:g}"
                if k.endswith(".lam")
                else f"{k[len('solver.options.') :]}={f[k]}"
            )
    if f.get("robust") is False and _promp(f):
        parts.append("not robust")
    if f.get("priority", "learned") != "learned":
        parts.append(f"priority={f['priority']}")
    if f.get("stochastic"):
        parts.append("sampled")
    if f.get("mismatch.enabled"):
        parts.append("mismatch")
    if reference is not None:
        for k, v in sorted(base_of(f).items()):
            if k not in reference or not _eq(v, reference[k]):
                parts.append(f"{k}={v}")
    return " ".join(parts)


def _promp(f: dict) -> bool:
    tr = f.get("tracking", "auto")
    if tr != "auto":
        return tr == "promp"
    return not (f["adapt"] and f["solver.name"] in ("damped", "nullspace"))


def path_deviation_mm(sampled: Group, det: Group) -> float:
    """The largest distance [mm] between a sampled reproduction's end-effector path and the
    deterministic one of the same ``rep``, over time and reproductions (nan if none pairs)."""
    by_rep = {int(r.config["rep"]): r.record for r in det.runs}
    devs = []
    for r in sampled.runs:
        a, b = r.record, by_rep.get(int(r.config["rep"]))
        if b is not None and "path" in a and "path" in b:
            if np.shape(a["path"]) == np.shape(b["path"]):
                d = np.linalg.norm(np.subtract(a["path"], b["path"]), axis=1)
                devs.append(1000.0 * float(d.max()))
    return max(devs) if devs else math.nan


def row(g: Group, varying: list[str], reference: dict, gs: list[Group]) -> dict:
    """The summary row of group ``g``: what it is, the config values that vary between the
    rows of the folder, its statistics."""
    f = g.config
    out = {
        "primitive": f["primitive"],
        "method": g.method,
        "label": label(f, reference),
        "solver": f["solver.name"],
        "options": g.options,
        "tracking": g.records[0].get("tracking"),
        "robust": bool(g.records[0].get("robust", False)),
        "priority": f["priority"],
        "sampled": bool(f["stochastic"]),
        "mismatch": bool(f["mismatch.enabled"]),
        "seed": int(f["seed"]),
        "config": {k: f.get(k) for k in varying},
        "reps": g.reps,
        **stats(g.records),
    }
    if g.method == TUNED and "lam" in g.options:
        out["lam"] = float(g.options["lam"])
    if f["stochastic"]:
        twin = find_group(gs, {**f, "stochastic": False})
        if twin is not None:
            out["sampled_path_deviation_mm"] = path_deviation_mm(g, twin)
    return out


def _sort_key(r: dict):
    order = {m: i for i, m in enumerate(METHOD_ORDER)}
    return (
        r["seed"],
        scene.PRIMITIVES.index(r["primitive"]) if r["primitive"] in scene.PRIMITIVES else 9,
        r["mismatch"],
        order.get(r["method"], 99),
        r["method"],
        not r["robust"],
        r["sampled"],
        list(ABLATION_LABELS).index(r["priority"]) if r["priority"] in ABLATION_LABELS else 9,
        r["priority"],
        r.get("lam", 0.0),
        r["label"],
    )


# ----------------------------------------------------------------------------------------
# the paper's layout, per base


@dataclass
class Table:
    """The paper's layout on one base: the rows of its groups, λ tuned on its tuning seed."""

    base: dict
    tune_seed: int
    groups: list
    lam: dict  # (primitive, mismatch) -> λ
    sweep: list  # groups of the λ sweep

    def find(self, prim: str, method: str, **sel) -> Group | None:
        options = None
        if method == TUNED:
            lam = self.lam.get((prim, bool(sel.get("mismatch", False))))
            if lam is None:
                return None
            options = {"lam": lam}
        return find_group(self.groups, _want(self.base, prim, method, options=options, **sel))


def tables(gs: list[Group], cfg) -> list[Table]:
    """One :class:`Table` per base that has scored rows (rows other than ``damped``: the
    tuning seed alone makes none), the base of ``cfg`` first."""
    ref = base_of(cfg)
    bases: dict[tuple, dict] = {}
    for g in gs:
        if g.method != TUNED:
            b = base_of(g.config)
            bases.setdefault(tuple(sorted(b.items(), key=lambda kv: kv[0])), b)
    ordered = sorted(bases.values(), key=lambda b: (not _same(b, ref), b.get("seed", 0)))
    out = []
    for b in ordered:
        seed = int(b["seed"])
        t = cfg.tune_seed if (cfg.tune_seed is not None and seed == cfg.seed) else seed + 1
        tune_base = {**b, "seed": t}
        out.append(
            Table(
                base=b,
                tune_seed=int(t),
                groups=[g for g in gs if _same(base_of(g.config), b)],
                lam=tuned_lambdas(gs, tune_base),
                sweep=sweep_groups(gs, tune_base),
            )
        )
    return out


def _fmt(mean: float, std: float) -> str:
    if mean is None or math.isnan(mean):
        return "—"
    return f"{mean:.2f} ± {std:.2f}" if not math.isnan(std) else f"{mean:.2f}"


def _cell(g: Group | None) -> str:
    """``avoidance rate · error mean ± std [cm]`` of a group."""
    if g is None:
        return "—"
    s = stats(g.records)
    fails = f" ({s['n_failed']} failed)" if s["n_failed"] else ""
    return (
        f"{s['avoidance_rate']:.1f} · "
        f"{_fmt(s['final_error_cm_mean'], s['final_error_cm_std'])}{fails}"
    )


def main_rows(solvers: list[str]) -> list[tuple]:
    """Rows of the main table: label, method, selection, key of the paper's number."""
    promp = [s for s in solvers if s not in ("damped", "nullspace")]
    rows = [("Before adaptation", "before", {}, "before")]
    for s in promp:
        rows.append((f"After adaptation: {s}", s, {}, "after"))
        rows.append((f"After adaptation: {s}, sampled", s, {"sampled": True}, "after"))
    if "damped" in solvers:
        rows.append(
            ("Std. approach: damped (λI, λ tuned on other reproductions)", "damped", {}, "std")
        )
    if "nullspace" in solvers:
        rows.append(("Std. approach: nullspace (strict)", "nullspace", {}, None))
    if promp:
        rows.append((f"{promp[0]} without robust tracking", promp[0], {"robust": False}, None))
    return rows


#: Rows of the priority-ablation table.
ABLATION_LABELS = {
    "learned": "learned, time-varying (default)",
    "time_average": "time average (fixed in time)",
    "equal": "equal",
    "literal": "literal Σ_u/dt",
}


def solvers_in(gs: list[Group], cfg) -> list[str]:
    """The solvers of the rows: ``cfg.solvers`` in its order, then any other found."""
    found = {g.config["solver.name"] for g in gs if g.config["adapt"]}
    return [s for s in cfg.solvers if s in found] + sorted(found - set(cfg.solvers))


def markdown(t: Table, solvers: list[str]) -> str:
    """Table III laid out as in the paper, ours beside the paper's numbers (in brackets), then
    the priority ablation, the model mismatch and the λ sweep."""
    prims = scene.PRIMITIVES
    head = "| | " + " | ".join(p.capitalize() for p in prims) + " |\n|---|" + "---|" * len(prims)
    rows = main_rows(solvers)
    lines = ["**Obstacle avoidance rate** — ours (paper)", "", head]
    for lab, m, sel, key in rows:
        cells = []
        for p in prims:
            g = t.find(p, m, **sel)
            ours = "—" if g is None else f"{stats(g.records)['avoidance_rate']:.1f}"
            paper = f" ({PAPER[p][key]:.1f})" if key else ""
            cells.append(ours + paper)
        lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    lines += ["", "**Final end-effector error [cm]**, mean ± std — ours (paper)", "", head]
    for lab, m, sel, key in rows:
        cells = []
        for p in prims:
            g = t.find(p, m, **sel)
            s = None if g is None else stats(g.records)
            ours = "—" if s is None else _fmt(s["final_error_cm_mean"], s["final_error_cm_std"])
            pk = {"after": "err_after", "std": "err_std"}.get(key)
            paper = f" ({PAPER[p][pk][0]:.2f} ± {PAPER[p][pk][1]:.2f})" if pk else ""
            if m == TUNED and (p, False) in t.lam:
                ours += f" [λ = {t.lam[p, False]:g}]"
            cells.append(ours + paper)
        lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    scored = [g for g in t.groups]
    n = sorted({len(g.runs) for g in scored})
    failed = sum(stats(g.records)["n_failed"] for g in scored)
    devs = []
    for g in scored:
        if g.config["stochastic"]:
            twin = find_group(t.groups, {**g.config, "stochastic": False})
            if twin is not None and not math.isnan(d := path_deviation_mm(g, twin)):
                devs.append(d)
    sampled = (
        f" Sampled: the commands drawn from the ProMP controllers' Gaussians (seeded per "
        f"reproduction); their paths stay within {max(devs):.2f} mm of the deterministic "
        "ones (largest distance over time, reproductions, rows)."
        if devs
        else ""
    )
    missing = [
        f"{p}{' (mismatch)' if mm else ''}: λ = {lam:g}"
        for (p, mm), lam in sorted(t.lam.items())
        if t.find(p, TUNED, mismatch=mm) is None
    ]
    lines += [
        "",
        f"{'/'.join(map(str, n))} reproductions per cell (seed {t.base['seed']}; λ tuned on "
        f"seed {t.tune_seed}); {failed} failed solves or simulations in all. Prior: "
        "`DefaultPrior` N(−k_d q̇, σ² I) (a damping prior, not a learned joint-space ProMP). "
        'The paper reports no strict-hierarchy row; its "Std. approaches" row is Σ_q = I, '
        f"Σ_ẍ = λI (our `damped`).{sampled}",
    ]
    if missing:
        lines += [
            "",
            "No scored damped run at the λ chosen on the tuning reproductions: "
            + "; ".join(missing)
            + " (run the experiment again).",
        ]
    cell_head = "avoidance rate · final error [cm] (mean ± std)"
    promp = [s for s in solvers if s not in ("damped", "nullspace")]
    for title, mm, robust, methods in (
        ("**Priority ablation** (nominal plant)", False, True, promp),
        ("**Priority ablation, model mismatch**", True, True, promp[:1]),
        ("**Priority ablation without robust tracking** (nominal plant)", False, False, promp[:1]),
    ):
        body, ablated = [], False
        for m in methods:
            for a, lab in ABLATION_LABELS.items():
                cells = [_cell(t.find(p, m, priority=a, mismatch=mm, robust=robust)) for p in prims]
                if any(c != "—" for c in cells):
                    body.append(f"| {m}: {lab} | " + " | ".join(cells) + " |")
                    ablated |= a != "learned"
        if ablated:  # a table without an ablated row is left out
            lines += ["", f"{title} — {cell_head}", "", head, *body]
    lines += ["", f"**Model mismatch** (plant ≠ controller's model) — {cell_head}", "", head]
    for lab, m, sel, _ in rows:
        cells = []
        for p in prims:
            g = t.find(p, m, mismatch=True, **sel)
            lam = f" [λ = {t.lam[p, True]:g}]" if g is not None and m == TUNED else ""
            cells.append(_cell(g) + lam)
        if any(c != "—" for c in cells):  # rows not run on the mismatched plant: left out
            lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    if t.sweep:
        lams = sorted({float(g.options["lam"]) for g in t.sweep})
        lines += [
            "",
            f"**λ sweep of damped on the tuning reproductions** (seed {t.tune_seed}: other "
            f"objects than the scored ones) — {cell_head}",
            "",
            "| primitive, plant | " + " | ".join(f"λ = {v:g}" for v in lams) + " |",
            "|---|" + "---|" * len(lams),
        ]
        for p in prims:
            for mm in (False, True):
                by = {
                    float(g.options["lam"]): g
                    for g in t.sweep
                    if g.config["primitive"] == p and g.config["mismatch.enabled"] == mm
                }
                if by:
                    cells = [_cell(by.get(v)) for v in lams]
                    plant = "mismatch" if mm else "nominal"
                    lines.append(f"| {p}, {plant} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def all_rows_markdown(rows: list[dict]) -> str:
    """Every row of the folder, one line each (its label names what differs from the base
    the report was asked for)."""
    lines = [
        "| primitive | run | reproductions | avoidance rate | final error [cm] | failed |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['primitive']} | {r['label']} | {r['n_reproductions']} | "
            f"{r['avoidance_rate']:.1f} | "
            f"{_fmt(r['final_error_cm_mean'], r['final_error_cm_std'])} | {r['n_failed']} |"
        )
    return "\n".join(lines) + "\n"


def summarise(cfg, runs) -> tuple[dict, list[Table], list[Group]]:
    """The summary of every run: ``rows`` (one per group, sorted), ``varying`` (the config
    keys whose values differ between rows), ``tables`` (per base: the λ chosen and swept)."""
    gs = groups(runs)
    keys = sorted({k for g in gs for k in g.config})
    varying = [k for k in keys if len({json.dumps(g.get(k)) for g in gs}) > 1]
    reference = base_of(cfg)
    rows = sorted((row(g, varying, reference, gs) for g in gs), key=_sort_key)
    ts = tables(gs, cfg)
    summary = {
        "rows": rows,
        "varying": varying,
        "tables": [
            {
                "base": {k: v for k, v in t.base.items() if k in varying},
                "seed": int(t.base["seed"]),
                "tune_seed": t.tune_seed,
                "lambda_chosen": [
                    {"primitive": p, "mismatch": mm, "lam": lam}
                    for (p, mm), lam in sorted(t.lam.items())
                ],
                "lambda_sweep": sorted(
                    (
                        {
                            "primitive": g.config["primitive"],
                            "mismatch": bool(g.config["mismatch.enabled"]),
                            "lam": float(g.options["lam"]),
                            **stats(g.records),
                        }
                        for g in t.sweep
                    ),
                    key=lambda s: (s["primitive"], s["mismatch"], s["lam"]),
                ),
            }
            for t in ts
        ],
        "paper": PAPER,
    }
    return summary, ts, gs


# ----------------------------------------------------------------------------------------
# figures

#: How each method is drawn in the path figure: colour, line style, width, z-order
#: (``qp`` dashed over a wide, pale ``bayesian``: the two coincide where they agree).
STYLE = {
    "before": ("tab:red", "-", 1.2, 2),
    "bayesian": ("tab:blue", "-", 3.2, 3),
    "qp": ("navy", (0, (3, 2)), 1.1, 5),
    "hqp": ("tab:cyan", (0, (1, 1.5)), 1.4, 4),
    "damped": ("tab:orange", "-.", 1.3, 4),
    "nullspace": ("tab:purple", (0, (5, 1, 1, 1, 1, 1)), 1.3, 4),
}


def _main_methods(t: Table, solvers: list[str]) -> list[str]:
    return [
        "before",
        *[s for s in solvers if s not in ("damped", "nullspace")],
        *[s for s in ("damped", "nullspace") if s in solvers],
    ]


def _legend(method: str, t: Table, prim: str) -> str:
    if method == TUNED and (prim, False) in t.lam:
        return f"damped (λ = {t.lam[prim, False]:g})"
    if method == "nullspace":
        return "nullspace (strict)"
    return "before adaptation" if method == "before" else method


def plot_paths(t: Table, solvers: list[str], path: Path) -> Path:
    """End-effector paths of every main method (nominal plant, deterministic, learned
    priorities) in side and top view, per primitive: the wall, the object area, the targets
    (black +), and where each method touched the wall (× in its colour)."""
    plt = pyplot()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    methods = _main_methods(t, solvers)
    fig, axes = plt.subplots(2, len(scene.PRIMITIVES), figsize=(16, 9.5), squeeze=False)
    for col, prim in enumerate(scene.PRIMITIVES):
        side, top = axes[0, col], axes[1, col]
        handles = []
        targets = {}
        for method in methods:
            g = t.find(prim, method)
            if g is None:
                continue
            color, ls, lw, z = STYLE.get(method, ("k", ":", 1.0, 4))
            n_hit = 0
            for r in g.records:
                targets[tuple(np.round(r["target"], 6))] = r["target"]
                if "path" not in r:
                    continue
                x = np.asarray(r["path"])
                kw = dict(
                    color=color,
                    ls=ls,
                    lw=lw,
                    alpha=0.55 if method == "bayesian" else 0.9,
                    zorder=z,
                    solid_capstyle="butt",
                )
                side.plot(x[:, 0], x[:, 2], **kw)
                top.plot(x[:, 0], x[:, 1], **kw)
                pts = np.asarray(r.get("contact_points") or np.zeros((0, 3))).reshape(-1, 3)
                if pts.size:
                    n_hit += 1
                    mk = dict(marker="x", color=color, ms=6, mew=1.6, ls="none", zorder=6)
                    side.plot(pts[:, 0], pts[:, 2], **mk)
                    top.plot(pts[:, 0], pts[:, 1], **mk)
            text = f"{_legend(method, t, prim)}: {n_hit}/{len(g.records)} touch the wall"
            handles.append(Line2D([], [], color=color, ls=ls, lw=max(lw, 1.5), label=text))
        if targets:
            tg = np.array(list(targets.values()))
            side.plot(tg[:, 0], tg[:, 2], "k+", ms=8, mew=1.5, zorder=7)
            top.plot(tg[:, 0], tg[:, 1], "k+", ms=8, mew=1.5, zorder=7)
            handles.append(Line2D([], [], color="k", marker="+", ls="none", label="targets"))
        handles.append(
            Line2D([], [], color="0.2", marker="x", ls="none", label="contact with the wall")
        )
        (wx, wy, wz), (hx, hy, hz) = scene.WALL_POS, scene.WALL_HALF
        side.add_patch(Rectangle((wx - hx, wz - hz), 2 * hx, 2 * hz, color="0.35", alpha=0.8))
        top.add_patch(Rectangle((wx - hx, wy - hy), 2 * hx, 2 * hy, color="0.35", alpha=0.8))
        (cx, cy), a = scene.AREA_CENTER, scene.AREA_HALF
        top.add_patch(Rectangle((cx - a, cy - a), 2 * a, 2 * a, fill=False, ls="--", color="k"))
        side.axhline(0.0, color="0.5", lw=1)
        side.set_title(f"{prim}: side view (wall in grey)")
        side.set_xlabel("x [m]")
        side.set_ylabel("z [m]")
        top.set_title(f"{prim}: top view (object area dashed)")
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]")
        for ax in (side, top):
            ax.set_aspect("equal", adjustable="datalim")
            ax.grid(alpha=0.25)
        side.legend(handles=handles, loc="upper right", fontsize=7.5, framealpha=0.9)
    fig.suptitle(
        f"Table III: end-effector paths per method (seed {t.base['seed']}, nominal plant, "
        "deterministic, learned priorities; qp dashed over bayesian)"
    )
    fig.tight_layout()
    save_figure(fig, path)
    return path


FRAME_TIMES = (0.5, 0.9, 1.3, 2.0)  # [s] of the frames
MEDIA_PRIMITIVE = "bottle"


def render_media(t: Table, solvers: list[str], out: Path) -> list[Path]:
    """Frames of the lowest ``rep`` of each main method of the bottle (one row a method, at
    :data:`FRAME_TIMES`, the last one clipped to the end of the motion) from the close side
    camera, contact points marked, and an MP4 of each (``videos/bottle_<method>.mp4``)."""
    from experiments.table3 import media, run

    rows, written = {}, []
    for method in _main_methods(t, solvers):
        g = t.find(MEDIA_PRIMITIVE, method)
        if g is None or "q" not in g.records[0]:
            continue
        rec = g.records[0]
        robot = run.robot_named(g.runs[0].config["robot"]["name"])
        end = float(rec["path_dt"]) * (len(rec["q"]) - 1)
        times = [min(tt, end) for tt in FRAME_TIMES]
        rows[f"{_legend(method, t, MEDIA_PRIMITIVE)}\nrep {g.reps[0]}"] = media.render(
            robot, rec, MEDIA_PRIMITIVE, times
        )
        frames = media.render(robot, rec, MEDIA_PRIMITIVE)  # VIDEO_FPS frames a second
        path = out / "videos" / f"{MEDIA_PRIMITIVE}_{method}.mp4"
        written.append(media.save_video(frames, path, fps=media.VIDEO_FPS))
    if rows:
        written.insert(
            0,
            media.frames_grid(
                rows,
                out / f"frames_{MEDIA_PRIMITIVE}.png",
                titles=[f"t = {tt:.1f} s" for tt in FRAME_TIMES],
                suptitle=(
                    f"Table III, {MEDIA_PRIMITIVE}: the same object (seed {t.base['seed']}), "
                    "each method; the wall edge-on in the middle, contacts marked"
                ),
            ),
        )
    return written


def write(cfg, runs, out: Path, *, media: bool = True, priorities: bool = True) -> list[Path]:
    """Summarise ``runs``, write ``summary.json``, ``table3.md``, ``paths.png``, and with
    ``media`` the frames and the videos, with ``priorities`` ``priorities.png`` (+ ``.json``:
    computed from the config, not from the runs); print the table; return the paths
    written."""
    from experiments.table3 import priorities as prio

    out.mkdir(parents=True, exist_ok=True)
    summary, ts, gs = summarise(cfg, runs)
    solvers = solvers_in(gs, cfg)
    parts = ["# Table III (paper Sec. V-E) on the simulated Panda\n"]
    ref = base_of(cfg)
    for t in ts:
        extra = [
            f"{k}={v}"
            for k, v in sorted(t.base.items())
            if k != "seed" and (k not in ref or not _eq(v, ref[k]))
        ]
        head = f"## Seed {t.base['seed']}" + (f" ({', '.join(extra)})" if extra else "")
        parts += [head + "\n", markdown(t, solvers)]
    parts += [
        "## All rows\n",
        "Every run in the folder, grouped by its configuration without `rep` (the run names "
        "what differs from the asked configuration).\n",
        all_rows_markdown(summary["rows"]),
    ]
    text = "\n".join(parts)
    paths = [save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)]
    with atomic_open(out / "table3.md", "w") as f:
        f.write(text)
    paths.append(out / "table3.md")
    if ts:
        paths.append(plot_paths(ts[0], solvers, out / "paths.png"))
        if media:
            paths += render_media(ts[0], solvers, out)
    if priorities:
        paths += [prio.figure(cfg, out / "priorities.png"), out / "priorities.json"]
    print(text)
    return paths
