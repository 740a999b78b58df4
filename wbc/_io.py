"""Saving artefacts safely: atomic writes, and versioned JSON that loads without code."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from wbc.errors import FileFormatError


@contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file beside ``path``; on success it is synced and moved onto
    ``path`` with ``os.replace``, so a reader never sees a half-written file. Parent folders
    are created."""
    p = Path(os.fspath(path))
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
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


def load_npz(path: str | os.PathLike, what: str) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` archive at ``path``, read without pickle.

    ``what`` names the kind of file in the error messages. Raises :class:`FileFormatError`
    for a missing, unreadable or corrupt file, or one that is not an ``.npz`` archive;
    checking its ``format`` and ``version`` fields is the caller's.
    """
    import zipfile
    import zlib

    p = Path(os.fspath(path))
    if not p.is_file():
        raise FileFormatError(p, "no such file")
    try:
        with open(p, "rb") as fh:  # we own the handle: closed on every path
            data = np.load(fh, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise FileFormatError(p, f"not a .npz archive of a {what}")
            with data:
                return {key: data[key] for key in data.files}
    except FileFormatError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise FileFormatError(p, f"cannot read the file ({type(exc).__name__}: {exc})") from exc
