"""The paper's planar closed forms (tunneling mode, M-configuration) against forward kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kinematics_fd import fk_axial_radial_fd, normals_intersection

import kinematics as K
from kinematics import planar as P

G = K.PAPER_ROBOT
L = G.half_pitch_m


# ---------------------------------------------------------------------------------------- radius <-> angle
@settings(max_examples=200, deadline=None)
@given(
    radius=st.one_of(st.floats(1e-3, 1e4), st.floats(-1e4, -1e-3)),
    l=st.floats(0.01, 1.0),
)
def test_radius_angle_round_trip(radius: float, l: float) -> None:
    theta = P.joint_angle_for_radius(radius, l)
    assert (0 < theta < math.pi) if radius > 0 else (-math.pi < theta < 0)
    assert P.radius_for_joint_angle(theta, l) == pytest.approx(radius, rel=1e-9)


@settings(max_examples=200, deadline=None)
@given(theta=st.one_of(st.floats(0.01, math.pi - 1e-6), st.floats(-math.pi + 1e-6, -0.01)), l=st.floats(0.01, 1.0))
def test_angle_radius_round_trip(theta: float, l: float) -> None:
    assert P.joint_angle_for_radius(P.radius_for_joint_angle(theta, l), l) == pytest.approx(theta, rel=1e-9)


def test_straight_conventions() -> None:
    for straight in (None, math.inf, -math.inf):
        assert P.joint_angle_for_radius(straight, L) == math.pi
    assert P.radius_for_joint_angle(math.pi, L) == math.inf
    assert P.radius_for_joint_angle(-math.pi, L) == math.inf
    np.testing.assert_array_equal(P.radius_for_joint_angle(np.array([math.pi, -math.pi]), L), [np.inf, np.inf])
    thetas = P.joint_angle_for_radius(np.array([L, -L, np.inf]), L)
    np.testing.assert_allclose(thetas, [math.pi / 2, -math.pi / 2, math.pi])


def test_minimum_radius_is_the_papers_18_cm() -> None:
    # At the 90 deg joint limit theta = pi/2 and R = l = 0.182 m: the paper's measured 18 cm minimum, 14 % of the
    # 1.287 m body (Sec. IV-B); geometry.total_length_m is 1.288 m (Table I sums).
    r = P.radius_for_joint_angle(K.planar_from_deflection(math.pi / 2), L)
    assert r == pytest.approx(0.182, abs=1e-12)
    assert P.tunneling_min_radius(G) == pytest.approx(0.182, abs=1e-12)
    assert round(r / 1.287, 2) == 0.14
    assert round(r / G.total_length_m, 2) == 0.14


# --------------------------------------------------------------------------------------------- tunneling
@pytest.mark.parametrize("n", [2, 3, 4, 7, 20])
def test_closed_form_centres_equal_fk(n: int) -> None:
    rng = np.random.default_rng(n)
    yaw = rng.uniform(-math.pi / 2, math.pi / 2, (5, n - 1))
    q = np.zeros((5, n - 1, 2))
    q[..., 1] = yaw
    poses = K.forward_kinematics(q, L)
    np.testing.assert_allclose(P.tunneling_segment_centres(yaw, L), poses.segment_positions[..., :2], atol=1e-12)
    headings = P.planar_headings(yaw)
    np.testing.assert_allclose(np.cos(headings), poses.segment_axes[..., 0], atol=1e-12)
    np.testing.assert_allclose(np.sin(headings), poses.segment_axes[..., 1], atol=1e-12)


@pytest.mark.parametrize("radius", [0.182, 0.25, 0.5, 2.0, -0.3, -1.0])
@pytest.mark.parametrize("n", [2, 4, 9])
def test_tunneling_angles_put_every_segment_on_the_circle(radius: float, n: int) -> None:
    g = G.with_segments(n)
    q = P.tunneling_joint_angles(radius, g)
    assert q.shape == (n - 1, 2)
    np.testing.assert_array_equal(q[:, 0], 0.0)
    assert np.all(q[:, 1] == q[0, 1]) and np.sign(q[0, 1]) == np.sign(radius)
    poses = K.forward_kinematics(q, L)
    centre = np.array([0.0, radius])
    # Every centre is R from (0, R) and every axis is tangent there: the normals meet at the centre of rotation.
    np.testing.assert_allclose(np.linalg.norm(poses.segment_positions[:, :2] - centre, axis=1), abs(radius), rtol=1e-9)
    if n > 2:
        np.testing.assert_allclose(
            normals_intersection(poses.segment_positions[:, :2], poses.segment_axes[:, :2]), centre, atol=1e-9
        )


def test_tunneling_straight_and_out_of_range() -> None:
    np.testing.assert_array_equal(P.tunneling_joint_angles(None, G), np.zeros((3, 2)))
    np.testing.assert_array_equal(P.tunneling_joint_angles(math.inf, G), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"0\.182 m"):
        P.tunneling_joint_angles(0.1, G)
    with pytest.raises(ValueError, match="NaN"):
        P.tunneling_joint_angles(math.nan, G)
    clamped = P.tunneling_joint_angles(-0.1, G, clamp=True)
    np.testing.assert_allclose(clamped[:, 1], -math.pi / 2)


def test_tunneling_screw_speeds_push_equally() -> None:
    w = P.tunneling_screw_speeds(0.3, G)
    np.testing.assert_allclose(w, np.array([1, -1, 1, -1]) * 0.3 * G.max_screw_speed_rad_s)
    nut = G.handedness * w * G.screw_lead_m / (2 * math.pi)
    np.testing.assert_allclose(nut, 0.3 * 0.23)  # 30 % of the paper's 0.23 m/s lead speed, every segment
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        P.tunneling_screw_speeds(1.5, G)


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 16), seed=st.integers(0, 2**32 - 1), with_rates=st.booleans())
def test_axial_radial_match_fk_finite_differences(n: int, seed: int, with_rates: bool) -> None:
    rng = np.random.default_rng(seed)
    q = np.zeros((n - 1, 2))
    q[:, 1] = rng.uniform(-1.5, 1.5, n - 1)
    twist = rng.uniform(-1, 1, 3)
    rates = np.zeros_like(q)
    if with_rates:
        rates[:, 1] = rng.uniform(-2, 2, n - 1)
    closed = P.tunneling_axial_radial(q[:, 1], twist, L, rates[:, 1] if with_rates else None)
    np.testing.assert_allclose(closed, fk_axial_radial_fd(q, L, twist, rates), atol=1e-7)


def test_joint_velocities_match_fk_finite_differences() -> None:
    rng = np.random.default_rng(11)
    q = np.zeros((6, 2))
    q[:, 1] = rng.uniform(-1.2, 1.2, 6)
    rates = np.zeros_like(q)
    rates[:, 1] = rng.uniform(-1, 1, 6)
    h = 1e-6
    ahead = K.forward_kinematics(q + h * rates, L).segment_positions
    behind = K.forward_kinematics(q - h * rates, L).segment_positions
    fd = (ahead - behind) / (2 * h)
    w = P.tunneling_joint_velocities(q[:, 1], rates[:, 1], L)
    np.testing.assert_allclose(w, fd[:, :2], atol=1e-8)
    np.testing.assert_array_equal(w[0], 0.0)


@pytest.mark.parametrize("radius", [0.2, 0.43, -0.8])
def test_tunneling_turn_has_no_radial_slip_and_equal_axial(radius: float) -> None:
    g = G.with_segments(6)
    q = P.tunneling_joint_angles(radius, g)
    v = 0.2
    ar = P.tunneling_axial_radial(q[:, 1], [v, 0.0, v / radius], L)
    np.testing.assert_allclose(ar[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(ar[:, 0], v, rtol=1e-12)


# ---------------------------------------------------------------------------------------- M-configuration
def test_m_config_joint_angles_alternate() -> None:
    q = P.m_config_joint_angles(math.radians(140), G.with_segments(6))
    np.testing.assert_allclose(np.degrees(q[:, 1]), [40, -40, 40, -40, 40])
    np.testing.assert_array_equal(q[:, 0], 0.0)
    np.testing.assert_array_equal(P.m_config_joint_angles(math.pi, G), np.zeros((3, 2)))
    for bad in (math.radians(90), math.radians(60), math.radians(181)):
        with pytest.raises(ValueError, match="theta_m"):
            P.m_config_joint_angles(bad, G)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 10])
@pytest.mark.parametrize("theta_m_deg", [100, 140, 180])
def test_m_frame_centres_and_headings_equal_fk(n: int, theta_m_deg: float) -> None:
    g = G.with_segments(n)
    theta_m = math.radians(theta_m_deg)
    q = P.m_config_joint_angles(theta_m, g)
    t_head_m = P.m_frame_from_head(q, g)
    poses = K.forward_kinematics(q, L)
    t_m_head = np.linalg.inv(t_head_m)
    centres_m = poses.segment_positions[:, :2] @ t_m_head[:2, :2].T + t_m_head[:2, 2]
    np.testing.assert_allclose(centres_m, P.m_config_segment_centres(theta_m, g), atol=1e-12)
    # Paper (n = 4): y = (5 - 2 i) l cos(theta'/2) for paper i = 1..4.
    if n == 4:
        d = math.pi - theta_m
        np.testing.assert_allclose(centres_m[:, 1], [3 * L * math.cos(d / 2), L * math.cos(d / 2),
                                                     -L * math.cos(d / 2), -3 * L * math.cos(d / 2)], atol=1e-12)
    axes_m = poses.segment_axes[:, :2] @ t_m_head[:2, :2].T
    alpha = P.m_config_segment_headings(theta_m, g)
    np.testing.assert_allclose(axes_m, np.stack([np.cos(alpha), np.sin(alpha)], -1), atol=1e-12)
    # x_m is y_m turned -90 deg about z.
    np.testing.assert_allclose(t_head_m[:2, 0], [t_head_m[1, 1], -t_head_m[0, 1]])


@pytest.mark.parametrize("n", [2, 4, 7])
def test_m_config_velocities_agree_with_the_general_model_and_fk(n: int) -> None:
    g = G.with_segments(n)
    theta_m = math.radians(130)
    q = P.m_config_joint_angles(theta_m, g)
    t_head_m = P.m_frame_from_head(q, g)
    rng = np.random.default_rng(n)
    for _ in range(5):
        twist_m = rng.uniform(-1, 1, 3)
        twist_h = P.transform_twist(twist_m, t_head_m)
        m_form = P.m_config_axial_radial(theta_m, twist_m, g)
        np.testing.assert_allclose(m_form, P.tunneling_axial_radial(q[:, 1], twist_h, L), atol=1e-12)
        np.testing.assert_allclose(m_form, fk_axial_radial_fd(q, L, twist_h), atol=1e-7)


def test_transform_twist_round_trip() -> None:
    t = P.m_frame_from_head(P.m_config_joint_angles(math.radians(120), G), G)
    tw = np.array([0.2, -0.3, 0.9])
    np.testing.assert_allclose(P.transform_twist(P.transform_twist(tw, t), np.linalg.inv(t)), tw, atol=1e-12)
    icr_m, _ = K.instantaneous_centre(tw)
    icr_h, _ = K.instantaneous_centre(P.transform_twist(tw, t))
    np.testing.assert_allclose(t[:2, :2] @ icr_m + t[:2, 2], icr_h, atol=1e-12)


def _twist_from_rolling(theta_m: float, w: np.ndarray, g: K.SnakeGeometry, slip: float = 0.0) -> np.ndarray:
    """Least-squares m-frame twist whose radial velocities equal the rolling ones (independent of predict)."""
    # u_r_i = [row of m_config_axial_radial]: linear in the twist, so build the matrix column by column.
    cols = [P.m_config_axial_radial(theta_m, e, g)[:, 1] for e in np.eye(3)]
    a = np.stack(cols, -1)
    b = P.radial_velocity_for_slip(w, slip, g.screw_radius_m)
    twist, *_ = np.linalg.lstsq(a, b, rcond=None)
    np.testing.assert_allclose(a @ twist, b, atol=1e-12)  # consistent: the ratios are exact
    return twist


@pytest.mark.parametrize("n", [3, 4, 6])
@pytest.mark.parametrize("theta_m_deg", [100, 140, 170])
def test_m_config_ratios_give_the_radius(n: int, theta_m_deg: float) -> None:
    g = G.with_segments(n)
    theta_m = math.radians(theta_m_deg)
    y = P.m_config_segment_centres(theta_m, g)[:, 1]
    for radius in (0.51, -0.51, 0.05, 3.0):
        ratios = P.m_config_screw_ratios(radius, theta_m, g)
        assert np.max(np.abs(ratios)) == pytest.approx(1.0)
        np.testing.assert_allclose(ratios[0] * (y - radius), ratios * (y[0] - radius), atol=1e-12)
        twist = _twist_from_rolling(theta_m, 10.0 * ratios, g)
        assert twist[0] > 0  # positive speed drives +x_m
        assert twist[0] / twist[2] == pytest.approx(radius, rel=1e-9)
        assert twist[1] == pytest.approx(0.0, abs=1e-9)
    spin = P.m_config_screw_ratios(0.0, theta_m, g)
    np.testing.assert_allclose(spin, -y / np.max(np.abs(y)))
    twist = _twist_from_rolling(theta_m, spin, g)
    np.testing.assert_allclose(twist[:2], 0.0, atol=1e-12)
    assert twist[2] > 0
    np.testing.assert_array_equal(P.m_config_screw_ratios(None, theta_m, g), np.ones(n))
    np.testing.assert_array_equal(P.m_config_screw_ratios(math.inf, theta_m, g), np.ones(n))


def test_m_config_screw_speeds_inverse_model() -> None:
    theta_m = math.radians(140)
    for slip in (0.0, 0.3):
        w = P.m_config_screw_speeds(0.2, 0.5, theta_m, G, slip=slip)
        twist = _twist_from_rolling(theta_m, w, G, slip)
        np.testing.assert_allclose(twist, [0.2, 0.0, 0.5], atol=1e-12)
    ratios = P.m_config_screw_ratios(0.2 / 0.5, theta_m, G)
    # The inverse model's speeds are the ratios times one common factor (same radius, 0.4 m).
    scale = P.m_config_screw_speeds(0.2, 0.5, theta_m, G) / ratios
    np.testing.assert_allclose(scale, scale[0], rtol=1e-9)
    assert scale[0] > 0
    with pytest.raises(ValueError, match="slip"):
        P.m_config_screw_speeds(0.2, 0.5, theta_m, G, slip=1.0)


def test_slip_relation() -> None:
    r = G.screw_radius_m
    # A positive spin rolling without slip moves the centre to the segment's right (-y).
    assert P.radial_velocity_for_slip(2.0, 0.0, r) == pytest.approx(-2.0 * r)
    assert P.slip_ratio(-2.0 * r, 2.0, r) == pytest.approx(0.0)
    assert P.slip_ratio(0.0, 2.0, r) == pytest.approx(1.0)  # spinning in place
    w = np.array([1.0, -3.0, 7.0])
    s = np.array([0.0, 0.25, 0.9])
    u = P.radial_velocity_for_slip(w, s, r)
    np.testing.assert_allclose(P.slip_ratio(u, w, r), s, atol=1e-12)
    np.testing.assert_allclose(P.screw_speed_for_radial_velocity(u, s, r), w, rtol=1e-12)
