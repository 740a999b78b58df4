"""``hydra/sweeper=wbc_cells``: the sweeper of ``python -m experiments <name>``.

For each combination of the command line's sweep overrides (Hydra's cartesian product, as
the basic sweeper: ``seed=0,1``), it asks the experiment for its cells (stage by stage:
:class:`experiments._app.Experiment`'s ``cells``), launches them through the configured
launcher (joblib, ray, ...) in chunks, prints one line per finished cell, and at the end
builds the report of every output folder it wrote to. A failing cell is reported with its
overrides and the others go on; the exit status is then 1.
"""

import logging
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobStatus
from hydra.plugins.sweeper import Sweeper
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


@dataclass
class CellSweeperConf:
    _target_: str = "hydra_plugins.wbc_experiments.cells_sweeper.CellSweeper"
    chunk: int = 0  # cells per launch (0: 4 × the launcher's n_jobs, or 4 × the cores)


ConfigStore.instance().store(
    group="hydra/sweeper", name="wbc_cells", node=CellSweeperConf, provider="wbc"
)


class CellSweeper(Sweeper):
    def __init__(self, chunk: int = 0) -> None:
        self.chunk = int(chunk)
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

    def _sweep(self, arguments: list[str]) -> Any:
        from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

        from experiments import _app

        parser = OverridesParser.create(config_loader=self.hydra_context.config_loader)
        combos = BasicSweeper.split_arguments(parser.parse_overrides(arguments), None)[0]
        exp = _app.get_experiment(str(self.config.experiment))
        loader = self.hydra_context.config_loader
        fresh = os.environ.get("WBC_FRESH") == "1"
        reports: dict[str, DictConfig] = {}
        failed: list[tuple[list[str], BaseException]] = []
        job_idx = 0
        t0 = time.perf_counter()
        for combo in combos:
            base = loader.load_sweep_config(self.config, list(combo))
            out = str(base.out)
            if fresh and out not in reports:
                _app.fresh_out(Path(out))
            reports.setdefault(out, base)
            task_cfg = OmegaConf.masked_copy(base, [k for k in base if k != "hydra"])
            _app.check_solvers(OmegaConf.to_container(task_cfg, resolve=True))
            if exp.prepare is not None:
                exp.prepare(task_cfg)
            seen: set[tuple[str, ...]] = set()
            done: list[_app.Run] = []
            stage = 0
            while True:
                cells = [list(map(str, c)) for c in exp.cells(task_cfg, list(done))]
                new = [c for c in cells if tuple(c) not in seen]
                if not new:
                    break
                seen.update(tuple(c) for c in new)
                stage += 1
                label = " ".join(combo) or "defaults"
                print(
                    f"{exp.name} [{label}] stage {stage}: {len(new)} cells on "
                    f"{self.launcher.__class__.__name__}",
                    flush=True,
                )
                size = self._chunk()
                finished = 0
                for i in range(0, len(new), size):
                    batch = [[*combo, *c] for c in new[i : i + size]]
                    results = self.launcher.launch(batch, initial_job_idx=job_idx)
                    job_idx += len(batch)
                    for overrides, r in zip(batch, results):
                        finished += 1
                        if r.status != JobStatus.COMPLETED:
                            exc = r._return_value
                            failed.append((overrides, exc))
                            print(
                                f"  [{finished}/{len(new)}] FAILED {' '.join(overrides)}: "
                                f"{type(exc).__name__}: {exc}",
                                file=sys.stderr,
                                flush=True,
                            )
                            continue
                        run = _app._as_run(r.return_value)
                        done.append(run)
                        print(f"  [{finished}/{len(new)}] {_app.describe(exp, run)}", flush=True)
        print(f"{exp.name}: {job_idx} cells in {time.perf_counter() - t0:.0f} s", flush=True)
        for out, base in reports.items():
            task_cfg = OmegaConf.masked_copy(base, [k for k in base if k != "hydra"])
            try:
                _app.build_report(exp, task_cfg, Path(out))
            except Exception as exc:
                failed.append((["report", f"out={out}"], exc))
                print(f"report of {out} FAILED: {type(exc).__name__}: {exc}", file=sys.stderr)
        if failed:
            print(f"{exp.name}: {len(failed)} failed (see above)", file=sys.stderr)
            _app._SWEEP_STATUS["code"] = 1
        return None
