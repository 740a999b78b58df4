"""Roll out a ProMP controller on the double integrator (the ProMP's own system)."""

from __future__ import annotations

import numpy as np

from wbc._validation import as_array
from wbc.errors import InvalidInputError, ShapeError
from wbc.promp._controller import ProMPController


def _sqrt_psd(S: np.ndarray) -> np.ndarray:
    lam, vec = np.linalg.eigh(S)
    return vec * np.sqrt(np.clip(lam, 0.0, None))


def rollout(
    ctrl: ProMPController,
    n: int,
    rng: np.random.Generator | None = None,
    *,
    y0=None,
    noise: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Simulate ``n`` rollouts of ``xdd = u``, ``u ~ N(K_t y + k_t, Σ_u / dt)``.

    The command is held over each control step ``dt`` (exact discretisation of the double
    integrator); the rollouts are vectorised.

    Parameters
    ----------
    ctrl : the controller (its ``dt`` is the step).
    n : number of rollouts.
    rng : random generator (default: a fresh unseeded one).
    y0 : (2d,) or (n, 2d) initial states; default drawn from the ProMP at t = 0.
    noise : sample the command noise (default); False gives the deterministic closed loop.

    Returns
    -------
    times : (T + 1,) [s], from 0 to the last grid time within the duration.
    states : (n, T + 1, 2d) the states ``[x; xd]`` at those times.
    """
    if not isinstance(ctrl, ProMPController):
        raise InvalidInputError("ctrl", f"expected a ProMPController, got {type(ctrl).__name__}")
    if int(n) != n or n < 1:
        raise InvalidInputError("n", f"expected a positive integer, got {n!r}")
    n = int(n)
    rng = np.random.default_rng() if rng is None else rng
    pm, dt, d = ctrl.promp, ctrl.dt, ctrl.n_dims
    if y0 is None:
        Y = pm.sample_trajectories(n, 0.0, rng)  # (n, 2d)
    else:
        Y = (
            np.broadcast_to(as_array("y0", y0), (n, 2 * d)).copy()
            if np.ndim(y0) in (1, 2)
            else None
        )
        if Y is None:
            raise ShapeError("y0", f"expected (2d,) or (n, 2d), got shape {np.shape(y0)}")
    n_steps = int(np.floor(pm.duration / dt + 1e-9))
    out = np.empty((n, n_steps + 1, 2 * d))
    out[:, 0] = Y
    for j in range(n_steps):
        t = j * dt
        U = ctrl.mean_acceleration(t, Y)  # (n, d)
        if noise:
            cov = ctrl.gains(t).cov_u / dt
            U = U + rng.standard_normal((n, d)) @ _sqrt_psd(cov).T
        Y[:, :d] += dt * Y[:, d:] + 0.5 * dt**2 * U
        Y[:, d:] += dt * U
        out[:, j + 1] = Y
    return np.arange(n_steps + 1) * dt, out
