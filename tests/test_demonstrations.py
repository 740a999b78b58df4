"""The demonstration expert: smooth paths and inverse kinematics, checked independently."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.demonstrations import inverse_kinematics_path, smooth_path
from wbc.errors import InvalidInputError, SolverError
from wbc.robots import get_robot


def test_smooth_path_interpolates_at_rest_and_is_consistent():
    kt = np.array([0.0, 0.7, 2.0])
    wp = np.array([[0.0, 0.0], [1.0, 2.0], [3.0, -1.0]])
    t = np.linspace(0.0, 2.0, 2001)
    x, xd, xdd = smooth_path(kt, wp, t)
    np.testing.assert_allclose(smooth_path(kt, wp, kt)[0], wp, atol=1e-12)
    np.testing.assert_allclose(xd[[0, -1]], 0.0, atol=1e-12)
    h = t[1] - t[0]  # derivatives against central differences
    np.testing.assert_allclose((x[2:] - x[:-2]) / (2 * h), xd[1:-1], atol=1e-5)
    # accelerations are continuous, the jerk jumps at the knots: O(h · jump) there
    np.testing.assert_allclose((xd[2:] - xd[:-2]) / (2 * h), xdd[1:-1], atol=0.05)


def test_smooth_path_rejects_bad_knots():
    with pytest.raises(InvalidInputError) as e:
        smooth_path([0.0, 0.0], np.zeros((2, 1)), [0.0])
    assert e.value.param == "knot_times"
    with pytest.raises(InvalidInputError) as e:
        smooth_path([0.0, 1.0], np.zeros((2, 1)), [2.0])
    assert e.value.param == "t"


def test_inverse_kinematics_follows_the_path_on_the_panda():
    robot = get_robot("panda")
    model, frame = robot.model, robot.ee_frame
    model.update(robot.q_home, np.zeros(7))
    x0 = model.frame_position(frame)
    t = np.linspace(0.0, 1.0, 51)
    path, _, _ = smooth_path(
        [0.0, 0.5, 1.0], [x0, x0 + [0.1, 0.15, -0.1], x0 + [0.25, -0.1, -0.3]], t
    )
    q = inverse_kinematics_path(model, frame, path, robot.q_home, tol=1e-6)
    for qi, xi in zip(q, path):  # forward kinematics of the answer, evaluated afresh
        model.update(qi, np.zeros(7))
        assert np.linalg.norm(model.frame_position(frame) - xi) < 1e-6
    assert np.max(np.abs(np.diff(q, axis=0))) < 0.1  # a continuous joint path, no jumps


def test_inverse_kinematics_refuses_unreachable_paths():
    robot = get_robot("planar", n_links=3)
    far = np.array([[2.0, 0.0, 0.0], [5.0, 0.0, 0.0]])  # the arm is 3 m long
    with pytest.raises(SolverError, match="not reached"):
        inverse_kinematics_path(robot.model, "ee", far, robot.q_home + 0.3, max_iter=50)
