"""Corrupted ProMP and Rollout files: every one ends in FileFormatError, or loads unchanged.

A seeded fuzz (a few hundred files per kind, well under a second) truncates, flips bits,
overwrites byte runs and rewrites single fields with another dtype or shape. The loader may
only raise :class:`FileFormatError`; a file it accepts must load to exactly the saved
object (the corruption hit bytes without meaning, e.g. a zip timestamp).
"""

from __future__ import annotations

import collections
import io

import numpy as np
import pytest

from wbc.control import Rollout
from wbc.errors import FileFormatError
from wbc.promp import ProMP

#: Corrupted files per kind of artefact.
N_FILES = 300


def _promp() -> ProMP:
    ts = np.linspace(0.0, 1.0, 50)
    demos = [(ts, np.c_[np.sin(ts + 0.1 * i), np.cos(ts) * (1 + 0.05 * i)]) for i in range(4)]
    return ProMP.fit(demos, n_basis=5)


def _rollout() -> Rollout:
    N = 4
    return Rollout(
        times=np.arange(N) * 0.1,
        q=np.arange(2 * N, dtype=float).reshape(N, 2),
        qd=np.ones((N, 2)),
        qdd=np.zeros((N, 2)),
        tau=np.full((N, 2), 2.0),
        tau_applied=np.full((N, 2), 1.0),
        tau_max=[1.0, np.inf],
        qd_max=[2.0, 3.0],
        joint_names=("a", "b"),
        dt=0.1,
        task_names=("t",),
        task_positions={"t": np.zeros((N, 3))},
        task_active=np.ones((N, 1), dtype=bool),
        contact_tick=[1],
        contact_geoms=[("g1", "g2")],
        contact_bodies=[("b1", "b2")],
        contact_distance=[-0.001],
        contact_position=[[0.0, 0.1, 0.2]],
        timing=np.full((N, 5), 1e-5),
        recorded=("tasks", "contacts", "timing"),
        meta={"robot": "x", "nested": [1, 2, {"a": None}]},
    )


def _same_promp(a: ProMP, b: ProMP) -> bool:
    return (
        a.n_dims == b.n_dims
        and a.duration == b.duration
        and a.basis == b.basis
        and np.array_equal(a.mean_w, b.mean_w)
        and np.array_equal(a.cov_w, b.cov_w)
    )


def _same_rollout(a: Rollout, b: Rollout) -> bool:
    da, db = a.to_dict(), b.to_dict()
    for key, va in da.items():
        vb = db[key]
        if isinstance(va, np.ndarray):
            if va.dtype != vb.dtype or not np.array_equal(va, vb):
                return False
        elif isinstance(va, dict) and key == "task_positions":
            if set(va) != set(vb) or not all(np.array_equal(va[k], vb[k]) for k in va):
                return False
        elif va != vb:
            return False
    return True


def _fields(path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _savez(fields: dict) -> bytes:
    buf = io.BytesIO()  # np.savez pickles an object array: the loader must refuse it
    np.savez(buf, **fields)
    return buf.getvalue()


def _retyped(a: np.ndarray, how: int) -> np.ndarray:
    """A field rewritten with another dtype or shape (the value kept where it can be)."""
    numeric = a.dtype.kind in "biuf"
    if how == 0:
        return a.astype(np.complex128) if numeric else a.astype(object)
    if how == 1:
        return a.astype(np.float16) if numeric else a.astype("S")
    if how == 2:
        return a.astype(str)  # "0.1" in a float field must not become 0.1
    if how == 3:
        return a.astype(np.float32) if numeric else np.zeros(a.shape)
    if how == 4:
        return np.zeros((2, *a.shape))
    if how == 5:
        return a.astype(np.int64) if a.dtype.kind == "b" else a.astype(bool)
    return np.array([a, a], dtype=object)  # pickled


def _corrupt(raw: bytes, fields: dict, rng: np.random.Generator) -> tuple[bytes, str, str]:
    """A corrupted copy of the file: ``(bytes, category, detail)``."""
    kind = int(rng.integers(0, 5))
    if kind == 0:
        n = int(rng.integers(0, len(raw)))
        return raw[:n], "truncated", f"to {n} bytes"
    if kind == 1:
        b = bytearray(raw)
        for _ in range(int(rng.integers(1, 20))):
            b[int(rng.integers(0, len(b)))] ^= 1 << int(rng.integers(0, 8))
        return bytes(b), "bit flips", ""
    if kind == 2:
        b = bytearray(raw)
        i, n = int(rng.integers(0, len(b))), int(rng.integers(1, 16))
        b[i : i + n] = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        return bytes(b), "overwritten bytes", f"{n} at {i}"
    g = dict(fields)
    key = sorted(g)[int(rng.integers(0, len(g)))]
    if kind == 3:
        g.pop(key)
        return _savez(g), "field removed", key
    how = int(rng.integers(0, 7))
    g[key] = _retyped(g[key], how)
    return _savez(g), "field retyped", f"{key} as {g[key].dtype}{g[key].shape}"


@pytest.mark.parametrize("kind", ["promp", "rollout"])
def test_only_file_format_errors_escape(tmp_path, kind):
    original = _promp() if kind == "promp" else _rollout()
    cls, same = (ProMP, _same_promp) if kind == "promp" else (Rollout, _same_rollout)
    good = tmp_path / "good.npz"
    original.save(good)
    assert same(cls.load(good), original)  # the uncorrupted file loads
    raw, fields = good.read_bytes(), _fields(good)
    rng = np.random.default_rng(2026)
    refused = collections.Counter()
    path = tmp_path / "bad.npz"
    for _ in range(N_FILES):
        data, category, detail = _corrupt(raw, fields, rng)
        path.write_bytes(data)
        try:
            loaded = cls.load(path)
        except FileFormatError as exc:
            assert exc.path == path
            refused[category] += 1
            continue
        # Accepted: only when the corruption changed nothing the object holds.
        assert same(loaded, original), f"{category} {detail}"
    print(f"{kind}: {sum(refused.values())} of {N_FILES} refused: {dict(refused)}")
    assert sum(refused.values()) > N_FILES // 2


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("mean_w", lambda a: a.astype(np.complex128), "dtype complex128 is refused"),
        ("mean_w", lambda a: a.astype(np.float16), "dtype float16 is refused"),
        ("mean_w", lambda a: a.astype(np.float32), "'mean_w' has dtype float32"),
        ("mean_w", lambda a: a.astype(str), "'mean_w' has dtype <U"),
        ("duration", lambda a: np.array(str(a)), "'duration' has dtype <U"),
        ("duration", lambda a: np.array([a]), "'duration' has 1 dimensions"),
        ("n_dims", lambda a: np.array(float(a)), "'n_dims' has dtype float64"),
        ("n_dims", lambda a: np.array(True), "'n_dims' has dtype bool"),
        ("cov_w", lambda a: a.astype(np.longdouble), "is refused"),
    ],
)
def test_promp_field_of_another_dtype_is_refused(tmp_path, field, value, match):
    """Values that numpy would convert (float16, strings of digits, a bool for an int) are
    refused, not converted."""
    good = tmp_path / "good.npz"
    _promp().save(good)
    f = _fields(good)
    f[field] = value(f[field])
    (tmp_path / "bad.npz").write_bytes(_savez(f))
    with pytest.raises(FileFormatError, match=match):
        ProMP.load(tmp_path / "bad.npz")


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("tau", lambda a: a.astype(np.complex64), "dtype complex64 is refused"),
        ("tau_applied", lambda a: a.astype(np.float16), "dtype float16 is refused"),
        ("q", lambda a: a.astype(str), "'q' has dtype <U"),
        ("dt", lambda a: np.array("0.1"), "'dt' has dtype <U"),
        ("task_active", lambda a: a.astype(np.int64), "'task_active' has dtype int64"),
        ("contact_tick", lambda a: a.astype(float), "'contact_tick' has dtype float64"),
        ("joint_names", lambda a: a.astype("S"), "dtype |S1 is refused"),
        ("task_position_0", lambda a: a.astype(np.float32), "'task_position_0' has dtype"),
        ("version", lambda a: np.array(2.0), "no integer version"),
    ],
)
def test_rollout_field_of_another_dtype_is_refused(tmp_path, field, value, match):
    good = tmp_path / "good.npz"
    _rollout().save(good)
    f = _fields(good)
    f[field] = value(f[field])
    (tmp_path / "bad.npz").write_bytes(_savez(f))
    with pytest.raises(FileFormatError, match=match):
        Rollout.load(tmp_path / "bad.npz")


def test_object_array_and_altered_data_are_refused(tmp_path):
    good = tmp_path / "good.npz"
    _promp().save(good)
    f = _fields(good)
    f["mean_w"] = np.array([{"a": 1}], dtype=object)
    buf = io.BytesIO()
    np.savez(buf, **f)
    (tmp_path / "obj.npz").write_bytes(buf.getvalue())
    with pytest.raises(FileFormatError, match="refused"):
        ProMP.load(tmp_path / "obj.npz")
    # One bit of mean_w's data flipped: the member's CRC no longer matches.
    raw = bytearray(good.read_bytes())
    data = np.asarray(_fields(good)["mean_w"]).tobytes()
    at = bytes(raw).index(data) + 3
    raw[at] ^= 0x10
    (tmp_path / "flip.npz").write_bytes(bytes(raw))
    with pytest.raises(FileFormatError, match="CRC"):
        ProMP.load(tmp_path / "flip.npz")


def test_deeply_nested_meta_is_a_file_format_error(tmp_path):
    good = tmp_path / "good.npz"
    _rollout().save(good)
    f = _fields(good)
    f["meta"] = np.array("[" * 100_000 + "]" * 100_000)
    (tmp_path / "bad.npz").write_bytes(_savez(f))
    with pytest.raises(FileFormatError, match="inconsistent"):
        Rollout.load(tmp_path / "bad.npz")
