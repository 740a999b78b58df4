"""Table III of the paper (Sec. V-E) on the Franka Panda: adapting library primitives to an
obstacle by prioritisation with a separately demonstrated avoidance primitive.

``python -m experiments.table3`` runs the whole comparison (see ``docs/results.md``).
"""
