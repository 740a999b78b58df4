"""A balance task for the standing V-D: the centre of mass kept over the support polygon.

:class:`SupportBalance` is a task on the centre of mass's horizontal position (x, y) [m].
Every tick it predicts where the centre of mass is heading, the divergent component of its
motion (the capture point of the linear inverted pendulum), ``ξ = c + ċ / ω`` with
``ω = sqrt(|g| / c_z)``, and measures its signed margin to the support polygon (the convex hull
of the active contact points' horizontal positions: the sole corners, and the supporting
hand's point once it is down). Where ``ξ`` is inside by more than ``margin`` the task has no
say (zero mean, the variance ``idle_cov``); otherwise it asks for the acceleration that brings
the centre of mass back towards the point ``p`` of the shrunk polygon nearest to ``ξ``,
``c̈* = kp (p − ξ)`` (the capture point's own dynamics are ``ξ̇ = ω (ξ − p_zmp)``: moving the
centre of mass against the excess moves ``ξ`` back), with the variance ``cov``.

What a Gaussian term cannot express: it is not the inequality "ξ inside the polygon" (the
task switches between no say and a stiff pull, and between ticks ``ξ`` can cross the edge by
one tick's motion); it does not know the forces (whether the feet and the hand can produce
the moment it asks for is the dynamics rows' business, and under ``bayesian`` the cones are
not enforced).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from experiments.v_d.reproduce import convex_hull, polygon_margin
from wbc._validation import as_positive
from wbc.errors import InvalidInputError
from wbc.solvers import Gaussian
from wbc.tasks import ComTask


def nearest_inside(p, points, margin: float) -> np.ndarray:
    """The point (2,) of the convex hull of ``points`` (n, 2), shrunk by ``margin`` [m], nearest
    to ``p`` (2,): ``p`` itself where it is inside the shrunk hull. The shrunk hull is the
    set of points whose margin (:func:`polygon_margin`) is at least ``margin``; found by
    projecting onto the half-planes of the hull's edges moved inwards, the most violated
    first (exact for a point beyond one edge; near a corner, repeated until every
    half-plane holds to 1e-9 m)."""
    V = convex_hull(points)
    A, B = V, np.roll(V, -1, axis=0)
    E = B - A
    L = np.linalg.norm(E, axis=1)
    n_in = np.column_stack((-E[:, 1], E[:, 0])) / L[:, None]  # inward unit normals
    off = np.einsum("ij,ij->i", n_in, A) + margin  # inside: n_in · x >= off
    if polygon_margin(V.mean(axis=0), V) < margin:
        raise InvalidInputError("margin", f"the polygon has no point {margin} m inside its edges")
    x = np.asarray(p, dtype=float).copy()
    for _ in range(200):
        s = n_in @ x - off
        if s.min() >= -1e-9:
            break
        i = int(np.argmin(s))
        x -= s[i] * n_in[i]
    return x


class SupportBalance(ComTask):
    """The centre of mass's capture point kept inside the support polygon (module docstring).

    Parameters
    ----------
    name : str
    points : callable ``model -> (n, 2)``
        The support polygon's points [m] at this tick (n ≥ 3).
    kp : float
        [1/s²] gain of the pull back.
    cov : float
        [m²/s⁴] its variance.
    margin : float
        [m] the capture point is kept this far inside the polygon.
    idle_cov : float
        [m²/s⁴] the variance while it is inside (default 1e8: no say).
    """

    def __init__(
        self,
        name: str,
        points: Callable,
        *,
        kp: float,
        cov: float,
        margin: float,
        idle_cov: float = 1e8,
        active=None,
    ):
        super().__init__(name, (0, 1), active=active)
        if not callable(points):
            raise InvalidInputError("points", "expected a callable model -> (n, 2)")
        self._points = points
        self._kp = as_positive("kp", kp)
        self._cov = as_positive("cov", cov)
        self._idle = as_positive("idle_cov", idle_cov)
        if not margin >= 0.0:
            raise InvalidInputError("margin", f"expected >= 0 [m], got {margin}")
        self._margin = float(margin)
        self._model_ref = None
        self.n_binding = 0  # ticks where it pulled

    def compute_term(self, model, t: float):
        self._model_ref = model
        return super().compute_term(model, t)

    def compute_target(self, t: float, x: np.ndarray, xd: np.ndarray) -> Gaussian:
        model = self._model_ref
        z = float(model.com()[2])
        omega = np.sqrt(float(np.linalg.norm(model.gravity)) / z)
        xi = x + xd / omega
        P = np.asarray(self._points(model), dtype=float)
        if polygon_margin(xi, P) >= self._margin:
            return Gaussian(np.zeros(2), self._idle * np.eye(2), name=self.name)
        self.n_binding += 1
        p = nearest_inside(xi, P, self._margin)
        return Gaussian(self._kp * (p - xi), self._cov * np.eye(2), name=self.name)
