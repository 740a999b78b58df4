# Paper Sec. V-B: external (expert) control laws combined with a learned primitive.
# The 13-DoF planar robot tracks a hip primitive (hip demonstrated at a constant height of
# 2.5 m) while two expert attractors (high gain, covariance 1e-3) hold the hands at
# (-2, 6) and (2, 6) m.
#   python -m experiments.v_b.run solver=qp          # one run (Hydra)
#   python -m experiments.v_b                        # the four solvers, table and figures
#   python -m experiments.v_b --solvers bayesian dt=0.002
defaults:
  - robot: planar_two_arm
  - solver: bayesian
  - _self_

experiment: v_b
duration: 3.0              # [s] of the hip primitive and of the run
dt: 0.005                  # control step [s], a multiple of the planar scene's 1 ms timestep
seed: 0                    # demonstrations drawn from this seed
priorities: learned        # learned | time_average | equal | literal (wbc.promp.PRIORITY_ABLATIONS)
stochastic: false          # sample the hip's commands from their Gaussians (rng seeded by seed, trial)
trial: 0                   # the trial number of a sampled run (its rng seed with seed)
trials: 5                  # sampled runs that python -m experiments.v_b reports (bayesian, learned)
shares_every: 10           # ticks between two weight_shares evaluations along the run
hip:                       # the hip primitive, learned from n_demos demonstrated hip paths
  n_demos: 10
  n_basis: 12
  cov_reg: 1.0e-2          # ProMP.fit ridge on the weight covariance (relative)
  height: 2.5              # [m] demonstrated hip height
  x_start: -0.75           # [m] hip x at t = 0 (mean)
  x_end: 0.75              # [m] hip x at the end (mean)
  sigma_end: 0.05          # [m] std of the start / end x of a demonstration
  sigma_mid: 0.10          # [m] std of the mid-time via-point in x
  sigma_height: 0.01       # [m] std of the demonstrated height at the knots
hands:                     # the expert attractors (wbc.tasks.Attractor)
  left_target: [-2.0, 6.0]
  right_target: [2.0, 6.0]
  kp: 400.0                # [1/s^2] ("high gain"; kd = 2 sqrt(kp))
  cov: 1.0e-3              # [m^2/s^4], as the paper
prior:                     # joint-space prior N(-kd qd, sigma^2 I) over qdd
  kd: 5.0                  # [1/s]
  sigma: 300.0             # [rad/s^2] wide enough for the learned priorities (kp = 400 s⁻² scale)
                           # to carry the tasks; with 10 the hip loses to the damping (docs/results.md)
out: results/v_b

hydra:
  job:
    chdir: false
  run:
    dir: ${out}/hydra/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${out}/hydra/multirun_${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  output_subdir: null
