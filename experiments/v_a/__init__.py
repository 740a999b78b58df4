"""Paper Sec. V-A: data-driven task-space adaptation on the 7-link planar arm.

``python -m experiments.v_a [hydra overrides]``; see ``docs/results.md`` (Sec. V-A).
"""
