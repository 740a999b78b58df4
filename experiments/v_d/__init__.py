"""V-D on the standing iCub (issue 8 §3): the right hand reaches objects far enough that the
centre of mass leaves the feet's support polygon; the left hand's learned contact primitive
puts it on the table, where it becomes a support contact of the whole-body controller
(:meth:`wbc.control.WholeBodyController.set_active`).

    python -m experiments v_d                   # every row, bayesian (the default)
    python -m experiments v_d solver=qp
    python -m experiments v_d cell contact=green object=cake support=true rep=0
    python -m experiments v_d n_reproductions=2 out=/tmp/vds

Rows: the nine contact × object combinations with support (none demonstrated as a
combination), and each object's reach without support (``contact`` "none");
``n_reproductions`` cells per row. Outputs under ``out``: ``summary.json`` (``rows``),
``table.md``, ``com_and_forces.png``, ``com_paths.png``. The pieces: :mod:`.scene` (robot,
pads, objects), :mod:`.reproduce` (the primitives and one reproduction), :mod:`.report`
(cells, rows, table, figures), :mod:`.params` (the schema's own fields).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from experiments._app import Experiment, ExperimentConfig, SolverConfig
from experiments.v_d import report
from experiments.v_d.params import StandingParams


@dataclass
class VDStandingConfig(StandingParams, ExperimentConfig):
    """The schema: the base config (``experiment``, ``out``, ``seed``), the solver (the
    ``solver`` group) and the fields of
    :class:`~experiments.v_d.params.StandingParams`."""

    defaults: list = field(default_factory=lambda: ["_self_", {"solver": "bayesian"}])
    solver: SolverConfig = field(default_factory=SolverConfig)


EXPERIMENT = Experiment(
    name="v_d",
    schema=VDStandingConfig,
    cells=report.cells,
    run_cell=report.run_cell,
    report=report.report,
    describe=report.describe,
    version=2,
    not_in_key=("n_reproductions",),
    doc=__doc__,
)
