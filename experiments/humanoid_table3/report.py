"""The humanoid Table III report: rows per primitive × method, a markdown table, the paths.

A row aggregates the reproductions (cells) of one primitive, method (and variant label) and
``priority`` (the ProMP tasks' priorities: ``learned``, or the ablation the row ran with;
``null`` for ``placo``, whose weights are set by hand):

- ``avoidance_rate``: the fraction of the completed reproductions in which no robot body
  touched the wall;
- ``final_error_cm_mean`` / ``_std``: the palm's distance to the target at the end [cm]
  (``std`` with ddof = 0; 0 for one reproduction);
- ``fall_rate``: the fraction that fell (the base more than ``fall_drop`` below its start
  height, or a body other than the soles on the floor or the table);
- ``cone_violation_pct``: the commanded contact forces outside the exact friction cones, %
  of all ticks of the row; ``saturated_ticks_mean``: ticks per reproduction where MuJoCo
  clipped a torque;
- ``n_reproductions`` (completed), ``n_failed`` (a solver failure or an unstable simulation
  ended the reproduction: recorded, not scored) and ``status`` (``ok``, ``refused: …`` for a
  method the controller refuses, ``failed: …`` where every reproduction failed).

Rates and errors are ``null`` where no reproduction completed.

The priority ablation (:func:`ablation_markdown`, :data:`ABLATION_FIGURE`): for each method
with an ablated row, its learned row and each ablation side by side per primitive (avoidance
rate · final error · fall rate); the palm paths of each priority of the first such method.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments._plots import pyplot, save_figure
from experiments.humanoid_table3 import library, scene
from wbc._io import atomic_open, save_json

SUMMARY_KIND = "wbc.experiments.humanoid_table3.summary"
SUMMARY_VERSION = 2  # 2: the rows' priority, ablation_markdown
METHOD_ORDER = ("before", "bayesian", "qp", "hqp", "nullspace", "damped", "placo")
PRIORITY_ORDER = ("learned", "time_average", "equal", "literal")
PRIORITY_LABELS = {
    "learned": "learned, time-varying",
    "time_average": "time average (fixed in time)",
    "equal": "equal (c I)",
    "literal": "literal Σ_u/dt",
}
ABLATION_FIGURE = "humanoid_table3_ablation.png"


def _order(key: tuple) -> tuple:
    """Sort key of ``(primitive, name[, priority])``: primitive, method, name, priority (a
    name from :func:`label_of` carries its priority)."""
    prim, name, *rest = key
    priority = rest[0] if rest else "learned"
    if " [priority=" in name:
        name, priority = name[:-1].split(" [priority=")
    base = name.split(" (")[0]
    m = METHOD_ORDER.index(base) if base in METHOD_ORDER else len(METHOD_ORDER)
    p = PRIORITY_ORDER.index(priority) if priority in PRIORITY_ORDER else -1
    return (scene.PRIMITIVES.index(prim) if prim in scene.PRIMITIVES else 99, m, name, p)


def label_of(method: str, priority: str | None) -> str:
    """The row's name in the tables and the figures: the method, with the priority where
    it is an ablation (``bayesian [priority=equal]``)."""
    return method if priority in (None, "learned") else f"{method} [priority={priority}]"


def row_of(primitive: str, method: str, records: list[dict], priority: str | None = None) -> dict:
    """One row of the table from the records of its reproductions (module docstring)."""
    refused = [r["refused"] for r in records if r.get("refused")]
    failed = [r for r in records if not r.get("refused") and r.get("failure")]
    done = [r for r in records if not r.get("refused") and not r.get("failure")]
    row = {
        "primitive": primitive,
        "method": method,
        "priority": priority,
        "n_reproductions": len(done),
        "n_failed": len(failed),
        "avoidance_rate": None,
        "final_error_cm_mean": None,
        "final_error_cm_std": None,
        "fall_rate": None,
        "cone_violation_pct": None,
        "saturated_ticks_mean": None,
        "base_drop_cm_max": None,
        "status": "ok",
    }
    if refused:
        row["status"] = "refused: " + refused[0]
    elif not done:
        row["status"] = "failed: " + (failed[0]["failure"] if failed else "no reproduction")
    if not done:
        return row
    err = np.array([r["final_error_cm"] for r in done])
    ticks = sum(r["ticks"] for r in done)
    row.update(
        avoidance_rate=float(np.mean([not r["contact"] for r in done])),
        final_error_cm_mean=float(err.mean()),
        final_error_cm_std=float(err.std()),
        fall_rate=float(np.mean([r["fell"] for r in done])),
        cone_violation_pct=100.0 * sum(r["cone_violation_ticks"] for r in done) / ticks,
        saturated_ticks_mean=float(np.mean([r["saturated_ticks"] for r in done])),
        base_drop_cm_max=100.0 * max(r["base_drop_m"] for r in done),
    )
    if failed:
        row["status"] = f"{len(failed)} failed: " + failed[0]["failure"][:120]
    return row


def _fmt(x, spec: str) -> str:
    return "–" if x is None else format(x, spec)


def markdown(rows: list[dict]) -> str:
    head = (
        "| primitive | method | avoidance rate | final error [cm] | fall rate | "
        "cone viol. [% ticks] | saturated ticks | n | failed | status |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for r in rows:
        err = (
            "–"
            if r["final_error_cm_mean"] is None
            else f"{r['final_error_cm_mean']:.2f} ± {r['final_error_cm_std']:.2f}"
        )
        status = r["status"] if len(r["status"]) < 90 else r["status"][:87] + "..."
        lines.append(
            f"| {r['primitive']} | {label_of(r['method'], r['priority'])} "
            f"| {_fmt(r['avoidance_rate'], '.1f')} | {err} "
            f"| {_fmt(r['fall_rate'], '.1f')} | {_fmt(r['cone_violation_pct'], '.2f')} "
            f"| {_fmt(r['saturated_ticks_mean'], '.1f')} | {r['n_reproductions']} "
            f"| {r['n_failed']} | {status} |"
        )
    return head + "\n".join(lines) + "\n"


def _cell(r: dict | None) -> str:
    if r is None:
        return "–"
    if r["final_error_cm_mean"] is None:
        return r["status"][:40]
    return (
        f"{r['avoidance_rate']:.1f} · {r['final_error_cm_mean']:.2f} ± "
        f"{r['final_error_cm_std']:.2f} · {r['fall_rate']:.1f}"
    )


def ablation_markdown(rows: list[dict]) -> str:
    """The priority ablation: for each method with an ablated row, one line per priority
    (learned first), one column per primitive: avoidance rate · final error [cm] mean ± sd ·
    fall rate. ``""`` where no row is ablated."""
    methods = [
        m
        for m in dict.fromkeys(r["method"] for r in rows if r["priority"])
        if any(r["method"] == m and r["priority"] not in (None, "learned") for r in rows)
    ]
    if not methods:
        return ""
    prims = [p for p in scene.PRIMITIVES if any(r["primitive"] == p for r in rows)]
    find = {(r["primitive"], r["method"], r["priority"]): r for r in rows}
    head = "| | " + " | ".join(p.capitalize() for p in prims) + " |\n"
    head += "|---" * (len(prims) + 1) + "|\n"
    lines = []
    for m in methods:
        present = {r["priority"] for r in rows if r["method"] == m and r["priority"]}
        for pr in sorted(present, key=lambda x: (PRIORITY_ORDER + (x,)).index(x)):
            cells = " | ".join(_cell(find.get((p, m, pr))) for p in prims)
            lines.append(f"| {m}: {PRIORITY_LABELS.get(pr, pr)} | {cells} |")
    return head + "\n".join(lines) + "\n"


def figure(path: Path, groups: dict[tuple[str, str], list[dict]]) -> None:
    """The palm paths: per primitive, a side view across the wall (y, z) and a top view
    (x, y); one colour per method, the wall and the table drawn."""
    from matplotlib.patches import Rectangle

    plt = pyplot()

    prims = [p for p in scene.PRIMITIVES if any(k[0] == p for k in groups)]
    methods = sorted({k[1] for k in groups}, key=lambda n: _order(("bottle", n)))
    colors = {m: plt.cm.tab10(i % 10) for i, m in enumerate(methods)}
    # qp equals bayesian where no inequality is active: dashes over a wider solid line
    styles = ["-", "-", "--", ":", "-.", (0, (5, 1, 1, 1))]
    style = {m: styles[i % len(styles)] for i, m in enumerate(methods)}
    width = {m: 2.2 if m.split(" (")[0] == "bayesian" else 1.0 for m in methods}
    fig, axes = plt.subplots(2, len(prims), figsize=(4.2 * len(prims), 7.5), squeeze=False)
    (wx, wy, wz), (hx, hy, hz) = scene.WALL_POS, scene.WALL_HALF
    for j, prim in enumerate(prims):
        side, top = axes[0, j], axes[1, j]
        side.add_patch(Rectangle((wy - hy, wz - hz), 2 * hy, 2 * hz, color="firebrick"))
        side.axhline(scene.TABLE_TOP, color="0.5", lw=2)
        top.add_patch(Rectangle((wy - hy, wx - hx), 2 * hy, 2 * hx, color="firebrick"))
        cx, cy = scene.AREA_CENTER
        a = scene.AREA_HALF
        top.add_patch(Rectangle((cy - a, cx - a), 2 * a, 2 * a, fill=False, ls="--", ec="0.3"))
        top.axhline(0.22, color="0.5", lw=1)  # the table's near edge
        for m in methods:
            recs = [r for r in groups.get((prim, m), []) if "path" in r]
            for i, r in enumerate(recs):
                p = np.asarray(r["path"])
                kw = dict(
                    color=colors[m],
                    ls=style[m],
                    lw=width[m],
                    alpha=0.8,
                    label=m if i == 0 else None,
                )
                side.plot(p[:, 1], p[:, 2], **kw)
                top.plot(p[:, 1], p[:, 0], **kw)
                g = np.asarray(r["target"])
                side.plot(g[1], g[2], "x", color="k", ms=4)
                top.plot(g[1], g[0], "x", color="k", ms=4)
        side.plot(*scene.START[1:], "o", color="k", ms=5)
        top.plot(scene.START[1], scene.START[0], "o", color="k", ms=5)
        side.set_title(f"{prim}: side view across the wall")
        side.set_xlabel("y [m]")
        side.set_ylabel("z [m]")
        side.set_ylim(scene.TABLE_TOP - 0.01, library.OVER_Z + 0.04)
        top.set_title(f"{prim}: top view")
        top.set_xlabel("y [m]")
        top.set_ylabel("x [m]")
        for ax in (side, top):
            ax.set_xlim(-0.30, -0.03)
            ax.invert_xaxis()  # the robot's right on the right, looking forward
            ax.set_aspect("equal")
    axes[0, 0].legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def write(out: Path, groups: dict[tuple[str, str, str | None], list[dict]], meta: dict) -> dict:
    """``summary.json``, ``humanoid_table3.md`` and ``humanoid_table3.png`` under ``out``
    (and :data:`ABLATION_FIGURE` where a row is a priority ablation). ``groups``: the
    records of each (primitive, method name, priority)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = [row_of(p, m, groups[(p, m, pr)], pr) for p, m, pr in sorted(groups, key=_order)]
    abl = ablation_markdown(rows)
    md = markdown(rows)
    if abl:
        md += (
            "\n### Priority ablation (avoidance rate · final error [cm] mean ± sd · "
            "fall rate)\n\n" + abl
        )
    summary = {"rows": rows, "markdown": md, "ablation_markdown": abl, **meta}
    save_json(out / "summary.json", summary, kind=SUMMARY_KIND, version=SUMMARY_VERSION)
    with atomic_open(out / "humanoid_table3.md", "w") as f:
        f.write(md)
    # the main figure: every method with its learned priorities; the ablation figure: the
    # ablated methods, one line style per priority
    main = {(p, m): recs for (p, m, pr), recs in groups.items() if pr in (None, "learned")}
    figure(out / "humanoid_table3.png", main)
    if abl:  # the first ablated method (qp draws over bayesian where no limit is active)
        first = min(
            (m for (_, m, pr) in groups if pr not in (None, "learned")),
            key=lambda m: _order(("", m)),
        )
        sub = {(p, label_of(m, pr)): recs for (p, m, pr), recs in groups.items() if m == first}
        figure(out / ABLATION_FIGURE, sub)
    return summary
