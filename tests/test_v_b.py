"""Sec. V-B in a reduced form: a hip primitive and two expert attractors, all met."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hydra.errors import HydraException
from omegaconf import OmegaConf
from vb_cells import as_run, assert_refused, compose_cell

from experiments import _vb
from experiments._app import CONF_DIR, Run
from experiments.v_b import EXPERIMENT, run
from wbc._io import load_json
from wbc.errors import InvalidInputError, ShapeError, UnknownNameError
from wbc.promp import PRIORITY_ABLATIONS
from wbc.solvers import available_solvers


def cfg(*overrides):
    return compose_cell("v_b", ["duration=1.5", *overrides])


@pytest.fixture(scope="module")
def records():
    overrides = {s: [f"solver={s}"] for s in ("bayesian", "qp", "damped")}
    overrides["equal"] = ["priorities=equal"]
    overrides["sampled"] = ["stochastic=true", "trial=1"]
    overrides["seed1"] = ["seed=1"]
    configs = {k: cfg(*o) for k, o in overrides.items()}
    out = {k: EXPERIMENT.run_cell(c, None) for k, c in configs.items()}
    out["runs"] = {k: as_run(configs[k], out[k], f"runs/{k}", overrides[k]) for k in overrides}
    return out


def test_bayesian_meets_all_three_tasks(records):
    r = records["bayesian"]
    assert r["failure"] == ""
    mx = r["max_error"]
    assert mx["left_hand"] < 1e-3 and mx["right_hand"] < 1e-3  # experts: within 1 mm
    assert mx["hip_height"] < 0.02  # the hip stays at 2.5 m within 2 cm (demos: σ ≈ 8 mm)
    assert mx["hip"] < 0.06  # and within the primitive's spread (σ_x ≈ 6 cm) of its mean
    # the hip really moved along its primitive (x from -0.75 towards 0.75 m)
    assert r["hip_path"][-1][0] - r["hip_path"][0][0] > 0.5


def test_the_hip_yields_where_it_was_demonstrated_loosely(records):
    # weight_shares: every task is realised (6 compatible rows on 13 joints), shares sum to 1
    sh = records["bayesian"]["shares"]
    assert np.all(sh["left_hand"] > 1.9 / 13) and np.all(sh["right_hand"] > 1.9 / 13)
    total = sum(np.asarray(v) for v in sh.values())
    np.testing.assert_allclose(total, 1.0, atol=1e-9)
    # per direction: the hip yields more in x (demonstrated sd ≈ 6 cm) than in height
    # (≈ 8 mm), by a wide margin, at every instant; equal priorities yield in height ≥ 5× more
    learned = 1 - np.asarray(records["bayesian"]["hip_direction_share"])
    equal = 1 - np.asarray(records["equal"]["hip_direction_share"])
    sd = np.asarray(records["bayesian"]["hip_sd"])
    assert np.all(sd[:, 0] > 3 * sd[:, 1])
    assert np.all(learned[:, 0] > 3 * learned[:, 1])
    assert np.all(equal[:, 1] > 5 * learned[:, 1])
    # and that is what keeps the height: equal priorities give a larger height error
    eq, le = records["equal"]["max_error"], records["bayesian"]["max_error"]
    assert eq["hip_height"] > 2 * le["hip_height"]


def test_sampled_commands_differ_but_stay_within_the_spread(records):
    s, d = records["sampled"], records["bayesian"]
    assert s["failure"] == "" and s["stochastic"]
    assert not np.allclose(s["hip_path"], d["hip_path"])
    assert s["max_error"]["hip_height"] < 0.03
    assert s["max_error"]["left_hand"] < 1e-3


def test_another_seed_draws_other_demonstrations(records):
    a, b = records["bayesian"], records["seed1"]
    assert b["failure"] == ""
    assert not np.allclose(a["hip_mean"], b["hip_mean"])


def test_qp_is_bayesian_without_limits(records):
    np.testing.assert_allclose(
        records["qp"]["hip_path"], records["bayesian"]["hip_path"], atol=1e-6
    )


def test_cells_are_every_solver_the_ablations_and_the_trials():
    solvers = [s for s in available_solvers() if (CONF_DIR / "solver" / f"{s}.yaml").is_file()]
    cells = EXPERIMENT.cells(cfg(), [])
    expected = [[f"solver={s}"] for s in solvers]
    expected += [[f"priorities={m}"] for m in PRIORITY_ABLATIONS[1:]]
    expected += [["stochastic=true", f"trial={k}"] for k in range(5)]
    assert cells == expected
    assert {"bayesian", "qp", "damped", "nullspace"} <= set(solvers)
    few = EXPERIMENT.cells(cfg("solvers=[qp]", "ablations=[equal]", "trials=1", "solver=qp"), [])
    assert few == [["solver=qp"], ["priorities=equal"], ["stochastic=true", "trial=0"]]
    opts = EXPERIMENT.cells(
        cfg("solvers=[qp]", "trials=0", "ablations=[]", "+solver_options={qp: {backend: osqp}}"), []
    )
    assert opts == [["solver=qp", "++solver.options.backend=osqp"]]
    # the keys that only choose cells are not in a cell's key: same run folder
    a, b = cfg("trials=2", "solvers=[qp]"), cfg()
    conf = [OmegaConf.to_container(c, resolve=True) for c in (a, b)]
    assert EXPERIMENT.folder_name(conf[0]) == EXPERIMENT.folder_name(conf[1])


def test_report_has_a_row_per_run_and_groups_the_trials(records, tmp_path):
    runs = records["runs"]
    # a second trial of the same config joins the sampled row; another seed is its own row
    trial2 = cfg("stochastic=true", "trial=2")
    extra = as_run(trial2, EXPERIMENT.run_cell(trial2, None), "runs/t2", ("trial=2",))
    paths = EXPERIMENT.report(cfg("frames=false"), [*runs.values(), extra], tmp_path)
    table = (tmp_path / "v_b.md").read_text()
    rows = [line for line in table.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(rows) == 1 + 6  # header; bayesian, sampled, equal, damped, qp; seed=1
    for name in (
        "bayesian(form=one_step), learned, seed=0 |",
        "qp(backend=daqp), learned",
        "damped(lam=0.01), learned",
        "bayesian(form=one_step), equal",
        "bayesian(form=one_step), learned, seed=1 |",
    ):
        assert sum(name in r for r in rows) == 1, name
    assert "sampled (2 of 2 runs, mean ± sd)" in table
    doc = load_json(tmp_path / "summary.json", kind="wbc.experiments.v_b.summary", version=3)
    assert sum(row["n_runs"] for row in doc["rows"]) == len(runs) + 1  # no run dropped
    r = next(row for row in doc["rows"] if row["label"].startswith("qp"))
    q = records["qp"]["final_error"]["hip"]
    assert r["runs"][0]["result"]["final_error"]["hip"] == pytest.approx(q)
    names = {p.name for p in paths}
    assert {"summary.json", "v_b.md", "errors.png", "shares.png", "robot.png"} <= names
    assert all(p.stat().st_size > 0 for p in paths)


def test_rows_are_told_apart_by_what_differs():
    # two runs whose labels agree are named by the value that sets them apart
    base = OmegaConf.to_container(cfg(), resolve=True)
    other = json.loads(json.dumps(base))
    other["hip"]["n_basis"] = 9
    rec = {"failure": ""}
    runs = [Run(base, rec, (), Path("a"), 0.0), Run(other, rec, (), Path("b"), 0.0)]
    rows = _vb.group_rows(runs, EXPERIMENT.not_in_key, lambda c: "x", (), lambda c: ())
    assert sorted(r.label for r in rows) == ["x, hip.n_basis=12", "x, hip.n_basis=9"]


MALFORMED = [  # (overrides, error, the key it names): the domain checks of run.check
    (["solver.name=simplex"], UnknownNameError, "solver.name"),
    (["priorities=strict"], UnknownNameError, "priorities"),
    (["solvers=[bayesian,simplex]"], UnknownNameError, "solvers"),
    (["ablations=[strict]"], UnknownNameError, "ablations"),
    (["dt=0"], InvalidInputError, "dt"),
    (["dt=0.007"], InvalidInputError, "dt"),  # 1.5 s is not a multiple of 7 ms
    (["hands.left_target=[1.0,2.0,3.0]"], ShapeError, "hands.left_target"),
    (["hip.n_demos=1"], InvalidInputError, "hip.n_demos"),
    (["trials=-1"], InvalidInputError, "trials"),
]


@pytest.mark.parametrize(("overrides", "error", "param"), MALFORMED)
def test_malformed_config(overrides, error, param):
    assert_refused(EXPERIMENT, run.check, cfg(*overrides), error, param)


@pytest.mark.parametrize(
    "bad", ["hip.n_demos=ten", "stochastic=maybe", "hands.kp=[1]", "hip.n_demo=3"]
)
def test_types_and_keys_are_the_schemas(bad):
    with pytest.raises(HydraException):
        cfg(bad)


def test_frames_follow_the_hip_and_mark_the_primitive(records, tmp_path):
    # the frame camera looks down on the primitive's mean hip and draws its green cross
    # there: green pixels at the image centre at every time, none there when the mark is
    # moved 1 m away; the frames figure and a video are written
    from experiments.v_b import figures
    from wbc.robots import get_robot

    runs = records["runs"]
    row = _vb.Row("bayesian", [runs["bayesian"]], False)
    view = figures._follow(row.runs[0].record, 1.0, 0.2)
    plant, bodies = _vb._marked_plant(get_robot(run.ROBOT), 1, 0.2, True)

    def green(img):
        r, g, b = (img[..., k].astype(int) for k in range(3))
        return (g > 150) & (r < 150) & (b < 180)

    far = lambda t: [((x + 1.0, y, z), c) for (x, y, z), c in view["markers"](t)]  # noqa: E731
    for t in (0.0, 1.0):
        img = _vb._render(
            plant, bodies, row.runs[0].record, [t], view["camera"], view["markers"], (120, 100)
        )[0]
        assert green(img)[40:60, 50:70].sum() > 10
        img = _vb._render(plant, bodies, row.runs[0].record, [t], view["camera"], far, (120, 100))[
            0
        ]
        assert green(img)[40:60, 50:70].sum() == 0
    plant.close()
    assert figures.render([row], tmp_path / "frames.png").stat().st_size > 0
    (mp4,) = figures.videos([row], tmp_path / "videos", fps=2.0, size=(96, 72))
    assert mp4.name == "bayesian.mp4" and mp4.stat().st_size > 500
