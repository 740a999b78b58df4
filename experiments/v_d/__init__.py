"""Sec. V-D of the paper (Table II): the iCub initiates a supporting contact on a table with
its left hand while its right hand reaches an object; all nine combinations reproduced by
prioritising two single-arm primitives that were never demonstrated together.

``python -m experiments.v_d`` runs the table (:mod:`.run` one combination, :mod:`.report`
the table/figure, :mod:`.tasks` the left hand's contact point, :mod:`.scene` the scene).
See ``docs/results.md`` (Sec. V-D).
"""
