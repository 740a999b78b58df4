# Table III of the paper (Sec. V-E): adapting a library of primitives to an obstacle.
# One run = one primitive, one method, n_reproductions reproductions.
#   python -m experiments.table3.run primitive=peg solver=qp solver.options.backend=osqp
#   python -m experiments.table3.run -m primitive=bottle,peg,button solver=bayesian,qp \
#       hydra/launcher=joblib hydra.launcher.n_jobs=2          # a parallel sweep
#   python -m experiments.table3                                # the whole table (make demo)
defaults:
  - robot: panda
  - solver: bayesian
  - _self_

experiment: table3
primitive: bottle          # bottle | peg | button
adapt: true                # false: the library primitive alone ("before adaptation")
tracking: auto             # promp (ProMP controller) | mean (mean trajectory, fixed gains) |
                           # auto: mean for the standard approaches (damped, nullspace)
mean_kp: 400.0             # [1/s^2] gain of mean tracking (kd = 2 sqrt(kp))
nullspace_order: avoidance_first   # task order for solver=nullspace: avoidance_first | library_first
n_reproductions: 10        # object positions drawn in the 25 cm x 25 cm area
seed: 0                    # reproduction i uses object position from seed [seed, i]
dt: 0.002                  # control step [s], a multiple of the Panda scene's 2 ms timestep
prior:                     # joint-space prior N(-kd qd, sigma^2 I) over qdd (a damping prior,
                           # not a joint-space ProMP learned from the demonstrations)
  kd: 5.0                  # [1/s]
  sigma: 100.0             # [rad/s^2] the smallest of 10, 30, 100, 300, 1000 whose mean final
                           # error (bayesian) on the seed-1 reproductions is within 0.1 mm of
                           # the best, for each primitive
priority: learned          # priorities of the two ProMP tasks (tracking=promp): learned (the
                           # controllers' own, from the demonstrated spread) | time_average |
                           # equal | literal (Σ_u/dt): wbc.promp.PRIORITY_ABLATIONS
robust: true               # the ProMP controllers' robust tracking (paper Sec. III-D, Eq. 10-12)
stochastic: false          # true: the ProMP commands are sampled from their Gaussians (rng
                           # seeded per reproduction); false: their means
mismatch:                  # the plant is not the controller's model (experiments/table3/mismatch.py)
  enabled: false
  mass: 0.1                # each link's mass × U(0.9, 1.1)
  inertia: 0.1             # each link's inertia × U(0.9, 1.1)
  damping: 0.1             # [N m s/rad] joint damping, per joint × U(0.5, 1.5)
  frictionloss: 0.1        # [N m] joint dry friction, per joint × U(0.5, 1.5) (a residual
                           # after friction compensation: the Panda's own is 0.5-1.2 N m)
  q_noise: 5.0e-4          # [rad] sd of the white noise on the measured q
  qd_noise: 5.0e-3         # [rad/s] sd of the white noise on the measured q̇
condition_cov: 1.0e-8      # covariance [m^2] of the conditioning on the object's target (0.1 mm)
library:                   # learned once, reused by every run (never retrained)
  n_demos: 10
  n_basis: 15
  seed: 0
out: results/table3        # runs go to ${out}/runs/<primitive>/<method>/rep_XXX.json

hydra:
  job:
    chdir: false
  run:
    dir: ${out}/hydra/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${out}/hydra/multirun_${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  output_subdir: null
