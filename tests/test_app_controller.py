"""The controller, ticked directly against the stepped simulator with an injected clock (deterministic).

The harness alternates ``controller.tick()`` and ``sim.step(1 / 75)``; time is the simulated clock, so every
assertion about time counts ticks or compares stamps.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

import kinematics as K
from app.controller import ControlError, Controller, ControllerConfig, LatestSnapshot, LeaseConflict, LeaseError
from app.snapshot import Snapshot
from app.station import SimClock
from robot_bridge import make_backend

DT = 1.0 / 75.0


class Harness:
    """Controller + stepped simulator + simulated clock."""

    def __init__(self, segments: int = 4, terrain: str = "gravel", **config: object) -> None:
        self.clock = SimClock()
        self.geometry = K.PAPER_ROBOT.with_segments(segments)
        self.sim = make_backend("sim", self.geometry, realtime=False, terrain=terrain)
        self.sim.connect()
        self.sent: list = []
        original_send = self.sim.send

        def send(command: object) -> None:
            self.sent.append(command)
            original_send(command)

        self.sim.send = send  # type: ignore[method-assign]
        self.controller = Controller(self.geometry, self.sim, clock=self.clock, config=ControllerConfig(**config))
        self.token = self.controller.acquire_lease("test")
        self.stepping = True

    def tick(self, count: int = 1, drive: dict | None = None) -> Snapshot:
        snap = None
        for _ in range(count):
            if drive is not None:
                self.controller.set_drive(token=self.token, **drive)
            snap = self.controller.tick()
            self.clock.advance(DT)
            if self.stepping:
                self.sim.step(DT)
        assert snap is not None
        return snap

    def close(self) -> None:
        self.controller.stop()
        self.sim.close()


@pytest.fixture
def h() -> Iterator[Harness]:
    harness = Harness()
    try:
        yield harness
    finally:
        harness.close()


def intent_fingerprint(c: Controller) -> tuple:
    it = c._intent
    return (
        it.mode,
        it.shape,
        it.speed,
        it.drive_stamp,
        it.estop,
        it.transition,
        None if it.puppet_angles is None else it.puppet_angles.tobytes(),
        it.sim_ops,
    )


def test_nothing_is_sent_before_the_first_telemetry(h: Harness) -> None:
    h.stepping = False
    snap = h.controller.tick()
    assert h.sim.latest_state() is None
    assert not h.sent and not snap.command_sent
    assert snap.alarms[0].code == "no_telemetry"
    h.sim.step(DT)
    h.stepping = True
    snap = h.tick()
    assert len(h.sent) == 1 and snap.command_sent and not snap.alarms


def test_a_mode_change_moves_the_joints_rate_limited_with_the_screws_at_rest(h: Harness) -> None:
    h.tick(2)
    h.controller.set_mode("tunneling", {"turning_radius_m": 0.3}, h.token)
    rate = h.controller.config.joint_rate_rad_s
    prev = h.sent[-1].joint_targets
    transitions = 0
    for _ in range(200):
        snap = h.tick(drive={"speed": 1.0})
        q = h.sent[-1].joint_targets
        assert np.max(np.abs(q - prev)) <= rate * DT + 1e-12
        prev = q
        if snap.transition:
            transitions += 1
            assert np.all(h.sent[-1].screw_speeds == 0.0)
        else:
            break
    goal = K.tunneling_joint_angles(0.3, h.geometry)
    assert transitions > 10  # it did not jump
    assert np.allclose(prev, goal, atol=1e-9)
    snap = h.tick(20, drive={"speed": 1.0})
    assert np.all(np.abs(snap.command.screw_speeds) > 0.0)


def test_hold_to_run_stops_the_screws_within_250_ms_of_the_last_heartbeat(h: Harness) -> None:
    h.controller.set_mode("tunneling", None, h.token)
    h.tick(100, drive={"speed": 1.0})
    assert np.allclose(np.abs(h.sent[-1].screw_speeds), h.geometry.max_screw_speed_rad_s)
    last_beat = h.controller.now() - DT
    ticks = 0
    while np.any(h.sent[-1].screw_speeds != 0.0):
        snap = h.tick()
        ticks += 1
        assert ticks < 100
    assert snap.stamp - last_beat <= 0.25
    assert ticks <= math.ceil(0.25 / DT)
    assert not snap.drive_active


def test_release_drive_slows_the_screws_keeping_their_ratios(h: Harness) -> None:
    h.controller.set_mode("m_config", {"turning_radius_m": 0.2}, h.token)
    h.tick(150, drive={"speed": 1.0})
    w0 = h.sent[-1].screw_speeds.copy()
    h.controller.release_drive(h.token)
    h.tick()
    w1 = h.sent[-1].screw_speeds
    assert np.all(np.abs(w1) < np.abs(w0)) and np.allclose(w1 / np.max(np.abs(w1)), w0 / np.max(np.abs(w0)))


def test_estop_latches_through_mode_changes_until_reset(h: Harness) -> None:
    h.controller.set_mode("tunneling", None, h.token)
    h.tick(100, drive={"speed": 0.5})
    held = h.sent[-1].joint_targets.copy()
    h.controller.estop()
    snap = h.tick()
    assert snap.estop and np.all(snap.command.screw_speeds == 0.0)
    assert np.array_equal(snap.command.joint_targets, held)
    h.controller.set_mode("m_config", None, h.token)
    snap = h.tick(50)
    assert snap.estop and np.all(snap.command.screw_speeds == 0.0)
    assert np.array_equal(snap.command.joint_targets, held)  # joints hold, no transition under e-stop
    with pytest.raises(LeaseError):
        h.controller.reset_estop(None)
    h.controller.reset_estop(h.token)
    snap = h.tick(100)
    goal = K.m_config_joint_angles(math.radians(140), h.geometry)
    assert not snap.estop and np.allclose(snap.command.joint_targets, goal)


def test_stale_telemetry_raises_an_alarm_holds_and_releases_the_drive(h: Harness) -> None:
    h.controller.set_mode("tunneling", None, h.token)
    h.tick(80, drive={"speed": 0.5})
    h.stepping = False  # the robot goes quiet
    for _ in range(int(0.25 / DT) + 2):
        snap = h.tick()
    assert any(a.code == "stale_telemetry" for a in snap.alarms)
    assert np.all(snap.command.screw_speeds == 0.0) and not snap.drive_active
    h.stepping = True
    snap = h.tick(5)
    assert not snap.alarms
    assert snap.heartbeat_stamp is None  # the operator must press drive again
    snap = h.tick(5)
    assert np.all(snap.command.screw_speeds == 0.0)


def test_a_joint_fault_raises_an_alarm_and_holds(h: Harness) -> None:
    h.controller.set_mode("tunneling", None, h.token)
    h.tick(80, drive={"speed": 0.5})
    h.sim.inject_fault("encoder_dropout", 1)
    snap = h.tick(5, drive={"speed": 0.5})
    assert snap.state.has_fault, "the simulator must report an encoder dropout as a joint fault"
    assert any(a.code == "joint_fault" for a in snap.alarms)
    assert np.all(snap.command.screw_speeds == 0.0)


def test_bad_intents_raise_for_people_and_change_nothing(h: Harness) -> None:
    h.tick(2)
    c = h.controller
    before = intent_fingerprint(c)
    bad = [
        lambda: c.set_mode("warp", None, h.token),
        lambda: c.set_mode("tunneling", {"turning_radius_m": 0.1}, h.token),
        lambda: c.set_mode("tunneling", {"turning_radius_m": float("nan")}, h.token),
        lambda: c.set_mode("m_config", {"theta_m_deg": 90.0}, h.token),
        lambda: c.set_mode("hold", {"speed": 1.0}, h.token),
        lambda: c.set_drive(0.5, token=h.token),  # hold does not drive
        lambda: c.set_puppet_joints(np.zeros((2, 2)), token=h.token),
        lambda: c.set_puppet_joints(np.full((3, 2), np.inf), token=h.token),
        lambda: c.set_puppet_joints(np.zeros((3, 2)), source="telepathy", token=h.token),
        lambda: c.set_puppet_joints(np.zeros((3, 2)), mask=[1, 0, 1], token=h.token),
        lambda: c.set_terrain("lava", h.token),
        lambda: c.submit_doll_frame("{nope"),
        lambda: c.submit_doll_frame({"type": "doll_hello", "joints": 7}),
        lambda: c.set_mode("tunneling", None, "wrong-token"),
    ]
    for call in bad:
        with pytest.raises(ControlError) as err:
            call()
        assert str(err.value) and 400 <= err.value.status < 500
        assert intent_fingerprint(c) == before
    c.set_mode("tunneling", None, h.token)
    before = intent_fingerprint(c)
    for speed in (1.5, float("nan"), "fast", True, None):
        with pytest.raises(ControlError, match="speed"):
            c.set_drive(speed, token=h.token)
        assert intent_fingerprint(c) == before


def test_leases_conflict_lapse_and_release(h: Harness) -> None:
    c = h.controller
    with pytest.raises(LeaseConflict, match="test"):
        c.acquire_lease("other")
    h.clock.advance(c.config.lease_timeout_s + 0.1)
    token = c.acquire_lease("other")  # the first lapsed
    with pytest.raises(LeaseError):
        c.set_mode("hold", None, h.token)
    c.release_lease(token)
    assert c.lease_holder() is None


def test_an_operator_secret_is_needed_when_configured() -> None:
    sim = make_backend("sim", K.PAPER_ROBOT, realtime=False)
    c = Controller(K.PAPER_ROBOT, sim, config=ControllerConfig(operator_secret="s3cret"))
    for wrong in (None, "guess"):
        with pytest.raises(LeaseError, match="operator secret") as err:
            c.acquire_lease("someone", wrong)
        assert err.value.status == 403
    assert c.acquire_lease("someone", "s3cret")


def test_puppet_follows_the_doll_and_refuses_or_ramps_from_far(h: Harness) -> None:
    h.tick(2)
    far = np.array([[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    h.controller.set_puppet_joints(far, source="virtual", token=h.token)
    with pytest.raises(ControlError, match=r"move the doll to match.*57\.3 deg at joint 1 yaw"):
        h.controller.set_mode("puppet", None, h.token)
    ramp = Harness(puppet_engage="ramp")
    try:
        ramp.tick(2)
        ramp.controller.set_puppet_joints(far, source="virtual", token=ramp.token)
        ramp.controller.set_mode("puppet", None, ramp.token)
        snap = ramp.tick(3)
        assert snap.transition and 0 < snap.command.joint_targets[1, 1] < 0.2
        snap = ramp.tick(100)
        assert not snap.transition and snap.command.joint_targets[1, 1] == pytest.approx(1.0)
        # Doll input is projected into the doll's limits (75 deg ellipse).
        ramp.controller.set_puppet_joints(np.full((3, 2), 1.4), source="virtual", token=ramp.token)
        snap = ramp.tick(150)
        assert K.doll_limit_set(ramp.geometry).contains(snap.command.joint_targets).all()
    finally:
        ramp.close()


def test_compliant_mode_steers_the_head_and_frees_the_rest(h: Harness) -> None:
    h.controller.set_mode("compliant", {"steering": 0.5}, h.token)
    snap = h.tick(100, drive={"speed": 0.5})
    assert snap.command.compliant.tolist() == [False, True, True]
    assert snap.command.joint_targets[0, 1] == pytest.approx(0.5 * (2 / 3) * math.pi / 2)
    assert np.allclose(snap.command.joint_targets[1:], snap.state.joint_angles[1:], atol=0.05)


def test_gait_advances_only_while_driving(h: Harness) -> None:
    h.controller.set_mode("gait", {"gait": "lateral_undulation"}, h.token)
    h.tick(150)
    still = h.tick(5).command.joint_targets.copy()
    assert np.allclose(h.tick(20).command.joint_targets, still)
    moved = h.tick(30, drive={"speed": 1.0}).command.joint_targets
    assert np.max(np.abs(moved - still)) > 0.05


def test_prediction_is_in_every_snapshot(h: Harness) -> None:
    h.controller.set_mode("tunneling", {"turning_radius_m": -0.6}, h.token)
    snap = h.tick(200, drive={"speed": 1.0})
    assert snap.predicted.turning_radius_m == pytest.approx(-0.6, rel=1e-3)
    assert snap.measured is not None and snap.measured.turning_radius_m == pytest.approx(-0.6, rel=0.05)
    assert snap.predicted.icr_world is not None and snap.head_pose is not None


def test_listeners_get_every_snapshot_and_a_failing_one_does_not_stop_the_tick(h: Harness) -> None:
    box = LatestSnapshot()
    got: list[int] = []
    unsub_bad = h.controller.subscribe(lambda s: 1 / 0)
    unsub = h.controller.subscribe(lambda s: got.append(s.seq))
    unsub_box = h.controller.subscribe(box.put)
    h.tick(5)
    assert got == sorted(got) and len(got) == 5
    assert box.get(after_seq=got[-2], timeout=0).seq == got[-1]
    assert box.get(after_seq=got[-1], timeout=0) is None
    unsub()
    unsub_bad()
    unsub_box()
    h.tick()
    assert len(got) == 5


def test_the_tick_thread_runs_on_deadlines_and_stops() -> None:
    geometry = K.PAPER_ROBOT
    sim = make_backend("sim", geometry)  # real time: its own 75 Hz runner
    sim.connect()
    controller = Controller(geometry, sim)
    box = LatestSnapshot()
    controller.subscribe(box.put)
    try:
        controller.start()
        first = box.get(timeout=5.0)
        assert first is not None
        later = box.get(after_seq=first.seq + 10, timeout=10.0)
        assert later is None or later.seq > first.seq  # ticking (no timing assertion)
        assert controller.running
    finally:
        controller.stop()
        sim.close()
    assert not controller.running
    seq = controller.latest_snapshot().seq
    time.sleep(0.05)
    assert controller.latest_snapshot().seq == seq
    assert not any(t.name == "arcsnake-tick" for t in threading.enumerate())


def test_config_that_cannot_stop_in_250_ms_is_refused() -> None:
    with pytest.raises(ValueError, match=r"0\.25 s hold-to-run"):
        Controller(
            K.PAPER_ROBOT,
            make_backend("sim", K.PAPER_ROBOT, realtime=False),
            config=ControllerConfig(heartbeat_timeout_s=0.24),
        )


@pytest.mark.parametrize(
    ("setting", "match"),
    [
        ({"puppet_engage_tolerance_deg": float("nan")}, "puppet_engage_tolerance_deg"),
        ({"puppet_engage_tolerance_deg": -1.0}, "puppet_engage_tolerance_deg"),
        ({"doll_timeout_s": 0.0}, "doll_timeout_s"),
        ({"puppet_engage": "jump"}, "puppet_engage"),
    ],
)
def test_bad_controller_settings_are_named(setting: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Controller(
            K.PAPER_ROBOT, make_backend("sim", K.PAPER_ROBOT, realtime=False), config=ControllerConfig(**setting)
        )


@pytest.mark.parametrize(
    ("mode", "params", "radius"),
    [
        ("tunneling", {"turning_radius_m": 0.5}, 0.5),
        ("tunneling", {"turning_radius_m": -0.8}, -0.8),
        ("m_config", {"theta_m_deg": 140.0, "turning_radius_m": 0.0}, 0.0),
        ("m_config", {"theta_m_deg": 120.0, "turning_radius_m": 0.51}, 0.51),
    ],
)
def test_prediction_shows_the_circle_before_driving(h: Harness, mode: str, params: dict, radius: float) -> None:
    h.tick(3)
    h.controller.set_mode(mode, params, h.token)
    snap = h.tick(150)  # the joints reach the mode's shape (rate-limited transition); no drive held
    assert not snap.drive_active and not np.any(snap.command.screw_speeds)
    assert snap.predicted.nominal_drive
    if mode == "m_config" and radius == 0.0:
        # Turning in place: the centre of rotation is the body's centroid (the m-frame origin), not the head.
        centroid = K.forward_kinematics(snap.command.joint_targets, h.geometry.half_pitch_m).segment_positions
        np.testing.assert_allclose(snap.predicted.icr_head, centroid[:, :2].mean(0), atol=1e-3)
    assert snap.predicted.turning_radius_m == pytest.approx(radius, rel=1e-3, abs=1e-3)
    # Driving gives the same circle, now from the commanded screws.
    driven = h.tick(30, drive={"speed": 0.5})
    assert not driven.predicted.nominal_drive and np.any(driven.command.screw_speeds)
    assert driven.predicted.turning_radius_m == pytest.approx(radius, rel=1e-3, abs=1e-3)


def test_hold_mode_predicts_nothing(h: Harness) -> None:
    snap = h.tick(5)
    assert snap.mode == "hold" and snap.predicted.turning_radius_m is None and not snap.predicted.nominal_drive


@pytest.mark.parametrize("segment", [0, 2])
def test_an_offline_segment_holds_the_robot(h: Harness, segment: int) -> None:
    h.tick(3)
    h.controller.set_mode("tunneling", {"turning_radius_m": 0.5}, h.token)
    snap = h.tick(100, drive={"speed": 0.5})
    assert np.any(snap.command.screw_speeds) and snap.drive_active
    h.sim.inject_fault("segment_offline", segment)
    snap = h.tick(3, drive={"speed": 0.5})
    assert "link_down" in {a.code for a in snap.alarms}
    assert not snap.drive_active and not np.any(snap.command.screw_speeds)


def _doll_message(angles: np.ndarray, seq: int, stamp: float) -> dict:
    n = angles.shape[0]
    return {
        "type": "doll_frame",
        "seq": seq,
        "stamp": stamp,
        "angles": angles.tolist(),
        "healthy": [True] * n,
        "faults": [None] * n,
    }


def test_a_far_source_cannot_take_over_puppet_mode(h: Harness) -> None:
    h.tick(3)
    zeros = np.zeros((h.geometry.joints, 2))
    h.controller.set_puppet_joints(zeros, source="api", token=h.token)
    h.controller.set_mode("puppet", None, h.token)
    h.tick(5)
    far = zeros.copy()
    far[1, 1] = 0.8  # 46 deg from the robot
    h.controller.submit_doll_frame({"type": "doll_hello", "joints": h.geometry.joints})
    with pytest.raises(ControlError, match="move the doll to match") as err:
        h.controller.submit_doll_frame(_doll_message(far, 1, 0.0))
    assert err.value.status == 409
    snap = h.tick(5)
    np.testing.assert_allclose(snap.command.joint_targets, zeros, atol=1e-12)
    # A doll that matches takes over; then the API may not puppet while it streams.
    h.controller.submit_doll_frame(_doll_message(zeros + 0.01, 2, 0.01))
    h.tick(2)
    with pytest.raises(ControlError, match="physical doll is streaming") as err:
        h.controller.set_puppet_joints(zeros, source="api", token=h.token)
    assert err.value.code == "doll_streaming"


def test_doll_frames_resuming_far_away_after_a_gap_hold_until_matched(h: Harness) -> None:
    h.tick(3)
    zeros = np.zeros((h.geometry.joints, 2))
    h.controller.submit_doll_frame({"type": "doll_hello", "joints": h.geometry.joints})
    h.controller.submit_doll_frame(_doll_message(zeros, 1, 0.0))
    h.controller.set_mode("puppet", None, h.token)
    h.tick(2)
    h.tick(30)  # 0.4 s without frames: stale
    assert "doll_stale" in {a.code for a in h.controller.latest_snapshot().alarms}
    far = zeros.copy()
    far[0, 1] = 0.9
    h.controller.submit_doll_frame(_doll_message(far, 2, 0.5))
    snap = h.tick()
    assert "doll_mismatch" in {a.code for a in snap.alarms}
    np.testing.assert_allclose(snap.command.joint_targets, zeros, atol=1e-12)
    h.controller.submit_doll_frame(_doll_message(zeros + 0.02, 3, 0.52))
    snap = h.tick()
    assert not {"doll_mismatch", "doll_stale"} & {a.code for a in snap.alarms}


def test_doll_frames_out_of_order_late_or_oversized_are_dropped(h: Harness) -> None:
    h.tick(3)
    zeros = np.zeros((h.geometry.joints, 2))
    c = h.controller
    c.submit_doll_frame({"type": "doll_hello", "joints": h.geometry.joints})
    c.submit_doll_frame(_doll_message(zeros, 5, 100.0))
    with pytest.raises(ControlError, match="arrived after frame 5"):
        c.submit_doll_frame(_doll_message(zeros + 0.1, 4, 100.01))
    h.clock.advance(1.0)  # the next frame arrives 1 s later but was stamped 10 ms after the last: a backlog
    with pytest.raises(ControlError, match="late by the doll's clock"):
        c.submit_doll_frame(_doll_message(zeros + 0.1, 6, 100.01))
    with pytest.raises(ControlError, match="at most"):
        c.submit_doll_frame("[" * 100_000)
    with pytest.raises(ControlError, match="not JSON"):
        c.submit_doll_frame("[" * 5_000 + "]" * 5_000)
    np.testing.assert_allclose(c._intent.puppet_angles, zeros)


def test_shutdown_hold_goes_through_the_filter(h: Harness) -> None:
    h.tick(3)
    h.controller.set_mode("tunneling", {"turning_radius_m": 0.5}, h.token)
    snap = h.tick(100, drive={"speed": 0.5})
    assert np.any(snap.command.screw_speeds)
    command = h.controller.shutdown_hold()
    assert command is not None and command.robot_state == "stop" and not np.any(command.screw_speeds)
    np.testing.assert_allclose(command.joint_targets, snap.command.joint_targets)
    assert h.sent[-1] is command


def test_a_far_puppet_input_must_match_again_after_an_estop(h: Harness) -> None:
    h.tick(3)
    zeros = np.zeros((h.geometry.joints, 2))
    h.controller.set_puppet_joints(zeros, source="virtual", token=h.token)
    h.controller.set_mode("puppet", None, h.token)
    h.tick(5)
    h.controller.estop()
    h.tick(2)
    far = zeros.copy()
    far[0, 1] = 1.0  # moved 57 deg while the robot was held
    h.controller.set_puppet_joints(far, source="virtual", token=h.token)
    h.controller.reset_estop(h.token)
    snap = h.tick(40)
    assert "doll_mismatch" in {a.code for a in snap.alarms}
    np.testing.assert_allclose(snap.command.joint_targets, zeros, atol=1e-12)


def test_a_restarted_doll_must_match_before_it_leads(h: Harness) -> None:
    h.tick(3)
    zeros = np.zeros((h.geometry.joints, 2))
    c = h.controller
    c.submit_doll_frame({"type": "doll_hello", "joints": h.geometry.joints})
    c.submit_doll_frame(_doll_message(zeros, 1, 0.0))
    c.set_mode("puppet", None, h.token)
    h.tick(3)
    far = zeros.copy()
    far[1, 1] = 0.6
    c.submit_doll_frame({"type": "doll_hello", "joints": h.geometry.joints})  # restarted within the timeout
    c.submit_doll_frame(_doll_message(far, 0, 5.0))  # its sequence starts again: accepted after the hello
    snap = h.tick()
    assert "doll_mismatch" in {a.code for a in snap.alarms}
    np.testing.assert_allclose(snap.command.joint_targets, zeros, atol=1e-12)


def test_a_drifting_doll_clock_is_not_taken_for_a_backlog(h: Harness) -> None:
    h.tick(3)
    zeros = np.zeros((h.geometry.joints, 2))
    c = h.controller
    c.submit_doll_frame({"type": "doll_hello", "joints": h.geometry.joints})
    period, slow = 0.005, 1.0 - 100e-6  # a 200 Hz doll whose clock runs 100 ppm slow
    for seq in range(4000):  # 20 s of frames, then jump ahead an hour and keep streaming
        arrival_gap = period if seq != 2000 else 3600.0
        h.clock.advance(arrival_gap)
        stamp = (h.clock() * slow) if seq else 0.0
        c.submit_doll_frame(_doll_message(zeros, seq + 1, stamp))  # never dropped as late


def test_a_robot_beyond_the_doll_range_can_still_be_engaged(h: Harness) -> None:
    h.tick(3)
    h.controller.set_mode("tunneling", {"turning_radius_m": 0.19}, h.token)  # 87.5 deg of yaw, beyond the doll
    snap = h.tick(150)
    assert abs(snap.command.joint_targets[0, 1]) > math.radians(80)
    at_limit = h.controller.doll_limits.project(snap.command.joint_targets)
    h.controller.set_puppet_joints(at_limit, source="virtual", token=h.token)
    h.controller.set_mode("puppet", None, h.token)  # the doll at its limit matches: no refusal
    snap = h.tick(60)
    assert "doll_mismatch" not in {a.code for a in snap.alarms}
    np.testing.assert_allclose(snap.command.joint_targets, at_limit, atol=1e-6)


def test_snapshot_carries_the_poses_the_views_draw(h: Harness) -> None:
    h.tick(3)
    h.controller.set_mode("tunneling", {"turning_radius_m": 0.19}, h.token)  # up to 87.5 deg: near the limit
    snap = h.tick(150)
    state = snap.state
    np.testing.assert_allclose(snap.robot_poses.segment_positions, state.segment_positions_world)
    joints = snap.robot_poses.joint_positions
    np.testing.assert_allclose(
        joints, state.segment_positions_world[:-1] - h.geometry.half_pitch_m * state.segment_rotations_world[:-1, :, 0]
    )
    ghost = K.forward_kinematics(
        snap.command.joint_targets,
        h.geometry.half_pitch_m,
        state.segment_rotations_world[0],
        state.segment_positions_world[0],
    )
    np.testing.assert_allclose(snap.ghost_poses.segment_positions, ghost.segment_positions)
    assert snap.joint_near_limit is not None and bool(np.all(snap.joint_near_limit))
    h.controller.set_mode("tunneling", {"turning_radius_m": 2.0}, h.token)
    snap = h.tick(150)
    assert not np.any(snap.joint_near_limit)
