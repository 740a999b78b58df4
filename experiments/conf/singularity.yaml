# Paper Sec. IV / Table I: strict and regularised prioritisation near kinematic singularities.
#   python -m experiments.singularity                 # every case of `cases`, every method
#   python -m experiments.singularity cases=[planar7] # one robot case only
#   python -m experiments.singularity solver=qp       # adds/uses the configured solver as "config"
#   python -m experiments.singularity case_defs.planar3.reaches=[2.95,3.1] dt=0.001
defaults:
  - robot@case_defs.planar3.robot: planar3
  - robot@case_defs.planar7.robot: planar7
  - solver: bayesian       # the solver of the extra "config" method (any solver by config)
  - _self_

experiment: singularity
seed: 0
dt: 0.002                  # [s]
duration: 2.0              # [s]: out to the peak at 1 s, back by 2 s
cases: [planar3, planar7]  # which of case_defs run, in this order
case_defs:
  planar3:                 # 3 joints, 2 + 2 task rows: nothing left to the prior
    q_start: [1.2, -0.8, -0.8]   # [rad] start at rest, end effector 2.39 m from the base
    reaches: [2.9, 2.99, 3.05]   # [m] distance from the base of the end-effector target at 1 s
                                 # (the arm is 3 m long: near, very near, beyond full extension)
    task2:                 # the conflicting task: bend the elbow and wrist
      kind: posture        # Posture on `joints` towards `q_ref` [rad]
      joints: [joint2, joint3]
      q_ref: [-0.8, -0.8]  # [rad] (the start posture)
      kp: 25.0             # [1/s^2]
      cov: 1600.0          # [(rad/s^2)^2] (40 rad/s^2)^2: a 0.1 rad tolerance through the
                           # k_p = 400 s^-2 of the ProMP's priority (K_ref); the end effector's
                           # is (0.6-11 m/s^2)^2 (its 2 mm-3 cm spread), so task 2 is the looser
  planar7:                 # 7 joints, 2 + 1 task rows: 4 joints left to the prior (Σ_q)
    q_start: [1.2, -0.3, -0.3, -0.3, -0.3, -0.3, -0.3]  # [rad] end effector 5.80 m out
    reaches: [6.9, 6.97, 6.99, 7.05]   # [m] (the arm is 7 m long)
    task2:                 # the conflicting task: keep the middle joint bent
      kind: posture
      joints: [joint4]
      q_ref: [-0.3]        # [rad] (the start posture)
      kp: 25.0             # [1/s^2]
      cov: 1600.0          # [(rad/s^2)^2] as on planar3
    # (kind: frame, frame: joint4, axes: [0, 1] holds the tip of link 3 where it starts:
    # that makes the end-effector target unreachable by t = 0.35 s at any reach, and both
    # strict hierarchies fail there, far from the singularity; not the comparison wanted)
demos:                     # end-effector demonstrations for the task ProMP (task space only)
  n_demos: 10
  stds: [0.002, 0.005, 0.03]   # [m] spread of start, peak (t = 1 s) and end (t = 2 s)
  n_basis: 15
  cov_reg: 1.0e-2          # ProMP.fit's regularisation (diagonal target, the default)
task1:                     # the end-effector ProMP's controller (priority "spread", the default)
  robust: true             # Sec. III-D: the arm starts at rest, the ProMP's mean start velocity
                           # is 2.5 cm/s (basis fit) with sd 0.5 mm/s: squared Mahalanobis
                           # distance 2531; without it the ee misses by 0.4 m rms, strict or not
prior:                     # DefaultPrior N(-kd qd, sigma^2 W), W = I or M^-1
  kd: 2.0
  sigma: 300.0             # [rad/s^2] the weakest: variance 9e4, 56 x task 2's
lambdas: [1.0e-3, 1.0e-2, 1.0e-1]   # damped least squares
methods:                   # name: [solver, prior weighting]
  nullspace_I: [nullspace, identity]
  nullspace_Minv: [nullspace, inertia]
  bayesian_I: [bayesian, identity]
  bayesian_Minv: [bayesian, inertia]
include_config_solver: true   # also run cfg.solver (as method "config_<name>")
out: results/singularity
