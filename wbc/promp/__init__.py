"""Probabilistic movement primitives (ProMPs) and their stochastic feedback controller.

A ProMP is a Gaussian over the weights of a basis-function trajectory model,
``y_t = Ψ_t w``, ``w ~ N(μ_w, Σ_w)``, learned from demonstrations (paper Sec. III-A; the
mathematics is restated in ``docs/math.md`` §2–3, the conventions in ``docs/promp.md``)::

    from wbc.promp import ProMP, ProMPController

    pm = ProMP.fit(demos, n_basis=20)   # demos: list of (times (T_i,) [s], positions (T_i, d))
    pm.mean(t), pm.cov(t)               # state y = [x; xd]: (2d,), (2d, 2d); arrays of t too
    pm.marginal(t, (2,))                # acceleration mean and covariance
    w = pm.sample(5, rng)               # 5 *weight* vectors (5, d·N)
    Y = pm.sample_trajectories(5, ts)   # 5 state trajectories (5, len(ts), 2d)
    pm2 = pm.condition(0.6, x_via)      # through a via-point (cov=None: exactly)
    pm3 = pm.condition([0.3, 0.6], [x1, x2], cov=1e-4 * np.eye(d))
    pm4 = pm.condition(0.6, state=y_via)     # a full-state observation
    pm.save("p.npz"); ProMP.load("p.npz")     # .npz without pickle, written atomically

    ctrl = ProMPController(pm, dt=1e-3)       # robust=True for paper Sec. III-D
    g = ctrl.acceleration(t, y)               # wbc.solvers.Gaussian over xdd:
                                              #   mean K_t y + k_t, cov the priority
                                              #   (default K_ref Σ_t K_refᵀ; "literal": Σ_u/dt)
    ctrl.with_priority("literal")             # the same controller, another priority
    ProMPController(pm, 1e-3, rng=0)          # sampled commands (stochastic execution)
    K, k, cov_u = ctrl.gains(t)
    times, Y = rollout(ctrl, 200, rng)        # 200 closed-loop rollouts (200, T+1, 2d)

Contents
--------
GaussianBasis      normalised Gaussian basis of the phase with analytic derivatives
ProMP              learning (``fit``), marginals, sampling, conditioning, save / load
ProMPController    the controller of math.md §3 (and the robust variant of §3.1)
ablate_priorities  the priority ablations of the experiments (PRIORITY_ABLATIONS)
Gains              ``(K, k, cov_u)`` returned by :meth:`ProMPController.gains`
rollout            vectorised rollouts of a controller on the double integrator
lasa               the LASA handwriting demonstrations (``wbc.promp.lasa.load_shape``)

Conventions: times in [s]; state ``y = [x; xd]`` (all positions, then all velocities);
weights dimension-major (``w = [w⁽¹⁾; …; w⁽ᵈ⁾]``); ProMP methods reject times outside
``[0, duration]`` while the controller clamps them. Every bad input raises a typed error
from :mod:`wbc.errors` naming the parameter.
"""

from wbc.promp._basis import GaussianBasis
from wbc.promp._controller import (
    DEFAULT_PRIORITY_GAINS,
    PRIORITIES,
    PRIORITY_ABLATIONS,
    Gains,
    ProMPController,
    ablate_priorities,
)
from wbc.promp._promp import FORMAT_NAME, FORMAT_VERSION, ProMP
from wbc.promp._rollout import rollout

__all__ = [
    "DEFAULT_PRIORITY_GAINS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "PRIORITIES",
    "PRIORITY_ABLATIONS",
    "Gains",
    "GaussianBasis",
    "ProMP",
    "ProMPController",
    "ablate_priorities",
    "rollout",
]
