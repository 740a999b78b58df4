"""A cell's record (experiments._app.run_cell_in / read_run): reused only when it checks out
(format, version, experiment and its version, digest, config, finite numbers); recomputed
otherwise; a record with a non-finite number is never saved."""

from __future__ import annotations

import json
from dataclasses import dataclass

import pytest
from omegaconf import OmegaConf

from experiments import _app
from wbc.errors import FileFormatError, InvalidInputError


@dataclass
class ToyConfig(_app.ExperimentConfig):
    gain: float = 1.0
    n: int = 3  # how many cells there are: not in the key


CALLS: list[float] = []


def _run_cell(cfg, folder):
    CALLS.append(cfg.gain)
    return {"x": 2.0 * cfg.gain, "nested": {"values": [1, 2, 3]}}


def _none(*args):
    return []


TOY = _app.Experiment(
    name="toy_records", schema=ToyConfig, cells=_none, run_cell=_run_cell, report=_none,
    version=3, not_in_key=("n",),
)  # fmt: skip


def cfg(**values):
    return OmegaConf.create({"experiment": "toy_records", "out": "x", "seed": 0, "gain": 1.0,
                             "n": 3, **values})  # fmt: skip


@pytest.fixture
def saved(tmp_path):
    CALLS.clear()
    run = _app.run_cell_in(TOY, cfg(), tmp_path, ["gain=1.0"])
    assert not run.reused and CALLS == [1.0] and run.record["x"] == 2.0
    return tmp_path


def test_a_valid_record_is_reused_for_an_equal_key(saved):
    run = _app.run_cell_in(TOY, cfg(n=10, out="elsewhere"), saved, ["gain=1.0"])
    assert run.reused and CALLS == [1.0] and run.record["nested"]["values"] == [1, 2, 3]
    assert run.overrides == ("gain=1.0",)
    assert (saved / "record.json").stat().st_mode & 0o777 == 0o644 & ~_umask()


def _umask() -> int:
    import os

    m = os.umask(0)
    os.umask(m)
    return m


@pytest.mark.parametrize(
    "edit",
    [
        lambda d: d["record"].update(x=0.0),  # a value edited by hand
        lambda d: d["record"].pop("nested"),  # a key removed
        lambda d: d.update(seconds=-1.0),
    ],
)
def test_an_edited_record_is_recomputed(saved, edit):
    path = saved / "record.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(FileFormatError, match="digest"):
        _app.read_run(saved, TOY)
    run = _app.run_cell_in(TOY, cfg(), saved, ["gain=1.0"])
    assert not run.reused and CALLS == [1.0, 1.0]
    assert _app.read_run(saved, TOY).record["x"] == 2.0


def _forge(path, edit):
    doc = json.loads(path.read_text())
    edit(doc)
    doc["digest"] = _app._digest(doc)  # consistent: the digest matches the edit
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    "edit, why",
    [
        (lambda d: d["config"].update(gain=5.0), "another configuration"),
        (lambda d: d.update(experiment_version=2), "version 2"),
        (lambda d: d.update(experiment="other"), "'other'"),
        (lambda d: d.update(record=[1, 2]), "no record"),
    ],
)
def test_a_consistent_forgery_is_still_checked(saved, edit, why):
    _forge(saved / "record.json", edit)
    with pytest.raises(FileFormatError, match=why):
        _app.read_run(saved, TOY, _app.OmegaConf.to_container(cfg()))
    assert not _app.run_cell_in(TOY, cfg(), saved, ["gain=1.0"]).reused


def test_a_nan_in_a_saved_record_is_refused(saved):
    path = saved / "record.json"
    text = path.read_text().replace('"x": 2.0', '"x": NaN')
    doc = json.loads(text)
    doc["digest"] = _app._digest(doc)
    path.write_text(json.dumps(doc))  # json writes NaN
    with pytest.raises(FileFormatError, match="not finite"):
        _app.read_run(saved, TOY)


@pytest.mark.parametrize("keep", [0, 10, 200])
def test_a_partial_or_corrupt_file_is_recomputed(saved, keep):
    path = saved / "record.json"
    path.write_text(path.read_text()[:keep])
    with pytest.raises(FileFormatError):
        _app.read_run(saved, TOY)
    assert not _app.run_cell_in(TOY, cfg(), saved, ["gain=1.0"]).reused


def test_a_record_with_a_non_finite_number_is_not_saved(tmp_path):
    def bad(cfg, folder):
        return {"x": float("nan")}

    exp = _app.Experiment(name="toy_nan", schema=ToyConfig, cells=_none, run_cell=bad,
                          report=_none)  # fmt: skip
    with pytest.raises(InvalidInputError, match=r"record\.x"):
        _app.run_cell_in(exp, cfg(experiment="toy_nan"), tmp_path, [])
    assert not (tmp_path / "record.json").exists()


def test_load_runs_skips_what_is_not_a_finished_run(saved, tmp_path):
    runs_root = tmp_path / "out" / "runs"
    (runs_root / "a-000000000000").mkdir(parents=True)  # a cell in flight: no record yet
    (runs_root / "b-111111111111").mkdir()
    (runs_root / "b-111111111111" / "record.json").write_text("{")  # broken
    good = runs_root / "c-222222222222"
    good.mkdir()
    (good / "record.json").write_bytes((saved / "record.json").read_bytes())
    runs = _app.load_runs(tmp_path / "out", TOY)
    assert [r.folder.name for r in runs] == ["c-222222222222"]
