"""Sec. V-D (Table II) reduced: one contact × object combination, fewer demonstrations.

The qualitative result: the left hand touches the table while both hands end within a few
centimetres of their targets (the paper: 2–4 cm)."""

from __future__ import annotations

import pytest

from experiments._common import compose_config
from experiments.v_d import run
from wbc.errors import UnknownNameError

BOUND_CM = 5.0  # both task errors at the end of the primitives


def _cfg(tmp_path, *overrides):
    return compose_config(
        "v_d", [f"out={tmp_path}", "demos.n_demos=5", "n_reproductions=2", *overrides]
    )


def test_left_hand_touches_table_and_both_reach(tmp_path):
    cfg = _cfg(tmp_path, "contact=blue", "object=marker", "solver=qp")
    records = run.run(cfg, quiet=True)
    assert len(records) == 2
    for r in records:
        assert r["failure"] == ""
        assert r["hand_table_contact"], "the left hand never touched the table"
        assert r["left_error_cm"] < BOUND_CM
        assert r["right_error_cm"] < BOUND_CM
    # resume: a second run reads the saved reproductions instead of simulating again
    again = run.run(cfg, quiet=True)
    assert [r["left_error_cm"] for r in again] == [r["left_error_cm"] for r in records]


def test_bad_contact_is_a_named_error(tmp_path):
    cfg = _cfg(tmp_path, "contact=purple")
    with pytest.raises(UnknownNameError, match="contact"):
        run.run(cfg, quiet=True)
