"""The one experiment app: ``python -m experiments <name> [verb] [Hydra overrides]``.

An experiment supplies only what is its own (an :class:`Experiment`: a typed config
schema, the cells it runs, one cell's run, its report); this module owns everything else:

- the command line (Hydra's: ``-m`` sweeps, ``--cfg job``, ``--help`` with the
  experiment's name and description), through :func:`main`;
- the config: the schema is the primary config, stored in Hydra's ConfigStore under the
  experiment's name, so an unknown key or a value of the wrong type is Hydra's error;
- parallelism: every cell is a Hydra job, launched by the configured launcher
  (``hydra/launcher=joblib`` on the local cores by default, ``hydra/launcher=ray`` for a
  Ray cluster: the ``ray`` extra), in chunks, with one progress line per finished cell,
  through the ``wbc_cells`` sweeper (``hydra_plugins/wbc_experiments``);
- results: one folder per cell, ``<out>/runs/<readable prefix>-<hash>``, named by the
  SHA-256 of the cell's full resolved config (less the keys that do not change its
  record), holding ``record.json`` (versioned, digest-checked, written atomically under a
  file lock) and Hydra's ``.hydra/`` record of the job; a cell whose folder holds a valid
  record is reused, so a killed run started again does only what is missing, two runs
  (or sweeps) that share cells compute each once, and different seeds, backends or λ
  never share a folder;
- the ``report`` verb, which rebuilds the tables and figures from every run in an output
  folder (also the last step of a full run).
"""

from __future__ import annotations

import ast
import dataclasses
import fcntl
import hashlib
import importlib
import inspect
import io
import json
import logging
import math
import multiprocessing
import os
import pkgutil
import re
import shutil
import sys
import textwrap
import threading
import time
import tokenize
import typing
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import MISSING, DictConfig, OmegaConf

from wbc._io import _plain, load_json, save_json
from wbc.errors import FileFormatError, InvalidInputError, UnknownNameError, WbcError

log = logging.getLogger("experiments")

PACKAGE_DIR = Path(__file__).resolve().parent
#: The shared config groups (``solver/``, ``robot/``): Hydra's config path of every experiment.
CONF_DIR = PACKAGE_DIR / "conf"
#: Format of a cell's ``record.json``.
RECORD_KIND = "wbc.experiments.cell"
RECORD_VERSION = 1
#: Keys of a config that never change a cell's record: where it is written, Hydra's own.
ALWAYS_OUT_OF_KEY = ("out", "hydra")
#: Length of the hash in a run folder's name (hex digits of the SHA-256).
HASH_CHARS = 12
#: Verbs of the command line (the first argument after the experiment's name).
VERBS = ("run", "cell", "report")


# --------------------------------------------------------------------------- workers

#: How often a worker checks that its driver is still there [s].
PARENT_POLL_S = 0.2
_watching = False


def end_with_parent(period: float = PARENT_POLL_S) -> bool:
    """In a worker process (a joblib/loky or multiprocessing child, e.g. of a sweep or of
    Hydra's joblib launcher), end it within ``period`` [s] of its parent's end.

    A loky worker otherwise finishes its current job, and may take the next, after the
    driver was killed (SIGTERM, SIGINT, even SIGKILL, which no handler sees): the orphans
    ran for over 90 s and wrote beside a rerun. A daemon thread polls the parent and calls
    ``os._exit(1)`` once it is gone (a file being written is left as its temporary file:
    :func:`wbc._io.atomic_open` never exposes a half-written one). Started once per process,
    when this module is imported in a child process (every experiment's job imports it) and
    by the drivers' job functions; a no-op in a main process (a driver is not tied to its
    shell). Returns whether a watch was started by this call.
    """
    global _watching
    parent = multiprocessing.parent_process()
    if parent is None or _watching or parent.pid is None:
        return False
    ppid = int(parent.pid)
    direct = os.getppid() == ppid  # not e.g. through a forkserver

    def alive() -> bool:
        if direct:
            return os.getppid() == ppid  # re-parented once the parent is gone
        try:
            os.kill(ppid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    def watch() -> None:
        while alive():
            time.sleep(period)
        os._exit(1)

    threading.Thread(target=watch, name="wbc-end-with-parent", daemon=True).start()
    _watching = True
    return True


end_with_parent()  # in a launcher's worker process: from its first job on


# --------------------------------------------------------------------------- the contract


@dataclass
class SolverConfig:
    """A solver by name (``wbc.solvers.get_solver(name, **options)``), from the ``solver``
    config group (``experiments/conf/solver/<name>.yaml``)."""

    name: str = "bayesian"
    options: dict[str, Any] = field(default_factory=dict)


@dataclass
class RobotConfig:
    """A robot by name (``wbc.robots.get_robot(name)``), from the ``robot`` config group."""

    name: str = MISSING


@dataclass
class ExperimentConfig:
    """What every experiment's config has; an experiment's schema subclasses it."""

    experiment: str = MISSING  # the experiment's name (set by Experiment)
    out: str = MISSING  # output folder (default results/<name>): runs go to <out>/runs/
    seed: int = 0  # the experiment's random seed


@dataclass(frozen=True)
class Run:
    """One finished cell, as the report sees it."""

    config: dict  # the cell's resolved config, without ``hydra``
    record: dict  # what ``run_cell`` returned
    overrides: tuple[str, ...]  # the cell's overrides (the job's, as launched)
    folder: Path  # its run folder (record.json, .hydra/, any files the cell wrote)
    seconds: float  # how long run_cell took when it was computed
    reused: bool = False  # found on disk, not computed by this call


CellsFn = Callable[[DictConfig, list[Run]], list[list[str]]]
RunCellFn = Callable[[DictConfig, Path], dict]
ReportFn = Callable[[DictConfig, list[Run], Path], list[Path]]


@dataclass
class Experiment:
    """An experiment of the app. Creating one stores ``schema`` in Hydra's ConfigStore as
    the primary config ``name`` (with ``experiment`` and ``out`` filled in).

    Parameters
    ----------
    name
        The command-line name (``python -m experiments <name>``); the package's name.
    schema
        A dataclass subclassing :class:`ExperimentConfig`: the typed config, with its
        defaults (and a ``defaults`` list choosing config groups, e.g. ``solver``).
    cells
        ``cells(cfg, done)``: the cells of the whole experiment for the base config
        ``cfg``, each a list of Hydra overrides on top of it. Called again with the runs
        finished so far until it returns no cell it has not returned before (stages).
    run_cell
        ``run_cell(cfg, folder)``: one cell's record (a JSON-able dict) from its composed
        config; it may write files into ``folder``, its run folder.
    report
        ``report(cfg, runs, out)``: tables, figures and ``summary.json`` from every run in
        the output folder; returns the paths written.
    describe
        ``describe(run)``: one line of progress for a finished cell (optional).
    prepare
        ``prepare(cfg)``: done once in the driver before a base config's cells are launched
        (e.g. learn a library every cell loads). Optional.
    version
        Of the cell records: bump it when ``run_cell``'s record changes meaning.
    not_in_key
        Config keys (dotted) that do not change one cell's record (e.g. how many cells
        there are); ``out`` and ``hydra`` never are.
    cell_keys
        Config keys (dotted) that name a cell (what ``cells`` sets): the readable part of
        its folder's name, and what :func:`variant_labels` leaves out. Empty: the cell's
        overrides name its folder.
    doc
        The description ``--help`` prints (e.g. the package's ``__doc__``).
    """

    name: str
    schema: type
    cells: CellsFn
    run_cell: RunCellFn
    report: ReportFn
    describe: Callable[[Run], str] | None = None
    prepare: Callable[[DictConfig], None] | None = None
    version: int = 1
    not_in_key: tuple[str, ...] = ()
    cell_keys: tuple[str, ...] = ()
    doc: str = ""

    def __post_init__(self) -> None:
        from hydra.core.config_store import ConfigStore

        if not re.fullmatch(r"[A-Za-z_][\w.]*", self.name):
            raise InvalidInputError("name", f"expected a Python identifier, got {self.name!r}")
        if not (isinstance(self.schema, type) and issubclass(self.schema, ExperimentConfig)):
            raise InvalidInputError("schema", "expected a dataclass subclassing ExperimentConfig")
        node = OmegaConf.structured(self.schema)
        for key in (*self.not_in_key, *self.cell_keys):
            if OmegaConf.select(node, key, default=_ABSENT) is _ABSENT:
                raise InvalidInputError(
                    "not_in_key" if key in self.not_in_key else "cell_keys",
                    f"{key!r} is not a key of {self.schema.__name__}",
                )
        node.experiment = self.name
        if OmegaConf.is_missing(node, "out"):
            node.out = f"results/{self.name.rsplit('.', 1)[-1]}"
        cs = ConfigStore.instance()
        cs.store(name=self.name, node=node)
        cs.store(group="hydra/help", name=f"wbc_{self.name}", node=_help_node(self))

    # ------------------------------------------------------------------ cells and records

    def key_config(self, config: Mapping) -> dict:
        """The part of a resolved cell config its record depends on (its folder's hash)."""
        conf = json.loads(json.dumps(_plain(dict(config))))
        for key in (*ALWAYS_OUT_OF_KEY, *self.not_in_key):
            _drop(conf, key.split("."))
        return conf

    def folder_name(self, config: Mapping, overrides: Sequence[str] = ()) -> str:
        """``<readable prefix>-<hash>``: the prefix from the cell's overrides (for people),
        the hash of :meth:`key_config` (what makes it unique)."""
        digest = self.digest(config)
        parts = []
        if self.cell_keys:  # from the config: the same cell always gets the same name
            flat = _flat(json.loads(json.dumps(_plain(dict(config)))))
            for key in self.cell_keys:
                value = flat.get(key, OmegaConf.select(OmegaConf.create(dict(config)), key))
                parts.append(f"{key.rsplit('.', 1)[-1]}={value}")
        else:
            skip = {k.split(".")[0] for k in (*ALWAYS_OUT_OF_KEY, *self.not_in_key)}
            for o in reversed(list(overrides)):  # a cell's own overrides come last
                if str(o).startswith("~"):
                    continue  # a removed key is no part of a name
                key, _, value = str(o).lstrip("+").partition("=")
                if key.split(".")[0] in skip or key.startswith("hydra"):
                    continue
                parts.append(f"{key.rsplit('.', 1)[-1]}={value}" if value else key)
        prefix = re.sub(r"[^\w.=,+-]+", "_", "_".join(parts))[:80].strip("_") or "default"
        return f"{prefix}-{digest}"

    def digest(self, config: Mapping) -> str:
        """The first :data:`HASH_CHARS` hex digits of the SHA-256 of :meth:`key_config`."""
        text = json.dumps(self.key_config(config), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:HASH_CHARS]


_ABSENT = object()


def _drop(conf: dict, path: list[str]) -> None:
    node = conf
    for k in path[:-1]:
        node = node.get(k) if isinstance(node, dict) else None
        if node is None:
            return
    if isinstance(node, dict):
        node.pop(path[-1], None)


def field_comments(schema: type, prefix: str = "") -> list[tuple[str, str]]:
    """``(dotted key, comment)`` for every field of the dataclass ``schema`` (nested
    dataclass fields included) that its source comments: the ``#`` comment on the field's
    line(s) and the block of ``#`` lines right above it, in source order; for ``--help``."""
    try:
        lines, _ = inspect.getsourcelines(schema)
    except (OSError, TypeError):  # no source (built dynamically, frozen)
        return []
    src = textwrap.dedent("".join(lines))
    comments: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string.lstrip("#").strip()
    (cls,) = ast.parse(src).body
    types = {f.name: f.type for f in dataclasses.fields(schema)}
    hints = typing.get_type_hints(schema)
    out = [
        c
        for base in schema.__bases__
        if dataclasses.is_dataclass(base)
        for c in field_comments(base, prefix)
    ]
    for node in cls.body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        name = node.target.id
        if name not in types:
            continue
        above, k = [], node.lineno - 1
        while k in comments and not src.splitlines()[k - 1].split("#")[0].strip():
            above.insert(0, comments[k])
            k -= 1
        inline = [comments[i] for i in range(node.lineno, node.end_lineno + 1) if i in comments]
        text = " ".join(above + inline)
        if text:
            out.append((prefix + name, text))
        sub = hints.get(name)
        if dataclasses.is_dataclass(sub):
            out.extend(field_comments(sub, f"{prefix}{name}."))
    return list(dict(out).items())  # a field a subclass comments again: its comment


def _help_node(exp: Experiment) -> dict:
    doc = (exp.doc or "").strip() or f"The experiment {exp.name}."
    fields = "\n".join(
        textwrap.fill(f"{key}: {text}", width=92, subsequent_indent="    ")
        for key, text in field_comments(exp.schema)
    )
    if fields:
        doc += "\n\n== Fields ==\n" + fields
    doc = doc.replace("$", "$$").replace("${", "$\\{")  # never an interpolation
    return {
        "app_name": exp.name,
        "header": f"== {exp.name} ==\n{doc}\n",
        "footer": (
            f"Run: python -m experiments {exp.name} [overrides] (every cell, then the report);\n"
            f"  ... {exp.name} -m seed=0,1     a sweep of whole experiments (one report)\n"
            f"  ... {exp.name} cell [overrides]   one cell\n"
            f"  ... {exp.name} report             tables and figures from every run in <out>\n"
            f"  ... {exp.name} --fresh          discard the runs of <out> first\n"
            "  hydra/launcher=ray          on a Ray cluster (the ray extra; docs/experiments.md)\n"
        ),
        "template": "${hydra.help.header}\n== Config groups ==\n$APP_CONFIG_GROUPS\n"
        "== Config (override with key=value) ==\n$CONFIG\n${hydra.help.footer}",
    }


# --------------------------------------------------------------------------- registry

_loaded: dict[str, Experiment] = {}


def available_experiments() -> list[str]:
    """The experiments of the ``experiments`` package: its subpackages that define
    ``EXPERIMENT`` (found without importing them: an ``EXPERIMENT =`` in ``__init__.py``)."""
    names = []
    for mod in pkgutil.iter_modules([str(PACKAGE_DIR)]):
        init = PACKAGE_DIR / mod.name / "__init__.py"
        if mod.ispkg and not mod.name.startswith("_") and init.exists():
            if re.search(r"^EXPERIMENT\s*[:=]", init.read_text(), re.M):
                names.append(mod.name)
    return sorted(names)


def get_experiment(name: str) -> Experiment:
    """The :class:`Experiment` ``name``: ``experiments.<name>.EXPERIMENT``, or, for a dotted
    name (``mypkg.my_experiment``), that module's ``EXPERIMENT``."""
    if name in _loaded:
        return _loaded[name]
    module = name if "." in name else f"experiments.{name}"
    if "." not in name and name not in available_experiments():
        raise UnknownNameError("experiment", name, available_experiments())
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and module.startswith(exc.name):
            raise UnknownNameError("experiment", name, available_experiments()) from exc
        raise
    exp = getattr(mod, "EXPERIMENT", None)
    if not isinstance(exp, Experiment):
        raise InvalidInputError("experiment", f"{module} defines no EXPERIMENT (an Experiment)")
    if exp.name != name:
        raise InvalidInputError("experiment", f"{module}.EXPERIMENT is named {exp.name!r}")
    _loaded[name] = exp
    return exp


# --------------------------------------------------------------------------- run folders


def _resolver(*, _root_: DictConfig) -> str:
    """``${wbc_cell:}``: the run folder name of the job whose config is ``_root_``."""
    exp = get_experiment(str(_root_.experiment))
    conf = {k: _root_[k] for k in _root_ if k != "hydra"}
    conf = OmegaConf.to_container(OmegaConf.create(conf), resolve=True)
    runs = Path(str(_root_.out)) / "runs"
    existing = sorted(runs.glob(f"*-{exp.digest(conf)}")) if runs.is_dir() else []
    if existing:  # the same config, reached by other overrides (their order, another verb)
        return existing[0].name
    overrides = ()
    if "hydra" in _root_ and OmegaConf.select(_root_, "hydra.overrides.task") is not None:
        overrides = tuple(_root_.hydra.overrides.task)
    return exp.folder_name(conf, overrides)


OmegaConf.register_new_resolver("wbc_cell", _resolver, replace=True)


def _digest(doc: Mapping) -> str:
    body = {k: v for k, v in doc.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _non_finite(x: Any, where: str = "") -> str | None:
    """The first key holding a NaN or infinite number (floats, numpy scalars and arrays),
    else None."""
    import numpy as np

    if isinstance(x, np.ndarray):
        if x.dtype.kind in "fc" and not np.all(np.isfinite(x)):
            return where or "value"
        return None
    if isinstance(x, np.floating | np.complexfloating):
        x = complex(x) if isinstance(x, np.complexfloating) else float(x)
    if isinstance(x, complex) and not (math.isfinite(x.real) and math.isfinite(x.imag)):
        return where or "value"
    if isinstance(x, float) and not math.isfinite(x):
        return where or "value"
    if isinstance(x, tuple):
        x = list(x)
    items = x.items() if isinstance(x, dict) else enumerate(x) if isinstance(x, list) else ()
    for k, v in items:
        if (bad := _non_finite(v, f"{where}.{k}" if where else str(k))) is not None:
            return bad
    return None


def read_run(folder: Path, exp: Experiment, config: Mapping | None = None) -> Run:
    """The run saved in ``folder``.

    Raises
    ------
    FileFormatError
        No record, a partial or corrupt one, one of another experiment or version, one whose
        content does not match its digest, or (with ``config``) one made with another config.
    """
    path = Path(folder) / "record.json"
    doc = load_json(path, kind=RECORD_KIND, version=RECORD_VERSION)
    if doc.get("digest") != _digest(doc):
        raise FileFormatError(path, "its content does not match its digest (edited?)")
    if doc.get("experiment") != exp.name or doc.get("experiment_version") != exp.version:
        raise FileFormatError(
            path,
            f"a record of {doc.get('experiment')!r} version {doc.get('experiment_version')!r}, "
            f"expected {exp.name!r} version {exp.version}",
        )
    if not isinstance(doc.get("record"), dict) or not isinstance(doc.get("config"), dict):
        raise FileFormatError(path, "no record or config mapping")
    if config is not None and exp.key_config(doc["config"]) != exp.key_config(config):
        raise FileFormatError(path, "made with another configuration")
    if (bad := _non_finite(doc)) is not None:
        raise FileFormatError(path, f"{bad} is not finite")
    return Run(
        config=doc["config"],
        record=doc["record"],
        overrides=tuple(doc.get("overrides", ())),
        folder=Path(folder),
        seconds=float(doc.get("seconds", 0.0)),
        reused=True,
    )


def load_runs(out: str | os.PathLike, exp: Experiment) -> list[Run]:
    """Every valid run in ``<out>/runs`` (a folder that holds none, or a broken one, is
    skipped with a warning), in folder-name order."""
    runs = []
    root = Path(out) / "runs"
    for folder in sorted(p for p in root.glob("*") if p.is_dir()) if root.is_dir() else ():
        if not (folder / "record.json").exists():
            continue  # a cell still running, or killed before it finished
        try:
            runs.append(read_run(folder, exp))
        except FileFormatError as exc:
            log.warning("%s", exc)
    return runs


@contextmanager
def _locked(folder: Path):
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / ".lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)  # another launcher on the same cell waits, then reuses
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def run_cell_in(exp: Experiment, cfg: DictConfig, folder: Path, overrides: Sequence[str]) -> Run:
    """The run of ``cfg`` in ``folder``: its saved record if valid (for this config), else
    ``exp.run_cell`` computed now and saved (atomically, under the folder's lock)."""
    config = OmegaConf.to_container(cfg, resolve=True)
    config.pop("hydra", None)
    with _locked(folder):
        if os.environ.get("WBC_FRESH_CELL") == "1" and (folder / "record.json").exists():
            (folder / "record.json").unlink()  # ``cell --fresh``: computed again
        if (folder / "record.json").exists():
            try:
                return read_run(folder, exp, config)
            except FileFormatError as exc:
                log.warning("%s: recomputed", exc)
        t0 = time.perf_counter()
        rec = exp.run_cell(cfg, folder)
        secs = time.perf_counter() - t0
        if not isinstance(rec, Mapping):
            raise InvalidInputError("run_cell", f"{exp.name}: returned {type(rec).__name__}")
        if (bad := _non_finite(dict(rec), "record")) is not None:  # before _plain's None
            raise InvalidInputError(bad, f"{exp.name}: not finite (a record holds numbers)")
        body = _plain(
            {
                "format": RECORD_KIND,
                "version": RECORD_VERSION,
                "experiment": exp.name,
                "experiment_version": exp.version,
                "config": config,
                "overrides": list(overrides),
                "seconds": secs,
                "record": dict(rec),
            }
        )
        body = json.loads(json.dumps(body))  # plain JSON types, as it will be read back
        if (bad := _non_finite(body)) is not None:
            raise InvalidInputError("record", f"{exp.name}: {bad} is not finite")
        body["digest"] = _digest(body)
        save_json(folder / "record.json", body, kind=RECORD_KIND, version=RECORD_VERSION)
        return Run(
            config=body["config"],
            record=body["record"],
            overrides=tuple(overrides),
            folder=folder,
            seconds=secs,
            reused=False,
        )


def check_schema(exp: Experiment, cfg: DictConfig) -> None:
    """The composed config has exactly the keys of the experiment's schema in every node
    the schema types as a dataclass: Hydra lets ``+prior.kp=3`` add a key and ``~seed``
    remove one even from a structured config; both are refused here. (Mappings the schema
    types as ``dict`` take any entry: ``+methods.qp_I=[qp,identity]``.)

    Raises
    ------
    UnknownNameError
        A key the schema does not have (``param`` the dotted key, ``known`` its siblings).
    InvalidInputError
        A key of the schema that is missing (``param`` the dotted key).
    """
    _compare_schema(OmegaConf.structured(exp.schema), cfg, "")


def _compare_schema(ref: Any, got: Any, where: str) -> None:
    import dataclasses

    if not (isinstance(ref, DictConfig) and isinstance(got, DictConfig)):
        return
    typed = OmegaConf.get_type(ref)
    if typed is None or not dataclasses.is_dataclass(typed):
        return  # a dict-typed mapping: its entries are free
    known = [k for k in ref if k != "defaults"]
    for key in got:
        if key == "hydra" and not where:
            continue
        if key not in known:
            path = f"{where}.{key}" if where else str(key)
            raise UnknownNameError(path, str(key), known)
    for key in known:
        path = f"{where}.{key}" if where else str(key)
        if key not in got:
            raise InvalidInputError(path, "missing: it is a key of the schema")
        _compare_schema(ref._get_node(key), got._get_node(key), path)


def check_solvers(conf: Mapping, where: str = "") -> None:
    """Every solver node of a resolved config (``solver: {name, options}``, or any mapping of
    exactly those two keys) names a registered solver, and its ``options`` are options of
    that solver: a typo (``solver.options.eps_abss``) stops the cell before it runs instead
    of reaching a backend that fails every tick; a backend's own settings go in
    ``backend_options``.

    Raises
    ------
    UnknownNameError
        ``param`` the dotted key of the solver's name or of the unknown option.
    """
    import inspect

    from wbc.solvers import available_solvers, get_solver

    for key, node in conf.items():
        path = f"{where}.{key}" if where else str(key)
        if not isinstance(node, Mapping):
            continue
        if key == "solver" or set(node) == {"name", "options"}:
            name = node.get("name")
            if name not in available_solvers():
                if key == "solver":
                    raise UnknownNameError(f"{path}.name", str(name), available_solvers())
            else:
                params = list(inspect.signature(type(get_solver(name)).__init__).parameters)[1:]
                for opt in node.get("options") or {}:
                    if opt not in params:
                        hint = (
                            "settings of the solver's backend go in backend_options"
                            if "backend_options" in params
                            else ""
                        )
                        raise UnknownNameError(f"{path}.options.{opt}", str(opt), params, hint)
                continue
        check_solvers(node, path)


def job(cfg: DictConfig) -> dict:
    """Hydra's task function: one cell, in its run folder (``hydra.runtime.output_dir``).
    Returns the run as plain data (it crosses process boundaries)."""
    from hydra.core.hydra_config import HydraConfig

    end_with_parent()  # a worker of a killed driver ends
    exp = get_experiment(str(cfg.experiment))
    check_schema(exp, cfg)
    check_solvers(OmegaConf.to_container(cfg, resolve=True))
    hc = HydraConfig.get()
    folder = Path(hc.runtime.output_dir)
    run = run_cell_in(exp, cfg, folder, list(hc.overrides.task))
    return {
        "config": run.config,
        "record": run.record,
        "overrides": list(run.overrides),
        "folder": str(run.folder),
        "seconds": run.seconds,
        "reused": run.reused,
    }


def _as_run(value: Mapping) -> Run:
    return Run(
        config=value["config"],
        record=value["record"],
        overrides=tuple(value["overrides"]),
        folder=Path(value["folder"]),
        seconds=float(value["seconds"]),
        reused=bool(value["reused"]),
    )


def describe(exp: Experiment, run: Run) -> str:
    text = exp.describe(run) if exp.describe else " ".join(run.overrides)
    how = "reused" if run.reused else f"{run.seconds:.1f} s"
    return f"{text}  ({how})"


# --------------------------------------------------------------------------- the report


def _flat(conf: Any, prefix: str = "") -> dict[str, Any]:
    """A config as dotted keys, lists and dicts as JSON text (a run folder's readable
    prefix)."""
    if isinstance(conf, dict) and conf:
        out = {}
        for k, v in conf.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: json.dumps(conf, sort_keys=True) if isinstance(conf, list | dict) else conf}


def variant_labels(runs: Sequence[Run], cell_keys: Sequence[str] = ()) -> list[str]:
    """For each run, the config values that set it apart from the others (``"seed=1
    solver.options.backend=osqp"``; ``""`` where none does), less the ``cell_keys``
    (dotted: the keys the experiment's rows are already named by), the experiment's own
    ``cell_keys`` and ``not_in_key``, and any key below them.

    A report groups its rows by (its own row keys, this label), so a run made with another
    seed, backend or λ than the rest becomes a row of its own and is never merged into, or
    dropped beside, the default rows.
    """
    from experiments._groups import flatten, varying_keys

    flats = [flatten(r.config) for r in runs]
    skip = tuple(cell_keys) + ALWAYS_OUT_OF_KEY
    names = {r.config.get("experiment") for r in runs}
    if len(names) == 1 and (name := names.pop()) in _loaded:  # its own list-only keys
        skip += _loaded[name].not_in_key + _loaded[name].cell_keys
    differ = varying_keys(flats, skip)

    def shown(v: Any) -> Any:
        return json.dumps(v, sort_keys=True) if isinstance(v, list | dict) else v

    return [" ".join(f"{k}={shown(f[k])}" for k in differ if k in f) for f in flats]


def build_report(exp: Experiment, cfg: DictConfig, out: Path | None = None) -> list[Path]:
    """``exp.report`` over every valid run in ``out`` (default ``cfg.out``)."""
    out = Path(out if out is not None else cfg.out)
    runs = load_runs(out, exp)
    if not runs:
        raise FileFormatError(out / "runs", f"no finished {exp.name} run to report")
    paths = exp.report(cfg, runs, out)
    print(f"{exp.name}: {len(runs)} runs in {out}/runs; wrote " + ", ".join(map(str, paths)))
    return list(paths)


# --------------------------------------------------------------------------- command line


def _hydra_settings(name: str, verb: str) -> list[str]:
    """The Hydra overrides the runner sets (the user's own come after and win)."""
    settings = [
        f"hydra.job.name={name.rsplit('.', 1)[-1]}",
        "hydra.job.chdir=false",
        "hydra.output_subdir=.hydra",
        f"hydra/help=wbc_{name}",
        "hydra.run.dir=${out}/runs/${wbc_cell:}",
        "hydra.sweep.dir=${out}/runs",
        "hydra.sweep.subdir=${wbc_cell:}",
        "hydra/launcher=joblib",
        "hydra/hydra_logging=none",
        "hydra.job_logging.root.level=WARNING",
    ]
    settings.append("hydra/sweeper=wbc_cells")
    if verb == "cell":  # the combinations of the overrides are the cells
        settings.append("hydra.sweeper.expand=false")
    return settings


#: Hydra's flags that take a value (``--cfg job``); ``--info`` takes one of its choices.
_VALUE_FLAGS = (
    "--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn",
    "--config-dir", "-cd", "--experimental-rerun",
)  # fmt: skip
_INFO_CHOICES = ("all", "config", "defaults", "defaults-tree", "plugins", "searchpath")


def _split_flags(args: Sequence[str]) -> tuple[list[str], list[str]]:
    """Hydra's flags (with their values) apart from the overrides."""
    flags, overrides = [], []
    it = iter(range(len(args)))
    for i in it:
        a = args[i]
        if not a.startswith("-"):
            overrides.append(a)
            continue
        flags.append(a)
        nxt = args[i + 1] if i + 1 < len(args) else None
        if (
            nxt is not None
            and "=" not in a
            and (a in _VALUE_FLAGS or (a == "--info" and nxt in _INFO_CHOICES))
        ):
            flags.append(nxt)
            next(it)
    return flags, overrides


def _usage() -> str:
    return (
        "usage: python -m experiments <name> [run|cell|report] [--fresh] [Hydra overrides]\n"
        "       python -m experiments <name> --help\n"
        "experiments: " + ", ".join(available_experiments())
    )


def main(argv: Sequence[str] | None = None) -> int:
    """The app's entry point (``python -m experiments``). Returns the exit status."""
    import hydra

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "list"):
        print(_usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    verb = rest.pop(0) if rest and rest[0] in VERBS else "run"
    fresh = "--fresh" in rest
    flags, overrides = _split_flags([a for a in rest if a != "--fresh"])
    try:
        exp = get_experiment(name)
        if verb == "report":
            if fresh:
                raise InvalidInputError("--fresh", "report runs nothing: there is nothing to redo")
            return _report_main(exp, flags, overrides)
        if any(o.split("=", 1)[0] == "hydra/sweeper" for o in overrides):
            raise InvalidInputError(
                "hydra/sweeper", "the app's cells are launched by its own sweeper (wbc_cells)"
            )
    except WbcError as exc:
        print(f"error: {exc}\n{_usage()}", file=sys.stderr)
        return 2
    flags = [f for f in flags if f not in ("-m", "--multirun")]
    shows = ("--cfg", "-c", "--info", "-i", "--help", "-h", "--hydra-help")
    if not any(f in shows or f.startswith("--shell-completion") for f in flags):
        flags.append("--multirun")  # every cell a job of the launcher, through wbc_cells
    settings = _hydra_settings(name, verb)
    if fresh:
        if verb == "run":
            os.environ["WBC_FRESH"] = "1"  # the sweeper, in this process, clears <out>/runs
        else:  # the job, in whichever worker runs it, ignores a saved record
            settings.append("+hydra.job.env_set.WBC_FRESH_CELL=1")
    entry = hydra.main(config_path=str(CONF_DIR), config_name=name, version_base=None)(job)
    old = sys.argv
    # the user's flags last: an optional flag value (--info) never takes a setting
    sys.argv = [f"experiments {name}", *settings, *overrides, *flags]
    _SWEEP_STATUS.pop("code", None)
    try:
        entry()
    except SystemExit as exc:  # hydra's own exit (an error in the config, --help)
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1
    finally:
        sys.argv = old
        os.environ.pop("WBC_FRESH", None)
    return _SWEEP_STATUS.pop("code", 0)


#: The exit status a sweep leaves (cells that failed: 1), read by :func:`main`.
_SWEEP_STATUS: dict[str, int] = {}


def _report_main(exp: Experiment, flags: list[str], overrides: list[str]) -> int:
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    if any(f in ("-h", "--help") for f in flags):
        print(
            f"usage: python -m experiments {exp.name} report [overrides]\n"
            f"Rebuilds {exp.name}'s tables, figures and summary.json from every run in "
            "<out>/runs (out=... chooses the folder); runs nothing."
        )
        return 0
    if flags and flags not in (["--cfg", "job"], ["-c", "job"]):
        print(f"error: report takes overrides and --cfg job, not {flags}", file=sys.stderr)
        return 2
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            cfg = compose(config_name=exp.name, overrides=overrides)
        check_schema(exp, cfg)
        if flags:
            print(OmegaConf.to_yaml(cfg))
            return 0
        build_report(exp, cfg)
    except (HydraException, OmegaConfBaseException) as exc:
        print(f"error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except WbcError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def fresh_out(out: Path) -> None:
    """``--fresh``: remove ``<out>/runs`` (every cell is computed again). It is first renamed
    aside, atomically, so nothing reads or writes a half-deleted folder; do not use it while
    another run writes to the same folder (its workers keep writing into the renamed one)."""
    runs = Path(out) / "runs"
    if runs.is_dir():
        trash = runs.with_name(f".runs.discarded-{os.getpid()}-{time.time_ns()}")
        os.replace(runs, trash)
        shutil.rmtree(trash, ignore_errors=True)
