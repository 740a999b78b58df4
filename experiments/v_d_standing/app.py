"""The app's ``EXPERIMENT`` for the standing V-D (the contract of APP_API.md, issue 9)."""

from __future__ import annotations

from dataclasses import dataclass, field

from experiments._app import Experiment, ExperimentConfig
from experiments.v_d_standing import __doc__ as DOC
from experiments.v_d_standing import report
from experiments.v_d_standing.params import StandingParams


@dataclass
class VDStandingConfig(StandingParams, ExperimentConfig):
    """The schema: the base config (``experiment``, ``out``, ``seed``, ``solver``) and the
    fields of :class:`~experiments.v_d_standing.params.StandingParams`."""

    defaults: list = field(default_factory=lambda: ["_self_", {"solver": "bayesian"}])


def run_cell(cfg, folder):
    return report.run_cell(cfg, folder)


EXPERIMENT = Experiment(
    name="v_d_standing",
    schema=VDStandingConfig,
    cells=report.cells,
    run_cell=run_cell,
    report=report.report,
    describe=report.describe,
    version=1,
    not_in_key=("n_reproductions",),
    prepare=None,
    doc=DOC,
)
