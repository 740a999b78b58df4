# Paper Sec. V-B, the iCub part (Fig. 4): the base is fixed at the hip; a target for each hand
# is reached with high accuracy at a different time, by two expert attractors whose
# importance (covariance) varies over time; a posture task and a damping prior do the rest.
#   python -m experiments.icub_v_b.run solver=qp      # one run (Hydra)
#   python -m experiments.icub_v_b                    # the four solvers, table and figures
#   python -m experiments.icub_v_b --solvers bayesian hands.left.time=1.5
defaults:
  - robot: icub
  - solver: bayesian
  - _self_

experiment: icub_v_b
duration: 3.0              # [s] of the run
dt: 0.005                  # control step [s], a multiple of the iCub scene's 1 ms timestep
hands:                     # the expert attractors (wbc.tasks.Attractor on the palm frames)
  kp: 100.0                # [1/s^2]; kd = 2 sqrt(kp) (critically damped, 10 rad/s)
  left:
    frame: l_gripper
    target: [0.36, 0.16, 0.86]   # [m] world: in front, left, 31 cm above the table
    time: 1.0                    # [s] when it must be reached
  right:
    frame: r_gripper
    target: [0.36, -0.16, 0.68]  # [m] world: in front, right, 13 cm above the table
    time: 2.0
importance:                # covariance schedule of each attractor around its own time t_i
  tight: 1.0e-4            # [m^2/s^4] on [t_i - lead, t_i + hold]: the hand is what matters
  loose: 1.0e2             # [m^2/s^4] before t_i - lead - ramp and after t_i + hold + ramp
  lead: 0.6                # [s] the approach: 6 time constants of the critically damped law
  hold: 0.2                # [s] held after t_i
  ramp: 0.2                # [s] log-linear ramp between loose and tight, either side
posture:                   # wbc.tasks.Posture towards q_home, all 17 joints (lowest priority)
  kp: 25.0                 # [1/s^2]
  cov: 1.0                 # [rad^2/s^4]
prior:                     # joint-space prior N(-kd qd, sigma^2 I) over qdd
  kd: 5.0                  # [1/s]
  sigma: 10.0              # [rad/s^2]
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
