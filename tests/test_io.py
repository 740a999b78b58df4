"""Versioned JSON artefacts: round trip, atomicity, typed errors for bad files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wbc._io import atomic_open, load_json, save_json
from wbc.errors import FileFormatError


def test_round_trip_with_numpy_values(tmp_path):
    p = save_json(
        tmp_path / "sub" / "r.json",
        {"a": np.float64(1.5), "b": np.arange(3), "c": float("inf")},
        kind="k",
        version=2,
    )
    doc = load_json(p, kind="k", version=2)
    assert doc == {"format": "k", "version": 2, "a": 1.5, "b": [0, 1, 2], "c": "inf"}


def test_failed_write_leaves_the_old_file(tmp_path):
    p = tmp_path / "r.json"
    save_json(p, {"x": 1}, kind="k", version=1)
    with pytest.raises(RuntimeError), atomic_open(p, "w") as f:
        f.write("{ half")
        raise RuntimeError("crash while writing")
    assert load_json(p, kind="k", version=1)["x"] == 1
    assert [q.name for q in tmp_path.iterdir()] == ["r.json"]  # no temporary left behind


@pytest.mark.parametrize(
    "content, match",
    [
        (None, "no such file"),
        ("{ not json", "not a readable JSON"),
        (json.dumps({"format": "other", "version": 1}), "expected a 'k' file"),
        (json.dumps({"format": "k", "version": 99}), "unsupported version 99"),
    ],
)
def test_bad_files(tmp_path, content, match):
    p = tmp_path / "r.json"
    if content is not None:
        p.write_text(content)
    with pytest.raises(FileFormatError, match=match) as err:
        load_json(p, kind="k", version=1)
    assert err.value.path == p
