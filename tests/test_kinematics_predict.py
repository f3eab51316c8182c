"""predict_motion against the paper's closed forms and against independent FK-based computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from kinematics_fd import fk_axial_radial_fd, fk_planar_velocities_fd, normals_intersection

import kinematics as K
from kinematics import planar as P

G = K.PAPER_ROBOT
L = G.half_pitch_m
NS = [2, 3, 4, 5, 8, 14, 32, 64]


@pytest.mark.parametrize("n", NS)
@pytest.mark.parametrize("theta_deg", [95.0, 120.0, 150.0, 175.0, -100.0, -160.0])
def test_equal_planar_angles_turn_about_l_tan_half_theta(n: int, theta_deg: float) -> None:
    g = G.with_segments(n)
    theta = math.radians(theta_deg)
    q = np.zeros((n - 1, 2))
    q[:, 1] = K.deflection_from_planar(theta)
    w = P.tunneling_screw_speeds(0.5, g)
    pred = K.predict_motion(g, q, w, "screw")
    expected = L * math.tan(theta / 2)
    assert pred.turning_radius_m == pytest.approx(expected, rel=1e-3)
    # The centre of rotation is on the side the body bends to, at (0, R) in the head frame.
    assert np.sign(pred.icr[1]) == np.sign(q[0, 1])
    np.testing.assert_allclose(pred.icr, [0.0, expected], atol=1e-3 * abs(expected))
    assert pred.twist[0] > 0  # forward screws drive forward
    assert abs(pred.twist[1]) < 1e-6 * abs(pred.twist[0])  # the paper's y_h-dot = 0


@pytest.mark.parametrize("n", NS)
def test_icr_agrees_with_fk_normals_and_finite_differences(n: int) -> None:
    g = G.with_segments(n)
    radius = 0.6 if n < 10 else 1.5
    q = P.tunneling_joint_angles(radius, g)
    w = P.tunneling_screw_speeds(0.8, g)
    pred = K.predict_motion(g, q, w, "screw")
    poses = K.forward_kinematics(q, L)
    if n > 2:  # two segments' normals are parallel here only when straight; with n = 2 they still meet
        icr_fk = normals_intersection(poses.segment_positions[:, :2], poses.segment_axes[:, :2])
        np.testing.assert_allclose(pred.icr, icr_fk, atol=1e-3 * radius)
    # Moving FK along the predicted twist: no radial slip and every segment advances at the lead speed.
    ar = fk_axial_radial_fd(q, L, pred.twist)
    np.testing.assert_allclose(ar[:, 1], 0.0, atol=1e-6)
    np.testing.assert_allclose(ar[:, 0], 0.8 * g.lead_speed_m_s, rtol=1e-3)
    fd = fk_planar_velocities_fd(q, L, pred.twist)[:, :2]
    np.testing.assert_allclose(pred.segment_velocities, fd, atol=1e-6)


def test_straight_snake_drives_straight() -> None:
    pred = K.predict_motion(G, np.zeros((3, 2)), P.tunneling_screw_speeds(1.0, G), "screw")
    assert pred.turning_radius_m is None and pred.icr is None
    np.testing.assert_allclose(pred.twist, [0.23, 0.0, 0.0], atol=1e-9)


def _twist_in_m_frame(pred: K.MotionPrediction, q: np.ndarray, g: K.SnakeGeometry) -> tuple[np.ndarray, np.ndarray]:
    t_head_m = P.m_frame_from_head(q, g)
    t_m_head = np.linalg.inv(t_head_m)
    return P.transform_twist(pred.twist, t_m_head), t_m_head


@pytest.mark.parametrize("n", [3, 4, 5, 8])
@pytest.mark.parametrize("theta_m_deg", [100.0, 140.0, 160.0])
def test_m_config_turn_in_place_does_not_translate(n: int, theta_m_deg: float) -> None:
    g = G.with_segments(n)
    theta_m = math.radians(theta_m_deg)
    q = P.m_config_joint_angles(theta_m, g)
    w = 0.3 * g.max_screw_speed_rad_s * P.m_config_screw_ratios(0.0, theta_m, g)
    pred = K.predict_motion(g, q, w, "wheel")
    twist_m, _ = _twist_in_m_frame(pred, q, g)
    assert twist_m[2] > 0
    # The origin's speed is tiny against the speed of the end segments (|wz| times their distance).
    tip = abs(twist_m[2]) * P.m_config_segment_centres(theta_m, g)[0, 1]
    np.testing.assert_allclose(twist_m[:2], 0.0, atol=1e-5 * tip)


@pytest.mark.parametrize("n", [3, 4, 6])
@pytest.mark.parametrize("theta_m_deg", [100.0, 140.0, 160.0])
@pytest.mark.parametrize("radius", [0.51, -0.51, 1.2])
def test_m_config_ratios_give_the_predicted_radius(n: int, theta_m_deg: float, radius: float) -> None:
    g = G.with_segments(n)
    theta_m = math.radians(theta_m_deg)
    q = P.m_config_joint_angles(theta_m, g)
    w = 0.3 * g.max_screw_speed_rad_s * P.m_config_screw_ratios(radius, theta_m, g)
    for slip in (0.0, 0.4):
        pred = K.predict_motion(g, q, w, "wheel", slip=slip)
        twist_m, t_m_head = _twist_in_m_frame(pred, q, g)
        icr_m = t_m_head[:2, :2] @ pred.icr + t_m_head[:2, 2]
        # The centre of rotation sits R along y_m from the m-frame origin, and the robot drives along +x_m.
        np.testing.assert_allclose(icr_m, [0.0, radius], atol=1e-3 * abs(radius))
        assert twist_m[0] > 0
        assert twist_m[0] / twist_m[2] == pytest.approx(radius, rel=1e-3)


@pytest.mark.parametrize("n", [3, 4, 6])
def test_m_config_straight_driving_uses_equal_speeds(n: int) -> None:
    g = G.with_segments(n)
    theta_m = math.radians(140)
    ratios = P.m_config_screw_ratios(None, theta_m, g)
    np.testing.assert_array_equal(ratios, np.ones(n))
    q = P.m_config_joint_angles(theta_m, g)
    w = 0.3 * g.max_screw_speed_rad_s * ratios
    pred = K.predict_motion(g, q, w, "wheel")
    assert pred.turning_radius_m is None
    twist_m, _ = _twist_in_m_frame(pred, q, g)
    # The paper's inverse model: x_m-dot = w r (1 - s) / cos(theta'/2).
    d = math.pi - theta_m
    speed = w[0] * g.screw_radius_m / math.cos(d / 2)
    np.testing.assert_allclose(twist_m, [speed, 0.0, 0.0], rtol=1e-5, atol=1e-5 * speed)


def test_m_config_matches_the_inverse_model() -> None:
    theta_m = math.radians(140)
    q = P.m_config_joint_angles(theta_m, G)
    w = P.m_config_screw_speeds(0.15, -0.4, theta_m, G, slip=0.2)
    pred = K.predict_motion(G, q, w, "wheel", slip=0.2)
    twist_m, _ = _twist_in_m_frame(pred, q, G)
    np.testing.assert_allclose(twist_m, [0.15, 0.0, -0.4], atol=1e-6)
