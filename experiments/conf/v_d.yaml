# Table II of the paper (Sec. V-D): left hand makes a supporting contact on the table at one
# of three locations, right hand reaches one of three objects; nine combinations, none
# demonstrated as a combination (10 single-arm demonstrations per task).
#   python -m experiments.v_d.run contact=blue object=ball solver=qp
#   python -m experiments.v_d                      # all nine combinations + table, every
#                                                  # priority ablation, deterministic + sampled
#   python -m experiments.v_d.run contact=red object=cake priorities=equal stochastic=true
defaults:
  - robot: icub
  - solver: bayesian
  - _self_

experiment: v_d
contact: blue              # blue | green | red   (left hand, on the table)
object: marker             # marker | ball | cake  (right hand)
prior: joint               # joint: joint-space ProMP of all demonstrations (JointPrior) |
                           # default: N(-kd qd, sigma^2 I) (DefaultPrior)
default_prior:             # used when prior = default
  kd: 5.0                  # [1/s]
  sigma: 10.0              # [rad/s^2]
priorities: learned        # the hand tasks' priorities (wbc.promp PRIORITY_ABLATIONS): learned
                           # (time-varying, from the demonstrated spread) | time_average |
                           # equal | literal (Sigma_u/dt); the prior's are never ablated
prior_scale: 10.0          # prior = joint: its priority x c (K_ref x sqrt(c)), 1/c of its weight
prior_demos: all           # prior = joint, learned from: all (the 60 single-arm demonstrations) |
                           # own (each arm's joints from its own primitive's 10 demonstrations,
                           # the torso from those 20; no cross-covariance between the blocks)
robust: true               # robust tracking (paper Sec. III-D) of the hand ProMPs
stochastic: false          # true: every controller samples its command (rng seeded per
                           # reproduction); false: the mean command
n_reproductions: 5         # each from q_home perturbed by N(0, init_noise^2) per joint
init_noise: 0.02           # [rad]
settle: 0.0                # [s] simulated after the primitives end (the ProMP controllers do
                           # not hold the end point beyond the duration: the hand drifts)
seed: 0
dt: 0.005                  # control step [s], a multiple of the iCub scene's 1 ms timestep
demos:
  n_demos: 10              # per task (single arm)
  n_basis: 15
  duration: 2.0            # [s], +-5 % per demonstration
  target_noise: 0.01       # [m] std of a demonstration's end point around the task's
  via_noise: 0.02          # [m] std of the mid-way via-point
  start_noise: ${init_noise}  # [rad] std per joint of a demonstration's start around q_home
  approach_height: 0.06    # [m] left hand: via-point this high above the contact location
  approach_at: 0.65        # ... at this fraction of the duration, then straight down
  seed: 0
out: results/v_d

hydra:
  job:
    chdir: false
  run:
    dir: ${out}/hydra/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${out}/hydra/multirun_${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  output_subdir: null
