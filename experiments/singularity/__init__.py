"""Paper Sec. IV / Table I: strict prioritisation near singular configurations.

``python -m experiments.singularity [hydra overrides]``; see ``docs/results.md`` (Table I).
"""
