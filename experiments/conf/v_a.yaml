# Sec. V-A of the paper: data-driven task-space adaptation on the 7-link planar arm.
#   python -m experiments.v_a                       # the default run (results/v_a)
#   python -m experiments.v_a solver=qp out=results/v_a_qp
#   python -m experiments.v_a n_reproductions=40 dt=0.001
defaults:
  - robot: planar7
  - solver: bayesian
  - _self_

experiment: v_a
seed: 0                    # demonstrations from seed, reproduction i from [seed, 1, i]
dt: 0.002                  # control step [s], a multiple of the planar scene's 1 ms timestep
n_reproductions: 20        # MuJoCo reproductions per case
noise: true                # sample every controller's command, N(K_t y + k_t, Sigma_u / dt), per tick
                           # (ProMPController(rng=...)): the stochastic controller of Eq. 3
priority: spread           # priority model of both primitives (wbc.promp.PRIORITIES); literal:
                           # the Eq. 3 covariance Sigma_u / dt (the model before issue 7)
demos:                     # the minimum-effort teacher (experiments/v_a/expert.py)
  n_demos: 10
  duration: 1.0            # [s]: the paper's 1 s movement, so its t = 0.33 s and 0.66 s as is
  n_steps: 100             # grid intervals of the optimal-control problem (h = 10 ms)
  q_start_std: 0.004       # [rad] spread of the start configuration about the robot's q_home
  via_times: [0.33, 1.0]   # [s]
  via_means: [[3.8, 4.6], [2.2, 5.4]]   # [m] end-effector x, y
  via_stds: [0.005, 0.08]  # [m] low variability at t = 0.33 s, more at the end
promp:
  n_basis: 15
  cov_reg: 0.1             # ProMP.fit's regularisation of Sigma_w (docs/promp.md); 0.1, not the
                           # library's 1e-2: see docs/results.md, Sec. V-A (start velocity)
  cov_reg_target: diagonal # what it adds: the diagonal of the sample covariance, or isotropic
condition:                 # task-space conditioning (no inverse kinematics anywhere)
  time: 0.66               # [s]
  offsets: [[0.25, -0.25], [-0.2, 0.3]]   # [m] new via-points = task ProMP mean at `time` + offset
  std: 0.005               # [m] standard deviation of the conditioning observations
  prior_scales: [1.0, 100.0]   # joint ProMP priority x c (K_ref x sqrt(c)): same command and
                               # noise, 1/c of its weight against the task
ablations: [literal, time_average]   # extra cases with both primitives' priorities ablated
                           # (wbc.promp.ablate_priorities; joint prior x 1): the reproduction and
                           # the two conditionings
robust:                    # robust (Sec. III-D) against the original controller
  perturbation: [0.05, -0.05, 0.05, -0.05, 0.0, 0.0, 0.0]   # [rad] added to the start configuration
out: results/v_a
