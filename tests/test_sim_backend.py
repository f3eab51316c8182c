"""The simulator behind the RobotBridge protocol: registry, determinism, faults, link, limits, runner, config."""

from __future__ import annotations

import itertools
import math
import threading
import time

import numpy as np
import pytest

import kinematics as K
from robot_bridge import BridgeError, RobotBridge, RobotCommand, available_backends, make_backend
from robot_bridge.sim import TERRAINS, SimBackend, SimConfig, SimConfigError, load_sim_config, sim_config_from_dict
from robot_bridge.sim.config import FaultConfig, LinkConfig

G = K.PAPER_ROBOT
DT = 1.0 / 75.0


def busy_command(t: float = 0.0) -> RobotCommand:
    """Joints moving and screws turning, so every sensor has something to read."""
    q = np.zeros((G.joints, 2))
    q[:, K.YAW] = 0.5 * math.sin(t)
    q[:, K.PITCH] = 0.2
    return RobotCommand(q, np.zeros(G.joints, bool), G.handedness * 4.0)


def run(sim: SimBackend, steps: int) -> list:
    states = []
    for k in range(steps):
        sim.send(busy_command(k * DT))
        states.append(sim.step(DT))
    return states


def test_registered_as_sim_and_implements_the_protocol() -> None:
    assert "sim" in available_backends()
    sim = make_backend("sim", G, realtime=False)
    assert isinstance(sim, RobotBridge)
    assert sim.name == "sim"
    assert set(TERRAINS) >= {"gravel", "grass", "sand", "snow", "mineral_oil", "water", "tile", "concrete",
                             "forest_floor"}
    assert sim.TERRAINS == TERRAINS
    sim.set_terrain("sand")
    assert sim.terrain == "sand"
    with pytest.raises(BridgeError, match="available"):
        sim.set_terrain("lava")
    assert sim.latest_state() is None
    sim.close()
    sim.close()


def test_state_fields_are_filled_with_the_right_shapes() -> None:
    sim = make_backend("sim", G.with_segments(6), realtime=False)
    n = 6
    q = np.zeros((n - 1, 2))
    sim.send(RobotCommand(q, np.zeros(n - 1, bool), np.full(n, 2.0)))
    sim.step()
    state = sim.step()
    assert state is not None and state is not sim.latest_state()  # latest_state adds the age of the data
    s = sim.latest_state()
    assert s is not None
    assert s.joint_angles.shape == (n - 1, 2) and s.joint_velocities.shape == (n - 1, 2)
    assert s.screw_speeds.shape == (n,) and s.screw_currents_a.shape == (n,) and s.temperatures_c.shape == (n,)
    assert s.imu.orientation_wxyz.shape == (n, 4) and s.imu.angular_velocity.shape == (n, 3)
    assert s.imu.linear_acceleration.shape == (n, 3) and s.joint_currents_a.shape == (n - 1, 2)
    assert s.segment_positions_world.shape == (n, 3) and s.segment_rotations_world.shape == (n, 3, 3)
    assert np.allclose(s.segment_positions_world[:, 2], G.blade_tip_radius_m)  # resting on the ground
    assert s.compliant.shape == (n - 1,) and len(s.joint_faults) == n - 1 and not s.has_fault
    assert s.link.connected and s.link.segments_online.all()
    assert s.link.data_age_s > 0 and 20.0 < s.bus_voltage_v <= 24.1
    with pytest.raises(BridgeError, match="shapes"):
        sim.send(RobotCommand(np.zeros((2, 2)), np.zeros(2, bool), np.zeros(3)))


def test_same_seed_same_run_different_seed_different_noise() -> None:
    a = run(make_backend("sim", G, realtime=False, seed=11, terrain="gravel"), 60)
    b = run(make_backend("sim", G, realtime=False, seed=11, terrain="gravel"), 60)
    c = run(make_backend("sim", G, realtime=False, seed=12, terrain="gravel"), 60)
    for sa, sb in zip(a, b, strict=True):
        assert np.array_equal(sa.joint_angles, sb.joint_angles)
        assert np.array_equal(sa.imu.linear_acceleration, sb.imu.linear_acceleration)
        assert np.array_equal(sa.segment_positions_world, sb.segment_positions_world)
        assert sa.stamp == sb.stamp and sa.link.round_trip_ms == sb.link.round_trip_ms
    assert not np.array_equal(a[-1].imu.linear_acceleration, c[-1].imu.linear_acceleration)
    assert not np.array_equal(a[-1].screw_currents_a, c[-1].screw_currents_a)
    # the physics does not depend on the noise: the same true trajectory
    assert np.allclose(a[-1].segment_positions_world, c[-1].segment_positions_world)


def test_joints_respect_rate_acceleration_and_range() -> None:
    sim = make_backend("sim", G, realtime=False)
    far = np.zeros((G.joints, 2))
    far[:, K.YAW] = 3.0  # beyond the +-90 deg hemisphere
    far[:, K.PITCH] = -3.0
    sim.send(RobotCommand(far, np.zeros(G.joints, bool), np.zeros(G.segments)))
    prev = sim.true_joint_angles
    rates = []
    for _ in range(150):
        sim.step(DT)
        q = sim.true_joint_angles
        rates.append((q - prev) / DT)
        prev = q
    rates = np.array(rates)
    cfg = sim.config.joint
    assert np.abs(rates).max() <= cfg.max_rate_rad_s + 1e-9
    # the acceleration limit holds except for the last step, which lands on the target (within 25 %)
    assert np.abs(np.diff(rates, axis=0)).max() / DT <= 1.25 * cfg.max_accel_rad_s2
    assert np.allclose(sim.true_joint_angles[:, K.YAW], math.pi / 2)
    assert np.allclose(sim.true_joint_angles[:, K.PITCH], -math.pi / 2)


def test_screws_track_speed_with_an_acceleration_limit() -> None:
    sim = make_backend("sim", G, realtime=False)
    target = G.handedness * G.max_screw_speed_rad_s
    sim.send(RobotCommand(np.zeros((G.joints, 2)), np.zeros(G.joints, bool), target))
    s1 = sim.step(DT)
    assert s1 is not None
    assert np.abs(s1.screw_speeds).max() <= sim.config.screw.max_accel_rad_s2 * DT + 0.05
    for _ in range(60):
        state = sim.step(DT)
    assert np.allclose(state.screw_speeds, target, atol=0.05)
    assert np.all(np.sign(state.screw_speeds) == G.handedness)  # alternating as commanded


def test_stuck_joint_and_offline_segment_show_up_as_faults() -> None:
    sim = make_backend("sim", G, realtime=False, seed=2)
    sim.step(DT)
    sim.inject_fault("joint_stuck", 1)
    q = np.zeros((G.joints, 2))
    q[:, K.YAW] = 0.6
    sim.send(RobotCommand(q, np.zeros(G.joints, bool), np.zeros(G.segments)))
    for _ in range(100):
        state = sim.step(DT)
    assert state.joint_faults == (None, "stuck", None)
    assert state.has_fault
    assert sim.true_joint_angles[1, K.YAW] == 0.0  # it did not move
    assert sim.true_joint_angles[0, K.YAW] == pytest.approx(0.6, abs=1e-3)  # the others did
    sim.inject_fault("segment_offline", 3)
    state = sim.step(DT)
    assert state.link.connected is False
    assert state.link.segments_online.tolist() == [True, True, True, False]
    assert state.joint_faults[2] == "segment offline"
    assert np.isnan(state.screw_speeds[3]) and np.isnan(state.imu.orientation_wxyz[3]).all()
    assert np.isnan(state.joint_angles[2]).all() and not np.isnan(state.joint_angles[0]).any()
    sim.clear_faults()
    state = sim.step(DT)
    assert state.link.connected and not state.has_fault


def test_encoder_dropout_freezes_the_reading() -> None:
    config = SimConfig(faults=(FaultConfig("encoder_dropout", 0, at_s=0.2),))
    sim = make_backend("sim", G, realtime=False, config=config)
    q = np.zeros((G.joints, 2))
    q[:, K.YAW] = 0.4
    sim.send(RobotCommand(q, np.zeros(G.joints, bool), np.zeros(G.segments)))
    states = [sim.step(DT) for _ in range(60)]
    late = [s for s in states if s.stamp > 0.25]
    assert all(s.joint_faults[0] == "encoder dropout" for s in late)
    assert all(np.array_equal(s.joint_angles[0], late[0].joint_angles[0]) for s in late)
    assert not np.array_equal(late[0].joint_angles[1], late[-1].joint_angles[1])  # joint 1 kept moving


def test_link_latency_and_loss_from_config() -> None:
    n = 14
    sim = make_backend("sim", G.with_segments(n), realtime=False,
                       config=SimConfig(link=LinkConfig(loss_probability=0.3), seed=5))
    command = RobotCommand(np.zeros((n - 1, 2)), np.zeros(n - 1, bool), np.zeros(n))
    trips, lost = [], 0
    for _ in range(400):
        sim.send(command)
        state = sim.step(DT)
        if state is None:
            lost += 1
        else:
            trips.append(state.link.round_trip_ms)
    mean = 8.85 + 0.31 * (n - 1)  # Sec. IV-A: 12.88 ms for 14 segments, just under one 75 Hz period
    assert np.mean(trips) == pytest.approx(mean, abs=0.05)
    assert 0.05 < np.std(trips) < 0.2
    assert 0.2 < lost / 400 < 0.4
    assert sim.latest_state().link.dropped_messages > lost  # commands were lost too


def test_robot_states_stop_and_off() -> None:
    sim = make_backend("sim", G, realtime=False)
    q = np.zeros((G.joints, 2))
    q[:, K.YAW] = 0.5
    sim.send(RobotCommand(q, np.zeros(G.joints, bool), G.handedness * 3.0))
    for _ in range(20):
        sim.step(DT)
    sim.send(RobotCommand(q, np.zeros(G.joints, bool), G.handedness * 3.0, robot_state="stop"))
    held = sim.true_joint_angles
    for _ in range(60):
        state = sim.step(DT)
    assert np.allclose(state.screw_speeds, 0.0, atol=0.05)
    assert np.allclose(sim.true_joint_angles, held, atol=0.03)  # stops within its braking distance
    sim.send(RobotCommand(q, np.zeros(G.joints, bool), G.handedness * 3.0, robot_state="off"))
    state = sim.step(DT)
    assert state.compliant.all()


def test_reset_and_pose() -> None:
    sim = make_backend("sim", G, realtime=False)
    q = np.zeros((G.joints, 2))
    q[:, K.YAW] = 0.3
    sim.reset(q, pose=(1.0, 2.0, 0.5))
    state = sim.step(DT)
    assert np.allclose(sim.true_joint_angles, q)
    assert state.segment_positions_world[0, :2] == pytest.approx([1.0, 2.0], abs=1e-9)
    head_x = state.segment_rotations_world[0][:, 0]
    assert math.atan2(head_x[1], head_x[0]) == pytest.approx(0.5)


def test_lifted_segment_does_not_push() -> None:
    """Raise the head by pitching its joint: three segments touch, the head hangs from joint 0."""
    sim = make_backend("sim", G, realtime=False, terrain="gravel")
    q = np.zeros((G.joints, 2))
    q[0, K.PITCH] = math.radians(30)
    sim.reset(q)
    state = sim.step(DT)
    assert sim.contact.tolist() == [False, True, True, True]
    assert state.segment_positions_world[0, 2] > state.segment_positions_world[1, 2] + 0.05
    # holding the lifted head costs current on joint 0's pitch axis (gravity), the others hold nothing
    for _ in range(10):
        state = sim.step(DT)
    assert abs(state.joint_currents_a[0, K.PITCH]) > 0.5
    assert np.abs(state.joint_currents_a[1:, K.PITCH]).max() < 0.2


def test_real_time_runner_publishes_and_stops() -> None:
    sim = make_backend("sim", G, rate_hz=200.0)
    got: list = []
    unsubscribe = sim.subscribe(got.append)
    sim.connect()
    try:
        sim.send(busy_command())
        deadline = time.monotonic() + 5.0
        while len(got) < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(got) >= 20
        stamps = [s.stamp for s in got]
        assert all(b > a for a, b in itertools.pairwise(stamps))
    finally:
        unsubscribe()
        sim.close()
    assert not any(t.name == "sim-runner" for t in threading.enumerate())
    with pytest.raises(BridgeError):
        sim.send(busy_command())


def test_config_from_toml(tmp_path) -> None:
    path = tmp_path / "robot.toml"
    path.write_text(
        '[sim]\nrate_hz = 50.0\nseed = 9\nterrain = "grass"\n[sim.joint]\nmax_rate_rad_s = 1.5\n'
        '[sim.link]\nloss_probability = 0.1\n[[sim.faults]]\nkind = "joint_stuck"\nindex = 2\n',
        encoding="utf-8",
    )
    cfg = load_sim_config(path)
    assert cfg.rate_hz == 50.0 and cfg.seed == 9 and cfg.terrain == "grass"
    assert cfg.joint.max_rate_rad_s == 1.5 and cfg.link.loss_probability == 0.1
    assert cfg.faults == (FaultConfig("joint_stuck", 2),)
    sim = make_backend("sim", G, realtime=False, config=path)
    assert sim.terrain == "grass"
    assert sim.step(DT).joint_faults[2] == "stuck"
    with pytest.raises(SimConfigError, match=r"sim\.joint\.max_rate"):
        sim_config_from_dict({"joint": {"max_rate": 1.0}})
    with pytest.raises(SimConfigError, match="loss_probability"):
        sim_config_from_dict({"link": {"loss_probability": 1.5}})
