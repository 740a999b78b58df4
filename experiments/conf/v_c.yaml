# Paper Sec. V-C: increased data efficiency. Each hand reaches one of three end-points at
# t = 1 s (left hand the -x ones, right hand the +x ones): nine combinations. Baselines, from
# each combination's demonstrations only: the paper's, one task-space ProMP per hand and
# combination with the same joint prior as ours (task_per_combination); and one joint-space
# ProMP per combination (joint_per_combination). Ours: one task-space ProMP per hand target,
# from every demonstration that contains it (3x the data), combined by the solver with a
# joint-space ProMP prior (learned from all demonstrations).
#   python -m experiments.v_c                       # the whole figure (all n, all trials)
#   python -m experiments.v_c stochastic=true out=results/v_c_sampled
#   python -m experiments.v_c n_demos=[5] n_trials=2 dt=0.01
defaults:
  - robot: planar_two_arm
  - solver: bayesian
  - _self_

experiment: v_c
duration: 1.0              # [s] the end-points are reached at t = 1 s
dt: 0.005                  # control step [s] (planar scene: 1 ms MuJoCo timestep)
seed: 0                    # trial k draws its demonstrations from [seed, k]
n_trials: 10               # different random demonstration sets
n_demos: [5, 10, 15, 20]   # demonstrations per task combination (nested subsets per trial)
n_jobs: 2                  # joblib workers (one trial per job)
targets:                   # end-points [m]; the paper's (+-4, 1), (+-4, 4), (+-2, 6)
  left: [[-4.0, 1.0], [-4.0, 4.0], [-2.0, 6.0]]
  right: [[4.0, 1.0], [4.0, 4.0], [2.0, 6.0]]
expert:                    # the demonstrator: IK of smooth hand paths, both hands at once
  sample_rate: 50.0        # [Hz]
  outward: 1.0             # [m] the mid via-point is moved this far away from the body in x
  sigma_mid: 0.2           # [m] std of the mid-time via-point of each hand
  sigma_end: 0.1           # [m] std of a demonstration's end-point around the true one
  posture_gain: 0.2        # IK null-space pull to q_home per iteration (keeps one branch)
promp:
  n_basis: 8               # per dimension, task and joint primitives alike
  cov_reg: 1.0e-2
  robust: false            # robust tracking (paper Sec. III-D) of the hand primitives
# The hand tasks' priorities of the `prioritised` rows, one row each (wbc.promp
# PRIORITY_ABLATIONS): learned (time-varying, from the demonstrated spread; the default),
# time_average (each task's priority fixed at its time-average), equal, literal (Sigma_u/dt).
priorities: [learned, time_average, equal, literal]
prior_scale: 1.0           # the shared joint prior's priority x c (K_ref x sqrt(c)): 1/c of its
                           # weight against the hand tasks, same mean command
stochastic: false          # true: every controller samples its command (rng seeded per run)
trace:                     # the priority figure: one `prioritised` reproduction
  trial: 0
  n_demos: 20
  combination: [2, 2]      # (left target, right target) indices: (-2, 6) with (2, 6)
out: results/v_c
