"""Simulator locomotion against the paper: tunneling radii, lead speed, M-configuration turning and Table III.

Everything runs the stepped backend at dt = 1/75 s (the robot's loop) on the true world poses it reports.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import kinematics as K
from robot_bridge import RobotCommand, make_backend
from robot_bridge.sim.terrain import TABLE_III_M_S, TABLE_III_SPEED_FRACTION, TABLE_III_THETA_M_DEG

DT = 1.0 / 75.0
GEOMETRY = K.PAPER_ROBOT
L = GEOMETRY.half_pitch_m


def fit_circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Algebraic least-squares circle (Kasa) through ``(k, 2)`` points: ``(centre (2,), radius)``."""
    a = np.c_[2.0 * xy, np.ones(len(xy))]
    b = (xy**2).sum(1)
    c = np.linalg.lstsq(a, b, rcond=None)[0]
    return c[:2], float(math.sqrt(c[2] + c[0] ** 2 + c[1] ** 2))


def drive(bridge, command: RobotCommand, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Send one command, step ``steps`` times; returns world centres ``(steps, n, 3)`` and headings ``(steps,)``."""
    bridge.send(command)
    centres, headings = [], []
    for _ in range(steps):
        state = bridge.step(DT)
        assert state is not None
        centres.append(state.segment_positions_world.copy())
        headings.append(bridge.pose[2])
    return np.array(centres), np.unwrap(np.array(headings))


def tunneling_joints(theta: float) -> np.ndarray:
    """Every joint at the paper's planar angle ``theta``: yaw deflection ``pi - theta``."""
    q = np.zeros((GEOMETRY.joints, 2))
    q[:, K.YAW] = math.pi - theta
    return q


def m_config_joints(theta_m: float) -> np.ndarray:
    """Our M-configuration convention: yaw ``+d, -d, ...`` from the head joint, ``d = pi - theta_m``."""
    try:
        from kinematics.planar import m_config_joint_angles

        return m_config_joint_angles(theta_m, GEOMETRY)
    except ImportError:  # pragma: no cover - planar.py is another engineer's
        q = np.zeros((GEOMETRY.joints, 2))
        q[:, K.YAW] = (math.pi - theta_m) * np.where(np.arange(GEOMETRY.joints) % 2 == 0, 1.0, -1.0)
        return q


@pytest.mark.parametrize("theta_deg", [100, 110, 120, 130, 140, 150, 160, 170])
def test_tunneling_on_gravel_turns_at_l_tan_half_theta(theta_deg: int) -> None:
    from kinematics import predict_motion

    theta = math.radians(theta_deg)
    q = tunneling_joints(theta)
    w = GEOMETRY.handedness * GEOMETRY.max_screw_speed_rad_s  # w_i = h_i * w, full speed
    sim = make_backend("sim", GEOMETRY, realtime=False, terrain="gravel", seed=3)
    sim.reset(q)
    expected = L * math.tan(theta / 2.0)
    speed = sim.terrain_preset.nut_efficiency * GEOMETRY.lead_speed_m_s
    steps = int((0.6 * math.pi * expected / speed + 0.5) / DT)  # a bit over a quarter turn after spin-up
    centres, headings = drive(sim, RobotCommand(q, np.zeros(GEOMETRY.joints, bool), w), steps)
    start = int(0.5 / DT)  # screws at speed
    assert headings[-1] - headings[start] >= math.pi / 2  # at least a quarter turn, to the left
    _, radius = fit_circle(centres[start:, 0, :2])
    assert radius == pytest.approx(expected, rel=0.03)
    predicted = predict_motion(GEOMETRY, q, w, "screw").turning_radius_m
    assert predicted is not None
    assert radius == pytest.approx(predicted, rel=0.03)


@pytest.mark.parametrize("terrain", ["ideal", "mineral_oil"])
def test_tunneling_straight_on_an_ideal_medium_reaches_the_lead_speed(terrain: str) -> None:
    sim = make_backend("sim", GEOMETRY, realtime=False, terrain=terrain)
    q = np.zeros((GEOMETRY.joints, 2))
    w = GEOMETRY.handedness * GEOMETRY.max_screw_speed_rad_s
    centres, headings = drive(sim, RobotCommand(q, np.zeros(GEOMETRY.joints, bool), w), 150)
    speed = np.linalg.norm(centres[-1, 0, :2] - centres[75, 0, :2]) / (74 * DT)
    assert speed == pytest.approx(0.23, abs=0.002)  # the paper's lead speed (Sec. II-A)
    assert abs(headings[-1]) < 1e-6


def m_config_ratios(radius: float, theta_m: float) -> np.ndarray:
    from kinematics.planar import m_config_screw_ratios

    return np.asarray(m_config_screw_ratios(radius, theta_m, GEOMETRY), dtype=float)


@pytest.mark.parametrize("theta_m_deg", [120, 140])
def test_m_config_on_concrete_turns_in_place(theta_m_deg: int) -> None:
    theta_m = math.radians(theta_m_deg)
    q = m_config_joints(theta_m)
    ratios = m_config_ratios(0.0, theta_m)
    w = ratios / np.abs(ratios).max() * 0.3 * GEOMETRY.max_screw_speed_rad_s
    sim = make_backend("sim", GEOMETRY, realtime=False, terrain="concrete")
    sim.reset(q)
    sim.send(RobotCommand(q, np.zeros(GEOMETRY.joints, bool), w))
    for _ in range(int(0.5 / DT)):  # screws up to speed
        sim.step(DT)
    h0 = sim.pose[2]
    c0 = sim.world_poses()[0][:, :2].mean(0)
    worst = 0.0
    steps = 0
    while abs(sim.pose[2] - h0) < 2.0 * math.pi:
        sim.step(DT)
        steps += 1
        assert steps < 75 * 60, "did not complete a full turn in a minute"
        worst = max(worst, float(np.linalg.norm(sim.world_poses()[0][:, :2].mean(0) - c0)))
    assert worst < 0.02


@pytest.mark.parametrize("theta_m_deg", [120, 140])
def test_m_config_on_concrete_follows_the_ratio_radius(theta_m_deg: int) -> None:
    theta_m = math.radians(theta_m_deg)
    q = m_config_joints(theta_m)
    ratios = m_config_ratios(0.51, theta_m)
    w = ratios / np.abs(ratios).max() * 0.3 * GEOMETRY.max_screw_speed_rad_s
    sim = make_backend("sim", GEOMETRY, realtime=False, terrain="concrete")
    sim.reset(q)
    centres, headings = drive(sim, RobotCommand(q, np.zeros(GEOMETRY.joints, bool), w), int(8.0 / DT))
    start = int(0.5 / DT)
    assert abs(headings[-1] - headings[start]) > math.pi / 2
    _, radius = fit_circle(centres[start:, :, :2].mean(1))
    assert radius == pytest.approx(0.51, abs=0.04)  # the paper's worst error at 51 cm


TABLE_III = TABLE_III_M_S  # the paper's Table III, defined once beside the terrain presets


@pytest.mark.parametrize("surface", sorted(TABLE_III))
def test_m_config_speed_reproduces_table_iii(surface: str) -> None:
    got = []
    for theta_m_deg in TABLE_III_THETA_M_DEG:
        q = m_config_joints(math.radians(theta_m_deg))
        w = np.full(GEOMETRY.segments, TABLE_III_SPEED_FRACTION * GEOMETRY.max_screw_speed_rad_s)  # straight
        sim = make_backend("sim", GEOMETRY, realtime=False, terrain=surface)
        sim.reset(q)
        centres, _ = drive(sim, RobotCommand(q, np.zeros(GEOMETRY.joints, bool), w), int(3.0 / DT))
        centroid = centres[:, :, :2].mean(1)
        start = int(1.0 / DT)
        path = np.linalg.norm(np.diff(centroid[start:], axis=0), axis=1).sum()  # distance travelled
        got.append(path / ((len(centroid) - 1 - start) * DT))
    assert np.abs(np.array(got) - np.array(TABLE_III[surface])).max() < 0.03, (surface, np.round(got, 3))


def test_straight_m_config_on_forest_floor_stays_put_cores_spin() -> None:
    """Near straight there is no leverage: the shells' encoders read speed but the robot does not move."""
    q = m_config_joints(math.radians(170))
    w = np.full(GEOMETRY.segments, 0.3 * GEOMETRY.max_screw_speed_rad_s)
    sim = make_backend("sim", GEOMETRY, realtime=False, terrain="forest_floor")
    sim.reset(q)
    centres, _ = drive(sim, RobotCommand(q, np.zeros(GEOMETRY.joints, bool), w), 150)
    assert np.linalg.norm(centres[-1, :, :2].mean(0) - centres[0, :, :2].mean(0)) < 1e-3
    state = sim.latest_state()
    assert state is not None
    assert np.all(np.abs(state.screw_speeds - w) < 0.1)


def test_compliant_body_follows_the_head_through_gravel() -> None:
    """Cave run (Sec. IV-B): only the head joint is actuated, the others are back-drivable."""
    q = np.zeros((GEOMETRY.joints, 2))
    q[0, K.YAW] = math.radians(40)
    compliant = np.array([False, True, True])
    w = GEOMETRY.handedness * 0.5 * GEOMETRY.max_screw_speed_rad_s
    sim = make_backend("sim", GEOMETRY, realtime=False, terrain="gravel")
    sim.reset(np.zeros((GEOMETRY.joints, 2)))
    drive(sim, RobotCommand(q, compliant, w), int(1.0 / DT))
    yaw_early = sim.true_joint_angles[:, K.YAW]
    assert yaw_early[1] < 0.0  # swinging the head left kicks the next segment right (reaction)
    _, headings = drive(sim, RobotCommand(q, compliant, w), int(7.0 / DT))
    yaw = sim.true_joint_angles[:, K.YAW]
    assert yaw[0] == pytest.approx(math.radians(40), abs=1e-3)
    # as the body follows the head round its arc, the compliant joint behind it bends the same way
    assert yaw[1] > math.radians(10)
    assert headings[-1] > headings[0] + 0.3  # the robot turns left, led by its head
    state = sim.latest_state()
    assert state is not None
    assert np.all(np.abs(state.joint_angles) <= math.pi / 2 + 1e-9)
