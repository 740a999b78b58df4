"""Saving artefacts safely: atomic writes, and versioned JSON that loads without code."""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
import zipfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from wbc.errors import FileFormatError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success it is synced and moved onto
    ``path`` with ``os.replace``, so a reader never sees a half-written file. Parent folders
    are created."""
    p = Path(os.fspath(path))
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # as open() would (mkstemp makes it 0600)
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _plain(x: Any) -> Any:
    """numpy scalars and arrays as JSON-ready Python values."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None if np.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def save_json(path: str | os.PathLike, data: dict, *, kind: str, version: int) -> Path:
    """Write ``{"format": kind, "version": version, **data}`` atomically, as plain JSON."""
    doc = {"format": kind, "version": int(version), **_plain(data)}
    with atomic_open(path, "w") as f:
        json.dump(doc, f, indent=2, allow_nan=False)
        f.write("\n")
    return Path(path)


def load_json(path: str | os.PathLike, *, kind: str, version: int) -> dict:
    """Read a file written by :func:`save_json`, checking its kind and version."""
    p = Path(os.fspath(path))
    try:
        with open(p) as f:
            doc = json.load(f)
    except FileNotFoundError as exc:
        raise FileFormatError(p, "no such file") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(p, f"not a readable JSON file ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != kind:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise FileFormatError(p, f"expected a {kind!r} file, got format {got!r}")
    if doc.get("version") != version:
        raise FileFormatError(
            p,
            f"unsupported version {doc.get('version')!r} of {kind!r} "
            f"(this wbc reads version {version})",
        )
    return doc


#: The kinds a field of an ``.npz`` artefact may be declared with (:func:`check_fields`):
#: ``float`` is float64 only (a float16, float32 or long double field would be converted, so
#: it is refused), ``int`` any integer, ``bool``, ``str`` unicode.
FIELD_KINDS = ("float", "int", "bool", "str")

#: dtype kinds an archive may hold at all; complex, object (pickle), bytes, void and
#: datetime arrays are refused, as are floats other than 32 and 64 bits.
_NPY_KINDS = "biufU"
#: A deflated member may not declare more than this many times the archive's size.
_MAX_INFLATE = 1100


def _kind_ok(dtype: np.dtype, kind: str) -> bool:
    if kind == "float":
        return dtype.kind == "f" and dtype.itemsize == 8
    if kind == "int":
        return dtype.kind in "iu"
    if kind == "bool":
        return dtype.kind == "b"
    return dtype.kind == "U"


def _read_npy(p: Path, key: str, data: bytes) -> np.ndarray:
    """One ``.npy`` member, parsed without pickle, its declared size checked before use."""
    from numpy.lib import format as npy

    f = io.BytesIO(data)
    version = npy.read_magic(f)
    if version == (1, 0):
        shape, fortran, dtype = npy.read_array_header_1_0(f)
    elif version == (2, 0):
        shape, fortran, dtype = npy.read_array_header_2_0(f)
    else:
        raise FileFormatError(p, f"field {key!r}: unsupported .npy version {version}")
    if dtype.hasobject or dtype.kind not in _NPY_KINDS or dtype.fields is not None:
        raise FileFormatError(p, f"field {key!r}: dtype {dtype} is refused (object, complex, …)")
    if dtype.kind == "f" and dtype.itemsize not in (4, 8):
        raise FileFormatError(p, f"field {key!r}: dtype {dtype} is refused (float16, longdouble)")
    if not all(isinstance(d, int) and d >= 0 for d in shape):
        raise FileFormatError(p, f"field {key!r}: bad shape {shape}")
    count = math.prod(shape)
    offset = f.tell()
    if dtype.itemsize == 0 or len(data) - offset != count * dtype.itemsize:
        raise FileFormatError(
            p,
            f"field {key!r}: declares {count} x {dtype.itemsize} bytes, holds {len(data) - offset}",
        )
    arr = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
    return arr.reshape(shape, order="F" if fortran else "C").copy()


def _read_npz(p: Path, raw: bytes, what: str) -> dict[str, np.ndarray]:
    buf = io.BytesIO(raw)
    if not zipfile.is_zipfile(buf):
        raise FileFormatError(p, f"not a .npz archive of a {what}")
    out: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(buf) as zf:
        for info in zf.infolist():
            name = info.filename
            if not name.endswith(".npy"):
                raise FileFormatError(p, f"member {name!r} is not a .npy array")
            key = name[:-4]
            if key in out:
                raise FileFormatError(p, f"field {key!r} appears twice")
            if info.compress_type == zipfile.ZIP_STORED:
                limit = len(raw)
            elif info.compress_type == zipfile.ZIP_DEFLATED:
                limit = _MAX_INFLATE * len(raw)
            else:
                raise FileFormatError(p, f"field {key!r}: unsupported compression")
            if info.file_size > limit:
                raise FileFormatError(p, f"field {key!r}: declares {info.file_size} bytes")
            out[key] = _read_npy(p, key, zf.read(info))  # zf.read checks the CRC
    return out


def load_npz(path: str | os.PathLike, what: str) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` archive at ``path``, read without pickle.

    ``what`` names the kind of file in the error messages. Each member's CRC is checked and
    its ``.npy`` header parsed and checked against its size before any array is made.
    Arrays of a dtype no artefact holds (object, complex, float16, long double, bytes,
    structured, datetime) are refused, not converted. Checking the ``format`` and
    ``version`` fields, and each field's kind and shape (:func:`check_fields`), is the
    caller's.

    Raises
    ------
    FileFormatError
        A missing, unreadable or corrupt file (truncated, altered bytes, a bad member), or
        one that is not an ``.npz`` archive: every way the bytes can be wrong ends here.
    """
    p = Path(os.fspath(path))
    if not p.is_file():
        raise FileFormatError(p, "no such file")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FileFormatError(p, f"cannot read the file ({exc})") from exc
    try:
        return _read_npz(p, raw, what)
    except FileFormatError:
        raise
    except Exception as exc:
        # zipfile and numpy's header parser raise a grab-bag for corrupt bytes (BadZipFile,
        # ValueError, EOFError, NotImplementedError, RuntimeError, SyntaxError, TokenError,
        # struct.error, UnicodeDecodeError, ...): each means the same, a corrupt file.
        raise FileFormatError(p, f"cannot read the file ({type(exc).__name__}: {exc})") from exc


def check_fields(
    path: str | os.PathLike,
    fields: dict[str, np.ndarray],
    schema: dict[str, tuple[str, int | None]],
    default: tuple[str, int | None] | None = None,
) -> None:
    """Check the kind and number of dimensions of every field of an ``.npz`` artefact.

    ``schema`` maps a field to ``(kind, ndim)`` (kind one of :data:`FIELD_KINDS`, ndim
    ``None`` for any); fields not in it are checked against ``default`` (``None``: not
    checked). Missing fields are not checked here.

    Raises
    ------
    FileFormatError
        A field of another kind (e.g. a float field stored as strings, integers or float32)
        or number of dimensions: refused, not converted.
    """
    for key, arr in fields.items():
        spec = schema.get(key, default)
        if spec is None:
            continue
        kind, ndim = spec
        if not _kind_ok(arr.dtype, kind):
            raise FileFormatError(path, f"field {key!r} has dtype {arr.dtype}, expected {kind}")
        if ndim is not None and arr.ndim != ndim:
            raise FileFormatError(
                path, f"field {key!r} has {arr.ndim} dimensions {arr.shape}, expected {ndim}"
            )
