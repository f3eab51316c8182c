"""Emulated sensors: quantisation, IMU physics, currents from load, thermal model, bus voltage; terrain presets."""

from __future__ import annotations

import math

import numpy as np
import pytest

import kinematics as K
from kinematics.conventions import rot_x, rot_y, rot_z
from robot_bridge import RobotCommand, make_backend
from robot_bridge.sim import TERRAINS, get_terrain
from robot_bridge.sim.config import SimConfig
from robot_bridge.sim.sensors import SensorModel, quat_wxyz_from_matrix

G = K.PAPER_ROBOT
DT = 1.0 / 75.0


def test_joint_encoders_are_14_bit() -> None:
    sim = make_backend("sim", G, realtime=False, seed=4)
    q = np.zeros((G.joints, 2))
    q[:, K.YAW] = [0.1234, -0.5, 0.77]
    sim.reset(q)
    state = sim.step(DT)
    lsb = 2 * math.pi / 16384  # AS5048B, Sec. II-A
    counts = state.joint_angles / lsb
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(state.joint_angles - q).max() < 3 * lsb


def test_imu_reads_gravity_and_orientation_at_rest() -> None:
    sim = make_backend("sim", G, realtime=False, seed=1)
    sim.reset(pose=(0.0, 0.0, 0.7))
    for _ in range(5):
        state = sim.step(DT)
    imu = state.imu
    assert np.allclose(np.linalg.norm(imu.orientation_wxyz, axis=1), 1.0)
    expected = quat_wxyz_from_matrix(rot_z(0.7))
    assert np.abs(np.abs((imu.orientation_wxyz * expected).sum(1)) - 1.0).max() < 1e-3
    assert np.allclose(imu.linear_acceleration, [0.0, 0.0, 9.81], atol=0.1)  # gravity included, body z up
    assert np.abs(imu.angular_velocity).max() < 0.02


def test_imu_gyro_sees_the_turn() -> None:
    sim = make_backend("sim", G, realtime=False, terrain="mineral_oil")
    q = np.zeros((G.joints, 2))
    q[:, K.YAW] = math.radians(40)
    sim.reset(q)
    sim.send(RobotCommand(q, np.zeros(G.joints, bool), G.handedness * G.max_screw_speed_rad_s))
    for _ in range(60):
        state = sim.step(DT)
    yaw_rate = sim._body.twist[2]
    assert yaw_rate > 0.1
    assert np.allclose(state.imu.angular_velocity[:, 2], yaw_rate, atol=0.02)


def test_quaternion_from_matrix_round_trips() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(-math.pi, math.pi, (200, 3))
    rots = rot_z(a[:, 0]) @ rot_y(a[:, 1]) @ rot_x(a[:, 2])
    q = quat_wxyz_from_matrix(rots)
    w, x, y, z = q.T
    back = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    assert np.allclose(back, rots, atol=1e-7)


def test_screw_current_follows_speed_and_load() -> None:
    from kinematics.planar import m_config_joint_angles

    sim = make_backend("sim", G, realtime=False, terrain="concrete", seed=1)
    m = m_config_joint_angles(math.radians(140), G)
    sim.reset(m)
    still = sim.step(DT)
    assert np.abs(still.screw_currents_a).max() < 0.1  # stopped screws draw nothing
    w = np.array([3.0, 3.0, -3.0, 3.0])  # one screw fighting the others: it must push against the ground
    sim.send(RobotCommand(m, np.zeros(G.joints, bool), w))
    for _ in range(40):
        state = sim.step(DT)
    assert np.all(np.sign(state.screw_currents_a) == np.sign(w))  # signed like the speed
    assert np.all(np.abs(state.screw_currents_a) > sim.config.screw.no_load_current_a)
    assert abs(state.screw_currents_a[2]) > abs(state.screw_currents_a[0])


def test_thermal_model_approaches_71_c_under_heavy_joint_load() -> None:
    cfg = SimConfig()
    sensors = SensorModel(G, cfg, np.random.default_rng(0))
    heavy = np.zeros((G.joints, 2))
    heavy[0, K.PITCH] = cfg.joint.no_load_current_a + cfg.joint.continuous_current_a  # one axis at 3.4 Nm
    screws = np.zeros(G.segments)
    for _ in range(3600):  # an hour in 1 s steps
        sensors.update_thermal(1.0, heavy, screws)
    assert sensors.temperatures[1] == pytest.approx(71.0, abs=2.0)  # Fig. 6: 71 C under heavy U-joint load
    assert sensors.temperatures[0] == pytest.approx(25.0 + 8.0 * 1.5, abs=0.5)  # idle electronics
    # the first minutes: still warming up (first order, minutes of time constant)
    fresh = SensorModel(G, cfg, np.random.default_rng(0))
    for _ in range(60):
        fresh.update_thermal(1.0, heavy, screws)
    assert 25.0 < fresh.temperatures[1] < 50.0


def test_bus_voltage_sags_under_load() -> None:
    sim = make_backend("sim", G, realtime=False, seed=3)
    rest = [sim.step(DT).bus_voltage_v for _ in range(20)]
    q = np.zeros((G.joints, 2))
    q[0, K.PITCH] = math.radians(45)  # lift the head: joint 0 holds it
    sim.send(RobotCommand(q, np.zeros(G.joints, bool), G.handedness * G.max_screw_speed_rad_s))
    loaded = [sim.step(DT).bus_voltage_v for _ in range(80)][-20:]
    assert 23.5 < np.mean(loaded) < np.mean(rest) <= 24.0


def test_terrain_presets_are_documented() -> None:
    for name in ("gravel", "grass", "sand", "snow", "mineral_oil", "water", "tile", "concrete", "forest_floor"):
        assert name in TERRAINS
        t = get_terrain(name)
        assert t.source and t.description
        assert (t.nut_efficiency > 0) == t.propellable
    assert get_terrain("tile").kind == "rigid" and get_terrain("gravel").kind == "granular"
