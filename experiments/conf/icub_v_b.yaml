# Paper Sec. V-B, the iCub part (Fig. 4): the base is fixed at the hip; a target for each hand
# is reached with high accuracy at a different time. Each hand's importance over time is
# learned: its palm ProMP is demonstrated precisely (sd 3 mm) at its own time and loosely
# (sd 4 cm) elsewhere, around targets far in front that the two arms cannot reach together.
#   python -m experiments.icub_v_b.run solver=qp      # one run (Hydra)
#   python -m experiments.icub_v_b                    # all rows, table and figures
#   python -m experiments.icub_v_b --solvers bayesian priorities=equal
defaults:
  - robot: icub
  - solver: bayesian
  - _self_

experiment: icub_v_b
duration: 3.0              # [s] of the demonstrations and of the run
dt: 0.005                  # control step [s], a multiple of the iCub scene's 1 ms timestep
seed: 0                    # demonstrations drawn from this seed
priorities: learned        # learned | time_average | equal | literal (wbc.promp.PRIORITY_ABLATIONS)
stochastic: false          # sample the hands' commands from their Gaussians (rng: seed, trial)
trial: 0                   # the trial number of a sampled run
trials: 5                  # sampled runs that python -m experiments.icub_v_b reports
robust: true               # robust tracking of the hand ProMPs (paper Sec. III-D)
order: [left, right]       # task order: the hierarchy of nullspace and hqp
limits:                    # joint-range and torque limits in the solver (qp and hqp only)
  kind: none               # none | damper (run.DamperLimits) | one_step (wbc.control.RobotLimits)
  kp: 100.0                # [1/s^2] damper stiffness (kd = 2 sqrt(kp)): approach a limit at 10 rad/s
  margin_deg: 2.0          # [deg] kept from each end of every joint's range (damper)
  torque: true             # also |M qdd + h| <= tau_max
shares_every: 10           # ticks between two weight_shares evaluations
demos:                     # the IK expert's demonstrations, one hand at a time
  n_demos: 10
  n_basis: 15
  cov_reg: 1.0e-2          # ProMP.fit ridge
  start_sd: 0.03           # [m] sd of the start knot (the palm at q_home)
  max_redraws: 100         # sampled paths the expert may refuse per hand before giving up
hands:                     # knots: rows [time [s], x, y, z [m] world, sd [m]] after the start (the
                           # palm at q_home, sd demos.start_sd); a tight knot on the target at
                           # the hand's own time, loose ones around a hover point elsewhere
  left:
    frame: l_gripper
    target: [0.47, 0.15, 0.70]   # [m] world: far in front, left (alone: reachable)
    time: 1.0                    # [s] when it must be reached
    knots:
      - [1.0, 0.47, 0.15, 0.70, 0.003]
      - [2.0, 0.45, 0.05, 0.90, 0.04]
      - [3.0, 0.45, 0.05, 0.90, 0.04]
  right:
    frame: r_gripper
    target: [0.47, -0.15, 0.70]  # [m] world: far in front, right
    time: 2.0
    knots:
      - [1.0, 0.45, -0.05, 0.90, 0.04]
      - [2.0, 0.47, -0.15, 0.70, 0.003]
      - [3.0, 0.45, -0.05, 0.90, 0.04]
posture:                   # wbc.tasks.Posture towards q_home, all 17 joints (lowest priority)
  kp: 25.0                 # [1/s^2]
  cov: 1.0e4               # [rad^2/s^4]: weak, it only resolves the redundancy
prior:                     # joint-space prior N(-kd qd, sigma^2 I) over qdd
  kd: 5.0                  # [1/s]
  sigma: 30.0              # [rad/s^2]
render: false              # rendered MuJoCo frames (MUJOCO_GL=egl) of the bayesian run
out: results/icub_v_b

hydra:
  job:
    chdir: false
  run:
    dir: ${out}/hydra/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${out}/hydra/multirun_${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  output_subdir: null
