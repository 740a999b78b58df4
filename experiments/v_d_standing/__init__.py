"""V-D on the standing iCub (issue 8 §3): the right hand reaches objects far enough that the
centre of mass leaves the feet's support polygon; the left hand's learned contact primitive
puts it on the table, where it becomes a support contact of the whole-body controller.

    python -m experiments v_d_standing                  # every row, bayesian (the default)
    python -m experiments v_d_standing solver=qp
    python -m experiments v_d_standing cell contact=green object=cake support=true rep=0

Rows: the nine contact × object combinations with support (none demonstrated as a
combination), and each object's reach without support; ``n_reproductions`` cells per row.
Outputs under ``out``: ``summary.json`` (``rows``), ``table.md``, ``com_and_forces.png``,
``com_paths.png``. The pieces: :mod:`.scene` (robot, pads, objects), :mod:`.reproduce` (the
primitives and one reproduction), :mod:`.report` (cells, rows, table, figures),
:mod:`.params` (the schema's fields); the app's ``EXPERIMENT`` is built in :mod:`.app` on
first access (it needs the runner, ``experiments._app``).
"""


def __getattr__(name: str):
    if name == "EXPERIMENT":
        from experiments.v_d_standing.app import EXPERIMENT

        return EXPERIMENT
    raise AttributeError(name)
