"""The domain parameters of the standing V-D (the fields of the experiment's schema)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class PostureParams:
    kp: float = 100.0  # [1/s^2] stiffness of the posture task on the legs (home posture)
    upper_kp: float = 30.0  # [1/s^2] ... on the torso and the arms
    free_hips: bool = True  # true: the hips' pitch gets the weak covariance (the robot may
    # bend at the hips as well as at the torso)
    leg_cov: float = 1e-2  # [rad^2/s^4] its covariance on the legs, and on the torso's yaw
    # and roll (they keep their home angles: the lean is the torso's pitch; a free torso yaw
    # turns the right shoulder forward to its joint limit, which the controller's model
    # lacks, and the robot collapses, measured)
    stiff_left_elbow: bool = True  # with support: the left elbow gets leg_cov (its home angle)
    upper_cov: float = 10.0  # ... on the torso and the arms (weak: the hands' ProMPs lead;
    # at 1 or 100 the right hand's reach stops 19-26 cm short, measured)


@dataclass
class HoldParams:
    kp: float = 100.0  # [1/s^2] once the hand is down: an attractor of its orientation at
    # the touch (a point contact leaves the hand free to turn about it: it rolls off)
    cov: float = 100.0  # [rad^2/s^4] weak (chosen on seed 1, 1 reproduction per row: with
    # 1e-2 the held orientation, with the hand anchored and the torso still leaning for the
    # right hand's reach, folds the left arm into its elbow and wrist limits and puts the
    # forearm on the table; 6 of 9 rows fell under qp, 6 under bayesian; with 100, 1 of 9 under
    # qp, 3 under bayesian; with 1e4, 4 under bayesian)


@dataclass
class BalanceParams:
    on: bool = True  # the balance task (experiments.v_d.balance.SupportBalance):
    # the capture point of the centre of mass kept inside the support polygon (feet, and the
    # hand once down). On seed 1, 2 reproductions per row: with support 13/18 (bayesian) and
    # 18/18 (qp) reproductions stood with it and without it; without support all fell both
    # ways (bayesian's right hand then ends 10-30 cm from the object instead of 34-86 cm)
    unsupported: bool = True  # ... also in the reach without support (the same controller
    # in both rows; it does not keep the unsupported reach up)
    kp: float = 10.0  # [1/s^2]
    cov: float = 1e-2  # [m^2/s^4] (as humanoid_table3's centre-of-mass task)
    margin: float = 0.02  # [m]


@dataclass
class PriorParams:
    kd: float = 0.0  # [1/s] DefaultPrior: q̈ ~ N(-kd q̇, sigma^2 I)
    sigma: float = 10.0  # [rad/s^2] (at 10 the ProMP tasks barely move the arms)


@dataclass
class DemoParams:
    n_demos: int = 10  # single-arm demonstrations per task (support location, object)
    n_basis: int = 15  # Gaussian basis functions of each ProMP
    target_noise: float = 0.01  # [m] std of a demonstration's end point
    via_noise: float = 0.005  # [m] std of its via-point
    start_noise: float = 0.01  # [m] std of its start around the hand's home position
    approach_height: float = 0.10  # [m] left hand: via-point this high above the location
    approach_at: float = 0.5  # ... at this fraction of the duration, then down
    press: float = 0.015  # [m] left hand: the demonstrated end point is this far below the
    # table top (a press: the hand reaches the table even when it ends a little short)
    seed: int = 0


@dataclass
class LimitParams:
    form: str = "damper"  # damper: velocity dampers (experiments.v_d.limits);
    # one_step: wbc.solvers.joint_limits (the acceleration form over one control step)
    horizon: float = 0.1  # [s] damper: the velocity after a step <= the distance left / this
    margin: float = 0.02  # [rad] damper: the limits are kept this far inside the model's
    soft: bool = False  # damper, solvers without inequalities (bayesian): the dampers as a
    # task (experiments.v_d.limits.LimitDamper) of variance soft_cov (off: on seed 1,
    # 2 reproductions per row, 11 of 18 supported reproductions stood with it, 13 without)
    soft_cov: float = 1e-4  # [rad^2/s^4]
    free: list = field(default_factory=lambda: ["l_wrist"])  # damper: joints (names containing
    # one of these) without limit rows: their mechanical stops are left to carry the load


@dataclass
class StandingParams:
    contact: str = "blue"  # blue | green | red: the left hand's support location
    object: str = "marker"  # marker | ball | cake: the right hand's target
    support: bool = True  # false: the reach without support (the left arm rests)
    rep: int = 0  # cell key: which reproduction (its start state is seeded by (seed, rep))
    n_reproductions: int = 5  # reproductions per row (cells rep = 0 .. n - 1)
    dt: float = 0.004  # [s] control step, a multiple of the scene's 1 ms MuJoCo step
    duration_left: float = 1.6  # [s] demonstrated duration of the left hand's primitive
    duration_right: float = 3.0  # [s] ... of the right hand's reach
    settle: float = 1.0  # [s] simulated after the longer primitive ends
    init_noise: float = 0.02  # [rad] std of the upper body's start around home
    robust: bool = True  # robust tracking (paper Sec. III-D) of the hand ProMPs
    priority_scale: float = 0.1  # the hand ProMPs' priority gains x this (K_ref: their
    # priority covariances / this^2)
    mu: float = 0.8  # friction coefficient of every contact (soles, hand)
    force_sigma: float = 0.0  # [N] std of the force prior per contact; 0: the controller's
    # default, one contact's share of the weight (m |g| / 8 = 35 N)
    joint_limits: bool = True  # the joints' position and velocity limits as inequalities
    # (solvers with inequalities only: qp, hqp; bayesian cannot express them: limits.soft)
    limits: LimitParams = field(default_factory=lambda: LimitParams())
    contact_kp: float = 100.0  # [1/s^2] contact stabilisation (kd = 2 sqrt(kp))
    fall_drop: float = 0.10  # [m] a fall: the base this far below its standing height
    after_fall: float = 0.3  # [s] simulated after a fall before the run stops
    force_window: float = 0.5  # [s] the support force is averaged over the last this long
    posture: PostureParams = field(default_factory=PostureParams)
    prior: PriorParams = field(default_factory=PriorParams)
    hold: HoldParams = field(default_factory=HoldParams)
    balance: BalanceParams = field(default_factory=BalanceParams)
    demos: DemoParams = field(default_factory=DemoParams)
