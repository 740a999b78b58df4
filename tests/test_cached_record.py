"""experiments._common.cached_record: a saved record is reused only when it checks out.

A hand-edited value (the issue: a summary went from 0.16 to 166.6 cm), a removed key, a
partial file, a NaN, another configuration or schema: each is recomputed, never trusted.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest
from omegaconf import OmegaConf

from experiments._common import DIGEST_KEY, _digest, cached_record
from wbc.errors import InvalidInputError

KIND, VERSION = "wbc.tests.record", 1
SCHEMA = {"final_error_cm": (float, type(None)), "contact": (bool, type(None)), "index": int}


class Counter:
    """``compute`` for cached_record: a record from an independent formula, counting calls."""

    def __init__(self, error_cm: float = 0.16):
        self.calls = 0
        self.error_cm = error_cm

    def __call__(self) -> dict:
        self.calls += 1
        return {
            "final_error_cm": np.float64(self.error_cm),
            "contact": False,
            "index": np.int64(3),
            "path": np.arange(6.0).reshape(3, 2),
        }


def _cfg(seed=0):
    return OmegaConf.create({"seed": seed, "dt": 0.002, "n_reproductions": 10, "out": "x"})


def _get(path, compute, cfg=None, schema=SCHEMA):
    cfg = _cfg() if cfg is None else cfg
    return cached_record(path, compute, cfg, kind=KIND, version=VERSION, schema=schema)


def _edit(path, change):
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))


def test_a_valid_record_is_reused(tmp_path):
    path, compute = tmp_path / "rep.json", Counter()
    rec, computed = _get(path, compute)
    assert computed and compute.calls == 1
    again, computed = _get(path, compute)
    assert not computed and compute.calls == 1
    assert again["final_error_cm"] == rec["final_error_cm"] == 0.16
    assert again["path"] == rec["path"].tolist()
    assert again[DIGEST_KEY] == _digest(again)
    # Keys that do not change what a record computes: still reused.
    cfg = OmegaConf.create({"seed": 0, "dt": 0.002, "n_reproductions": 99, "out": "y"})
    assert not _get(path, compute, cfg)[1]


@pytest.mark.parametrize(
    "change",
    [
        lambda d: d.update(final_error_cm=166.6),  # the hand edit
        lambda d: d.pop("contact"),  # the missing key that crashed the report
        lambda d: d["path"][0].__setitem__(0, 5.0),  # a value deep inside
        lambda d: d.update(contact=1),  # true -> 1: equal in Python, not the same record
        lambda d: d["config"].update(seed=1),  # the configuration edited to match
        lambda d: d.pop(DIGEST_KEY),  # a record from before digests
        lambda d: d.update(extra="x"),
    ],
)
def test_an_edited_record_is_recomputed(tmp_path, caplog, change):
    path, compute = tmp_path / "rep.json", Counter()
    _get(path, compute)
    _edit(path, change)
    with caplog.at_level(logging.WARNING, logger="experiments"):
        rec, computed = _get(path, compute)
    assert computed and compute.calls == 2
    assert rec["final_error_cm"] == 0.16 and rec["contact"] is False
    assert "not reused" in caplog.text
    # The file was rewritten and is valid again.
    assert not _get(path, compute)[1] and compute.calls == 2
    assert json.loads(path.read_text())["final_error_cm"] == 0.16


def test_a_consistent_forgery_is_still_checked(tmp_path):
    """A record whose digest was recomputed after the edit passes the digest: it is still
    refused for a non-finite number, a schema violation or another configuration."""
    path, compute = tmp_path / "rep.json", Counter()

    def forge(change):
        _get(path, compute)
        _edit(path, change)
        doc = json.loads(path.read_text())
        doc[DIGEST_KEY] = _digest(doc)
        path.write_text(json.dumps(doc))  # json writes NaN and Infinity as such

    for change in (
        lambda d: d.update(final_error_cm=float("nan")),
        lambda d: d["path"][1].__setitem__(1, float("inf")),
        lambda d: d.update(final_error_cm="0.16"),  # a string where the schema has a float
        lambda d: d.update(index=True),  # a bool is not an int
        lambda d: d.pop("index"),
        lambda d: d["config"].update(dt=0.001),
    ):
        forge(change)
        calls = compute.calls
        rec, computed = _get(path, compute)
        assert computed and compute.calls == calls + 1
        assert rec["final_error_cm"] == 0.16
    # Without a schema the types are not checked, but the rest still is.
    forge(lambda d: d.update(index="three"))
    assert not _get(path, compute, schema=None)[1]
    assert _get(path, compute)[1]


@pytest.mark.parametrize("keep", [0, 10, 0.5, 0.99])
def test_a_partial_or_corrupt_file_is_recomputed(tmp_path, keep):
    path, compute = tmp_path / "rep.json", Counter()
    _get(path, compute)
    raw = path.read_bytes()
    path.write_bytes(raw[: int(keep * len(raw)) if isinstance(keep, float) else keep])
    rec, computed = _get(path, compute)
    assert computed and rec["final_error_cm"] == 0.16


def test_another_configuration_kind_or_version_is_recomputed(tmp_path):
    path, compute = tmp_path / "rep.json", Counter()
    _get(path, compute)
    assert _get(path, compute, _cfg(seed=1))[1]
    assert not _get(path, compute, _cfg(seed=1))[1]
    assert cached_record(path, compute, _cfg(1), kind="other", version=VERSION)[1]
    assert cached_record(path, compute, _cfg(1), kind="other", version=2)[1]


def test_a_computed_record_that_misses_the_schema_is_not_saved(tmp_path):
    path = tmp_path / "rep.json"
    with pytest.raises(InvalidInputError, match="'contact'"):
        _get(path, lambda: {"final_error_cm": 0.1, "index": 1})
    assert not path.exists()
