"""What every experiment runner shares: its Hydra entry point, the check of its overrides
against the config's defaults, resumable result files that are checked before reuse, and
sweep workers that end with their driver."""

from __future__ import annotations

import functools
import hashlib
import inspect
import json
import logging
import math
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import hydra
from hydra import compose, initialize_config_dir
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from wbc._io import _plain, load_json, save_json
from wbc.errors import FileFormatError, InvalidInputError, UnknownNameError, WbcError

log = logging.getLogger("experiments")

CONF_DIR = Path(__file__).resolve().parent / "conf"

#: Config keys that do not change what one reproduction computes (how many there are, where
#: they go): a saved record made with other values of these is still valid.
NOT_IN_RECORD_KEY = ("n_reproductions", "out", "hydra")


from experiments._app import end_with_parent  # noqa: E402  (moved; this module goes)


def hydra_cli(config_name: str, run: Callable[[DictConfig], object]) -> Callable[[], None]:
    """The ``python -m experiments.<name>.run [overrides]`` entry point of an experiment:
    Hydra composes ``conf/<config_name>.yaml`` with the overrides (``-m`` for a sweep) and
    calls ``run(cfg)``; a library error ends the process with its message and status 2."""

    @hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base=None)
    def main(cfg: DictConfig) -> None:
        from hydra.core.hydra_config import HydraConfig

        end_with_parent()  # a job of Hydra's joblib launcher (a no-op in the driver)
        try:
            check_overrides(config_name, list(HydraConfig.get().overrides.task), cfg)
            run(cfg)
        except WbcError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)

    return main


def _compose(config_name: str, overrides: Sequence[str]) -> DictConfig:
    from hydra.core.global_hydra import GlobalHydra

    try:
        if GlobalHydra.instance().is_initialized():  # inside hydra.main: its config search path
            return compose(config_name=config_name, overrides=list(overrides))
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            return compose(config_name=config_name, overrides=list(overrides))
    except (HydraException, OmegaConfBaseException) as exc:  # a typo key, a bad override
        msg = " ".join(str(exc).split())  # one line
        raise InvalidInputError("overrides", f"{msg} (conf/{config_name}.yaml)") from exc


def compose_config(config_name: str, overrides=()) -> DictConfig:
    """``conf/<config_name>.yaml`` composed with Hydra ``overrides`` (as on the command line),
    checked by :func:`check_overrides`.

    Raises
    ------
    InvalidInputError, UnknownNameError
        An override Hydra cannot apply (a key that is not in the config: ``param`` is
        ``"overrides"``), a value of another type than the config's default, or a key added
        with ``+`` that the config does not have (``param`` names the key).
    """
    overrides = [str(o) for o in overrides]
    cfg = _compose(config_name, overrides)
    check_overrides(config_name, overrides, cfg)
    return cfg


#: Keys of a composed config that are not checked (Hydra's own settings).
_UNCHECKED = ("hydra",)


def _group_overrides(overrides: Sequence[str]) -> list[str]:
    """The overrides that choose a config group option (``solver=qp``, ``robot@x=planar3``,
    ``hydra/launcher=joblib``): the reference config is composed with these."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except (HydraException, OmegaConfBaseException) as exc:
        raise InvalidInputError("overrides", " ".join(str(exc).split())) from exc
    out = []
    for text, o in zip(overrides, parsed):
        group = o.key_or_group
        if (CONF_DIR / group).is_dir() or group.startswith("hydra/"):
            out.append(text)
    return out


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean (true or false)"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "a list"
    return "a mapping"


def _same_kind(default: Any, value: Any) -> bool:
    if default is None:
        return True  # a null default takes anything
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int):
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(default, float):  # an integer is a number too (dt=1)
        return isinstance(value, int | float) and not isinstance(value, bool)
    if isinstance(default, str):
        return isinstance(value, str)
    if isinstance(default, list):
        return isinstance(value, list)
    return isinstance(value, dict)


@functools.lru_cache(maxsize=16)
def _solver_params(name: str) -> frozenset[str]:
    """The keyword options of the solver registered as ``name`` (its class's signature)."""
    from wbc.solvers import get_solver

    cls = type(get_solver(name))
    return frozenset(list(inspect.signature(cls.__init__).parameters)[1:])


def _solver_options(node: dict) -> tuple[set[str], bool] | None:
    """For the ``options`` of a ``{name: <solver>, options: {...}}`` node: the solver's own
    option names, and whether it passes other settings to a backend (``backend_options``)."""
    from wbc.solvers import available_solvers

    name = node.get("name")
    if not isinstance(name, str) or name not in available_solvers():
        return None
    params = set(_solver_params(name))
    return params, "backend_options" in params


def _collection_entry(default: dict) -> Any:
    """For a mapping of named entries of one form (``methods``, ``case_defs``: at least two
    entries, all lists or all mappings with the same keys), an entry; else None."""
    values = list(default.values())
    if len(values) < 2:
        return None
    if all(isinstance(v, list) for v in values):
        return values[0]
    if all(isinstance(v, dict) for v in values) and all(
        v.keys() == values[0].keys() for v in values
    ):
        return values[0]
    return None


def _check_node(default: Any, value: Any, key: str, source: str, extra: set[str]) -> None:
    if not _same_kind(default, value):
        raise InvalidInputError(
            key,
            f"expected {_kind(default)}, as its default in {source}, got {value!r} "
            f"({_kind(value)})",
        )
    if isinstance(default, dict) and default:
        solver = _solver_options(default) if "options" in default else None
        entry = _collection_entry(default)
        for k, v in value.items():
            sub = f"{key}.{k}" if key else str(k)
            if not key and k in _UNCHECKED:
                continue
            if k in default:
                known = solver[0] if (k == "options" and solver) else set()
                _check_node(default[k], v, sub, source, known)
            elif k in extra:
                continue  # an option of the solver not in the yaml: the solver checks it
            elif entry is not None:
                _check_node(entry, v, sub, source, set())  # a new named entry, same form
            else:
                known = sorted(set(default) | extra)
                hint = ""
                if "backend_options" in extra:
                    hint = "settings of the solver's backend go in backend_options"
                raise UnknownNameError(sub, str(k), known, hint)
        if entry is None:  # an entry of a collection may be removed (~methods.x), not a key
            for k in default:
                if k not in value:
                    sub = f"{key}.{k}" if key else str(k)
                    raise InvalidInputError(sub, f"missing (it is in {source})")
    elif isinstance(default, list) and default and isinstance(value, list):
        kinds = {_kind(d) for d in default}
        if len(kinds) == 1 and not isinstance(default[0], dict):
            for i, v in enumerate(value):
                _check_node(default[0], v, f"{key}[{i}]", source, set())


@functools.lru_cache(maxsize=64)
def _reference(config_name: str, groups: tuple[str, ...]) -> dict:
    """The defaults of a config with these group choices, as plain containers (read only)."""
    return OmegaConf.to_container(_compose(config_name, groups), resolve=True)


def check_overrides(config_name: str, overrides: Sequence[str], cfg: DictConfig) -> None:
    """Check a composed config against the defaults of ``conf/<config_name>.yaml``.

    The reference is the config composed with the group choices among ``overrides`` only
    (``solver=qp``, ``robot=planar3``). Every key of ``cfg`` must be in the reference (a key
    added with ``+`` is refused, except an option of the chosen solver that its yaml does
    not list: the solver checks those; a solver's backend settings go in
    ``solver.options.backend_options``), every key of the reference must be in ``cfg``, and
    every value must be of the default's type: booleans are ``true``/``false`` (``adapt=no``
    is the string ``"no"`` to OmegaConf and is refused), integers are integers
    (``seed=abc``, ``seed=1.5`` refused), numbers are numbers (an integer is accepted),
    strings are strings, lists and mappings alike. A null default takes any value.

    Raises
    ------
    UnknownNameError
        A key that the config does not have (``param`` the dotted key, ``known`` the keys
        beside it).
    InvalidInputError
        A value of another type, or a missing key (``param`` the dotted key).
    """
    ref = _reference(config_name, tuple(_group_overrides(overrides)))
    got = OmegaConf.to_container(cfg, resolve=True)
    _check_node(ref, got, "", f"conf/{config_name}.yaml", set())


def record_config(cfg: DictConfig) -> dict:
    """The configuration a record is valid for, in its saved (JSON) form."""
    conf = OmegaConf.to_container(cfg, resolve=True)
    conf = {k: v for k, v in conf.items() if k not in NOT_IN_RECORD_KEY}
    return json.loads(json.dumps(_plain(conf)))


#: The key of a saved record holding the SHA-256 of the rest of its content.
DIGEST_KEY = "digest"


def _digest(doc: dict) -> str:
    """SHA-256 of a record's content (every key but :data:`DIGEST_KEY`), in canonical JSON."""
    body = {k: v for k, v in doc.items() if k != DIGEST_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))  # NaN: checked apart
    return hashlib.sha256(text.encode()).hexdigest()


def _non_finite(x: Any, where: str = "") -> str | None:
    """The first key holding a NaN or infinite float, else None (JSON floats can be neither;
    ``json.load`` reads ``NaN`` and ``Infinity`` all the same)."""
    if isinstance(x, float) and not math.isfinite(x):
        return where or "value"
    if isinstance(x, dict):
        for k, v in x.items():
            if (bad := _non_finite(v, f"{where}.{k}" if where else str(k))) is not None:
                return bad
    if isinstance(x, list):
        for i, v in enumerate(x):
            if (bad := _non_finite(v, f"{where}[{i}]")) is not None:
                return bad
    return None


def _schema_error(rec: Mapping, schema: Mapping[str, Any] | None) -> str | None:
    """Why ``rec`` does not fit ``schema`` ({key: type or tuple of types}), else None."""
    for key, types in (schema or {}).items():
        if key not in rec:
            return f"no {key!r}"
        value = rec[key]
        types = types if isinstance(types, tuple) else (types,)
        if isinstance(value, bool) and bool not in types:  # a bool is not an int here
            return f"{key!r} is {value!r}, expected {[t.__name__ for t in types]}"
        if not isinstance(value, types):
            return f"{key!r} is {value!r}, expected {[t.__name__ for t in types]}"
    return None


def _trusted(path: Path, conf: dict, kind: str, version: int, schema) -> tuple[dict | None, str]:
    """The saved record at ``path`` if every check passes, else ``(None, why)``."""
    if not path.exists():
        return None, ""
    try:
        doc = load_json(path, kind=kind, version=version)
    except FileFormatError as exc:  # partial, corrupt, or of another format or version
        return None, str(exc)
    if doc.get(DIGEST_KEY) != _digest(doc):
        return None, "its content does not match its digest (edited, or written before digests)"
    if doc.get("config") != conf:
        return None, "made with another configuration"
    if (bad := _non_finite(doc)) is not None:
        return None, f"{bad} is not finite"
    if (why := _schema_error(doc, schema)) is not None:
        return None, f"does not fit the record schema: {why}"
    return doc, ""


def cached_record(
    path: Path,
    compute: Callable[[], dict],
    cfg: DictConfig,
    *,
    kind: str,
    version: int,
    schema: Mapping[str, Any] | None = None,
) -> tuple[dict, bool]:
    """The record saved at ``path`` if it passes every check, else ``compute()``, saved there.

    A saved record is reused only when it is a readable JSON file of this ``kind`` and
    ``version``, its content matches the SHA-256 digest saved with it (a hand-edited value,
    a removed key or a partial file does not), it was made with the same configuration
    (every key but :data:`NOT_IN_RECORD_KEY`), it holds no NaN or infinite number, and it
    fits ``schema`` ({key: type or tuple of types}; ``bool`` is not an ``int``). Any other
    record is never trusted: it is recomputed and overwritten (with a warning on the
    ``experiments`` logger saying why), never an error. Returns ``(record, computed)``: a
    killed sweep started again redoes only what it had not saved.

    Raises
    ------
    InvalidInputError
        ``compute()`` returned a record that does not fit ``schema`` (nothing is saved).
    """
    conf = record_config(cfg)
    doc, why = _trusted(path, conf, kind, version, schema)
    if doc is not None:
        return doc, False
    if why:
        log.warning("%s: not reused (%s); recomputed", path, why)
    rec = compute()
    body = _plain({"format": kind, "version": int(version), "config": conf, **rec})
    if (bad := _schema_error(body, schema)) is not None:  # as saved: numpy values as Python
        raise InvalidInputError("record", f"{kind} record does not fit its schema: {bad}")
    body[DIGEST_KEY] = _digest(body)
    save_json(path, body, kind=kind, version=version)
    return rec, True
