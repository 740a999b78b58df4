"""``hydra/sweeper=wbc_cells``: the sweeper of ``python -m experiments <name>``.

For each combination of the command line's sweep overrides (Hydra's cartesian product, as
the basic sweeper: ``seed=0,1``), it asks the experiment for its cells, stage by stage
(:class:`experiments._app.Experiment`'s ``cells``); each stage's cells of every combination
are launched together through the configured launcher (joblib, ray, ...), in chunks, with one
line per finished cell; at the end it builds the report of every output folder it wrote to.
With ``expand=false`` (the ``cell`` verb) the combinations themselves are the cells, and
there is no report.

A failing cell is reported with its overrides and the others go on (a worker that dies takes
its chunk with it: those cells are reported failed); a combination whose stage had failures
is not staged further (a later stage would be built on partial results); the exit status is
then 1 (2 for the cell verb when every failed cell was refused for its input).
"""

import logging
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobStatus
from hydra.plugins.sweeper import Sweeper
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)

#: The most stages one combination may have (a ``cells`` that never stops returning new
#: cells is an error, not an endless run).
MAX_STAGES = 20


@dataclass
class CellSweeperConf:
    _target_: str = "hydra_plugins.wbc_experiments.cells_sweeper.CellSweeper"
    chunk: int = 0  # cells per launch (0: 4 × the launcher's n_jobs, else 4 × this machine's
    #                 cores; with Ray on a cluster, set it to about 2 × the cluster's CPUs)
    expand: bool = True  # false: each combination of the overrides is one cell (no report)


@dataclass
class _Combo:
    overrides: list[str]
    cfg: DictConfig
    seen: set = field(default_factory=set)
    done: list = field(default_factory=list)
    stages: int = 0
    failed: bool = False
    finished: bool = False


ConfigStore.instance().store(
    group="hydra/sweeper", name="wbc_cells", node=CellSweeperConf, provider="wbc"
)


class CellSweeper(Sweeper):
    def __init__(self, chunk: int = 0, expand: bool = True) -> None:
        self.chunk = int(chunk)
        self.expand = bool(expand)
        self.config: DictConfig | None = None
        self.hydra_context: Any = None
        self.launcher: Any = None

    def setup(self, *, hydra_context, task_function, config: DictConfig) -> None:
        from hydra.core.plugins import Plugins

        self.hydra_context = hydra_context
        self.config = config
        self.launcher = Plugins.instance().instantiate_launcher(
            hydra_context=hydra_context, task_function=task_function, config=config
        )

    def _chunk(self) -> int:
        if self.chunk > 0:
            return self.chunk
        n = OmegaConf.select(self.config, "hydra.launcher.n_jobs", default=None)
        n = os.cpu_count() or 1 if not isinstance(n, int) or n < 1 else n
        return 4 * n

    def sweep(self, arguments: list[str]) -> Any:
        from experiments import _app
        from wbc.errors import WbcError

        try:
            return self._sweep(arguments)
        except WbcError as exc:  # a config the experiment refuses: one line, nothing run
            print(f"error: {exc}", file=sys.stderr)
            _app._SWEEP_STATUS["code"] = 2
            return None

    def _launch(self, exp, jobs: list[tuple[Any, list[str]]], job_idx: int, label: str):
        """Launch ``jobs`` ((combo, overrides) pairs) in chunks; yields (combo, overrides,
        Run or exception) as each chunk finishes."""
        from experiments import _app

        size = self._chunk()
        n = 0
        for i in range(0, len(jobs), size):
            part = jobs[i : i + size]
            batch = [overrides for _, overrides in part]
            try:
                results = self.launcher.launch(batch, initial_job_idx=job_idx + i)
                outcome = [
                    _app._as_run(r.return_value)
                    if r.status == JobStatus.COMPLETED
                    else r._return_value
                    for r in results
                ]
            except Exception as exc:  # a worker died (segfault, out of memory): the chunk
                outcome = [exc] * len(part)
            for (combo, overrides), res in zip(part, outcome):
                n += 1
                if isinstance(res, BaseException):
                    print(
                        f"  [{label} {n}/{len(jobs)}] FAILED {' '.join(overrides)}: "
                        f"{type(res).__name__}: {res}",
                        file=sys.stderr,
                        flush=True,
                    )
                else:
                    print(f"  [{label} {n}/{len(jobs)}] {_app.describe(exp, res)}", flush=True)
                yield combo, overrides, res

    def _sweep(self, arguments: list[str]) -> Any:
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

        from experiments import _app

        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        lists = BasicSweeper.split_arguments(parser.parse_overrides(arguments), None)[0]
        exp = _app.get_experiment(str(self.config.experiment))
        loader = self.hydra_context.config_loader
        fresh = os.environ.get("WBC_FRESH") == "1"
        reports: dict[str, DictConfig] = {}
        combos: list[_Combo] = []
        for overrides in lists:
            base = loader.load_sweep_config(self.config, list(overrides))
            task_cfg = OmegaConf.masked_copy(base, [k for k in base if k != "hydra"])
            _app.check_schema(exp, task_cfg)
            _app.check_solvers(OmegaConf.to_container(task_cfg, resolve=True))
            out = str(base.out)
            if fresh and out not in reports:
                _app.fresh_out(Path(out))
            reports.setdefault(out, task_cfg)
            combos.append(_Combo(list(overrides), task_cfg))
        for combo in combos:
            if exp.prepare is not None:
                exp.prepare(combo.cfg)
        t0 = time.perf_counter()
        failures = 0
        job_idx = 0
        bad_input = 0  # cells of the cell verb refused for their config (status 2)
        if not self.expand:  # the cell verb: each combination is a cell
            jobs = [(c, c.overrides) for c in combos]
            for _, _, res in self._launch(exp, jobs, 0, "cell"):
                failures += isinstance(res, BaseException)
                bad_input += isinstance(res, _app.InvalidInputError)
            job_idx = len(jobs)
        stage = 0
        while self.expand:
            jobs = []
            for combo in combos:
                if combo.finished or combo.failed:
                    continue
                new = []
                for cell in exp.cells(combo.cfg, list(combo.done)):
                    key = tuple(map(str, cell))
                    if key not in combo.seen:  # new to this combination, and not twice
                        combo.seen.add(key)
                        new.append([*combo.overrides, *key])
                if not new:
                    combo.finished = True
                    continue
                combo.stages += 1
                if combo.stages > MAX_STAGES:
                    raise _app.InvalidInputError(
                        "cells",
                        f"{exp.name}: still new cells after {MAX_STAGES} stages "
                        f"({' '.join(combo.overrides) or 'defaults'})",
                    )
                jobs += [(combo, o) for o in new]
            if not jobs:
                break
            stage += 1
            print(
                f"{exp.name} stage {stage}: {len(jobs)} cells of {len(combos)} configuration(s) "
                f"on {self.launcher.__class__.__name__}",
                flush=True,
            )
            for combo, _, res in self._launch(exp, jobs, job_idx, f"stage {stage}"):
                if isinstance(res, BaseException):
                    failures += 1
                    combo.failed = True  # no later stage from partial results
                else:
                    combo.done.append(res)
            job_idx += len(jobs)
        print(f"{exp.name}: {job_idx} cells in {time.perf_counter() - t0:.0f} s", flush=True)
        if self.expand:
            for out, task_cfg in reports.items():
                try:
                    _app.build_report(exp, task_cfg, Path(out))
                except Exception as exc:
                    failures += 1
                    print(f"report of {out} FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
        if failures:
            print(f"{exp.name}: {failures} failed (see above)", file=sys.stderr)
            _app._SWEEP_STATUS["code"] = 2 if bad_input == failures else 1
        return None
