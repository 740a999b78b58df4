# Paper Sec. IV / Table I: strict and regularised prioritisation near kinematic singularities.
#   python -m experiments.singularity                 # every method of `methods` below
#   python -m experiments.singularity solver=qp       # adds/uses the configured solver as "config"
#   python -m experiments.singularity reaches=[2.95,3.1] dt=0.001
defaults:
  - robot: planar3
  - solver: bayesian       # the solver of the extra "config" method (any solver by config)
  - _self_

experiment: singularity
seed: 0
dt: 0.002                  # [s]
q_start: [1.2, -0.8, -0.8]   # [rad] start at rest, end effector 2.39 m from the base
duration: 2.0              # [s]: out to the peak at 1 s, back by 2 s
reaches: [2.9, 2.99, 3.05] # [m] distance from the base of the end-effector target at 1 s
                           # (the arm is 3 m long: near, very near, and beyond full extension)
demos:                     # end-effector demonstrations for the task ProMP (task space only)
  n_demos: 10
  stds: [0.002, 0.005, 0.03]   # [m] spread of start, peak (t = 1 s) and end (t = 2 s)
  n_basis: 15
posture:                   # the conflicting task: bend the elbow and wrist
  q_ref: [-0.8, -0.8]      # [rad] joints 2 and 3 (the start posture)
  kp: 25.0                 # [1/s^2]
  cov: 1.0                 # [(rad/s^2)^2]
prior:                     # DefaultPrior N(-kd qd, sigma^2 W), W = I or M^-1
  kd: 2.0
  sigma: 10.0
lambdas: [1.0e-3, 1.0e-2, 1.0e-1]   # damped least squares
methods:                   # name: [solver, prior weighting]
  nullspace_I: [nullspace, identity]
  nullspace_Minv: [nullspace, inertia]
  bayesian_I: [bayesian, identity]
  bayesian_Minv: [bayesian, inertia]
include_config_solver: true   # also run cfg.solver (as method "config_<name>")
out: results/singularity
