"""The teleop controller: one control tick turns the latest operator intent into one safe command.

Inputs (API, view, physical doll) only *record intent*: each intent method checks the lease and its arguments,
raises :class:`ControlError` with a message for people and changes nothing on error, and otherwise swaps a few
fields under a lock (cheap, thread-safe). The tick (:meth:`Controller.tick`, 75 Hz by default on its own thread
with monotonic deadlines, or called directly by tests) then

1. reads the newest telemetry and checks it (stale over ``telemetry_timeout_s`` or a joint fault -> alarm, hold);
2. copies the intent and asks the current mode (:mod:`app.modes`) for joint and screw targets;
3. applies THE safety filter (:class:`app.safety.SafetyFilter`): NaN/inf, joint limits (and the doll's), joint
   rate limit, screw speed and acceleration limits, e-stop / alarm hold, hold-to-run;
4. sends the one command with ``bridge.send``;
5. predicts the motion from the command and from the measured state (:func:`kinematics.predict_motion`), fits a
   circle to the recent head trajectory when the backend knows the world pose, and publishes one
   :class:`app.snapshot.Snapshot` to every subscriber.

Safety rules in one place:

* **E-stop** (:meth:`Controller.estop`, no lease needed) latches: screws stop within the tick, joints hold their
  last command; mode changes do not clear it; only :meth:`Controller.reset_estop` does.
* **Hold-to-run**: in driving modes the screws turn only while the drive heartbeat (:meth:`Controller.set_drive`)
  is fresher than ``heartbeat_timeout_s``; after release or silence the screws slow at the stop deceleration. With
  the defaults (0.15 s heartbeat timeout, full speed to rest in 59 ms, one 13.3 ms tick) they are at rest within
  about 225 ms of the last heartbeat; :class:`ControllerConfig` refuses settings that cannot stop within 250 ms.
* **Mode changes** reset the drive (speed 0, released) and move the joints to the new mode's pose through the
  joint rate limit; screws stay stopped until the joints have arrived (``Snapshot.transition``).
* **Puppet engagement** from a doll far from the robot's pose is refused by default (``puppet_engage="refuse"``)
  with "move the doll to match" and the largest joint gap in degrees; ``"ramp"`` accepts and moves the robot to the
  doll at the joint rate limit with the screws stopped until it arrives.
* **Telemetry**: until the first state arrives nothing is sent (there is no pose to hold); stale telemetry or a
  joint fault raises an alarm, holds the joints, stops the screws and releases the drive (the operator must press
  drive again once the alarm clears).

Times are on the injected ``clock`` (seconds, monotonic): tests drive simulated time with it.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from kinematics import (
    MotionPrediction,
    SnakeGeometry,
    SnakePoses,
    forward_kinematics,
    planar_pose_to_rotation,
    predict_motion,
)
from kinematics.limits import JointLimitSet, doll_limit_set, robot_limit_set
from kinematics.planar import m_config_turning_radius
from robot_bridge import RobotBridge, RobotCommand, RobotState
from voodoo.doll import DollFrame
from voodoo.stream import HELLO_TYPE, MAX_MESSAGE_BYTES, DollStreamError, parse_doll_frame

from .fit import TrajectoryFitter
from .leases import ControlError, LeaseConflict, LeaseError, LeaseManager
from .modes import (
    DRIVE_PARAMS,
    DRIVING_MODES,
    MODE_PARAMS,
    PUPPET_SOURCES,
    DriveShape,
    PuppetSource,
    check_shape_for_mode,
    mode_targets,
    nominal_drive_screws,
    regime_for_mode,
    shape_with,
    validate_params,
)
from .safety import SafetyFilter, SafetyLimits
from .snapshot import MODES, NEAR_LIMIT_RAD, Alarm, HeadPose, Mode, Prediction, Snapshot

__all__ = [
    "KEEP",
    "ControlError",
    "Controller",
    "ControllerConfig",
    "LatestSnapshot",
    "LeaseConflict",
    "LeaseError",
]

log = logging.getLogger(__name__)

DOLL_CLOCK_DRIFT = 1e-3
"""How fast (s/s) the doll clock's baseline offset may rise: 1000 ppm, far above any crystal's drift, far below a
backlog building up (which the 250 ms lateness check is for)."""

Listener = Callable[[Snapshot], None]


class _Keep:
    """Sentinel: a drive parameter that was not given keeps its current value."""

    def __repr__(self) -> str:
        return "KEEP"


KEEP: Any = _Keep()
"""Default of the optional :meth:`Controller.set_drive` parameters: keep the current value."""


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of the controller (SI units, radians). Every field says why it exists.

    Attributes:
        rate_hz: control tick rate; the paper's segment boards loop at 75 Hz.
        joint_rate_rad_s: joint target rate limit (mode transitions, doll jumps), rad/s.
        screw_accel_rad_s2: screw speed-up limit, rad/s^2.
        screw_stop_decel_rad_s2: screw slow-down limit (hold-to-run release), rad/s^2; the e-stop is immediate.
        screw_speed_max_rad_s: screw speed limit, rad/s; ``None`` = the geometry's full speed.
        heartbeat_timeout_s: hold-to-run: the drive lapses this long after the last drive command.
        telemetry_timeout_s: telemetry older than this raises the stale-telemetry alarm and holds.
        doll_timeout_s: in puppet mode driven by the physical doll, a doll frame older than this (or a lost stream)
            raises the stale-doll alarm and holds (issue 6: 250 ms).
        lease_timeout_s: a lease lapses this long after its holder's last command.
        operator_secret: secret needed to obtain a lease (required when listening beyond loopback).
        puppet_engage: ``"refuse"`` (default) a puppet engagement from a far doll, or ``"ramp"`` to it.
        puppet_engage_tolerance_deg: largest doll-to-robot joint gap that engages without refusal, degrees.
        stop_within_s: the hold-to-run promise that the settings are checked against, seconds.
        fit_window_s: trajectory window of the circle fit, seconds.
    """

    rate_hz: float = 75.0
    joint_rate_rad_s: float = 1.5
    screw_accel_rad_s2: float = 20.0
    screw_stop_decel_rad_s2: float = 150.0
    screw_speed_max_rad_s: float | None = None
    heartbeat_timeout_s: float = 0.15
    telemetry_timeout_s: float = 0.25
    doll_timeout_s: float = 0.25
    lease_timeout_s: float = 5.0
    operator_secret: str | None = None
    puppet_engage: Literal["refuse", "ramp"] = "refuse"
    puppet_engage_tolerance_deg: float = 10.0
    stop_within_s: float = 0.25
    fit_window_s: float = 8.0

    def safety_limits(self, geometry: SnakeGeometry) -> SafetyLimits:
        """The filter's limits for ``geometry``."""
        w_max = geometry.max_screw_speed_rad_s if self.screw_speed_max_rad_s is None else self.screw_speed_max_rad_s
        return SafetyLimits(self.joint_rate_rad_s, w_max, self.screw_accel_rad_s2, self.screw_stop_decel_rad_s2)

    def validate(self, geometry: SnakeGeometry) -> None:
        """Raise ``ValueError`` naming the setting that is out of range or breaks the 250 ms stop promise."""
        for key in (
            "rate_hz",
            "heartbeat_timeout_s",
            "telemetry_timeout_s",
            "doll_timeout_s",
            "lease_timeout_s",
            "fit_window_s",
        ):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"controller.{key}: expected a positive number, got {value!r}")
        tol = self.puppet_engage_tolerance_deg
        if not (isinstance(tol, int | float) and math.isfinite(tol) and 0 <= tol <= 90):
            raise ValueError(f"controller.puppet_engage_tolerance_deg: expected 0..90 degrees, got {tol!r}")
        if self.puppet_engage not in ("refuse", "ramp"):
            raise ValueError(f"controller.puppet_engage: expected 'refuse' or 'ramp', got {self.puppet_engage!r}")
        limits = self.safety_limits(geometry)
        limits.validate()
        worst = self.heartbeat_timeout_s + limits.stop_time_s() + 1.0 / self.rate_hz
        if worst > self.stop_within_s + 1e-9:
            raise ValueError(
                f"controller: heartbeat_timeout_s {self.heartbeat_timeout_s} s + stop time "
                f"{limits.stop_time_s():.3f} s + one tick {1.0 / self.rate_hz:.4f} s = {worst:.3f} s exceeds the "
                f"{self.stop_within_s} s hold-to-run promise; shorten the timeout or raise screw_stop_decel_rad_s2"
            )


@dataclass
class _Intent:
    """The operator's latest intent (guarded by the controller's lock; replaced field by field)."""

    mode: Mode = "hold"
    shape: DriveShape = field(default_factory=DriveShape)
    speed: float = 0.0
    drive_stamp: float = -math.inf
    transition: bool = False
    estop: bool = False
    puppet_angles: np.ndarray | None = None
    puppet_mask: np.ndarray | None = None
    puppet_source: PuppetSource | None = None
    puppet_stamp: float = -math.inf
    doll_faults: tuple[str | None, ...] = ()
    doll_epoch: int = 0
    reinit: bool = False
    sim_ops: tuple[tuple[str, Any], ...] = ()
    mode_epoch: int = 0


class LatestSnapshot:
    """A latest-only mailbox for a thread that consumes snapshots: slow consumers skip old ones.

    Use ``unsubscribe = controller.subscribe(box.put)`` and ``box.get(timeout)`` in the consumer's thread.
    """

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._snapshot: Snapshot | None = None

    def put(self, snapshot: Snapshot) -> None:
        """Replace the held snapshot (never blocks for long: a lock and a notify)."""
        with self._cond:
            self._snapshot = snapshot
            self._cond.notify_all()

    def get(self, after_seq: int = -1, timeout: float | None = None) -> Snapshot | None:
        """The newest snapshot with ``seq > after_seq``, waiting up to ``timeout`` seconds; ``None`` on timeout."""
        with self._cond:
            self._cond.wait_for(lambda: self._snapshot is not None and self._snapshot.seq > after_seq, timeout)
            snap = self._snapshot
            return snap if snap is not None and snap.seq > after_seq else None


def _head_pose(state: RobotState | None) -> tuple[HeadPose | None, np.ndarray | None]:
    if state is None or state.segment_positions_world is None or state.segment_rotations_world is None:
        return None, None
    p = np.asarray(state.segment_positions_world, dtype=float)
    r = np.asarray(state.segment_rotations_world, dtype=float)[0]
    heading = math.atan2(r[1, 0], r[0, 0])
    return HeadPose(float(p[0, 0]), float(p[0, 1]), heading), p


def _to_world(pose: HeadPose | None, point: np.ndarray | None) -> np.ndarray | None:
    if pose is None or point is None:
        return None
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    return np.array([pose.x + c * point[0] - s * point[1], pose.y + s * point[0] + c * point[1]])


class Controller:
    """The teleop state machine, the one safety filter and the control tick.

    Args:
        geometry: the robot.
        bridge: the robot link (already connected, or connected by the caller before :meth:`start`).
        rate_hz: control tick rate, Hz (overrides ``config.rate_hz``).
        clock: monotonic clock in seconds; every timeout, lease and stamp uses it.
        config: the remaining settings.
        after_tick: optional hook called on the tick thread after each tick with ``dt`` seconds (the station's
            lock-step simulation uses it to step the simulator).
    """

    def __init__(
        self,
        geometry: SnakeGeometry,
        bridge: RobotBridge,
        *,
        rate_hz: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        config: ControllerConfig | None = None,
        after_tick: Callable[[float], None] | None = None,
    ) -> None:
        config = config or ControllerConfig()
        if rate_hz is not None:
            config = replace(config, rate_hz=float(rate_hz))
        config.validate(geometry)
        self.geometry = geometry
        self.bridge = bridge
        self.config = config
        self.rate_hz = config.rate_hz
        self.period_s = 1.0 / config.rate_hz
        self._clock = clock
        self._after_tick = after_tick
        self.robot_limits = robot_limit_set(geometry)
        self.doll_limits = doll_limit_set(geometry)
        self.safety = SafetyFilter(self.robot_limits, self.doll_limits, config.safety_limits(geometry))
        self.leases = LeaseManager(clock, timeout_s=config.lease_timeout_s, secret=config.operator_secret)
        self._lock = threading.Lock()
        self._intent = _Intent()
        self._listeners: list[Listener] = []
        self._listeners_lock = threading.Lock()
        self._latest: Snapshot | None = None
        self._seq = 0
        self._last_tick: float | None = None
        self._prev: RobotCommand | None = None
        self._last_state_stamp: float | None = None
        self._last_state_seen = -math.inf
        self._gait_time = 0.0
        self._gait_epoch = -1
        self._alarm_hold = False
        self._doll_seq: int | None = None
        self._doll_offset = math.inf  # min(arrival - doll stamp) since the stream's hello, seconds
        self._doll_arrival = -math.inf  # station time of the last doll message, seconds
        self._engaged: tuple[int, str | None, int] | None = None
        """(mode epoch, puppet source) whose input the puppet mode follows; ``None`` until it matched the robot."""
        self._fitter = TrajectoryFitter(window_s=config.fit_window_s)
        self._fit_reference: tuple[str, int] = ("head", 0)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.overruns = 0
        """Ticks that started more than one period late (the loop skips ahead instead of bursting)."""
        self.tick_stats: list[tuple[float, float, float]] = []
        """Filled only when ``record_timing`` is true: ``(wall start, intent read, sent)`` per tick, seconds."""
        self.record_timing = False
        self._is_sim = getattr(bridge, "name", "") == "sim"

    # ------------------------------------------------------------------------------------------ lifecycle
    def start(self, *, time_scale: float = 1.0) -> None:
        """Run the tick on its own thread at ``rate_hz * time_scale`` ticks per wall second.

        ``time_scale`` other than 1 is for the station's lock-step simulation only (its clock is simulated).
        """
        if self._thread is not None:
            return
        if not (math.isfinite(time_scale) and time_scale > 0):
            raise ValueError(f"time_scale must be a positive number, got {time_scale!r}")
        self._stop.clear()
        period = self.period_s / time_scale
        self._thread = threading.Thread(target=self._run, args=(period,), name="arcsnake-tick", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the tick thread (idempotent); the last command sent was safe and stays with the robot."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            if not self._thread.is_alive():  # a tick stuck past the timeout keeps `running` true
                self._thread = None

    def shutdown_hold(self) -> RobotCommand | None:
        """Send one last hold (screws 0, joints at the last command) through the safety filter, after :meth:`stop`.

        Returns:
            The command sent, or ``None`` when nothing was ever sent (there is no pose to hold).

        Raises:
            RuntimeError: the tick thread still runs (the hold would race a tick).
        """
        if self.running:
            raise RuntimeError("stop the control tick before the shutdown hold")
        prev = self._prev
        if prev is None:
            return None
        result = self.safety.apply(
            prev.joint_targets, np.zeros_like(prev.screw_speeds), prev, dt=0.0, stamp=self._clock(), hold=True
        )
        self.bridge.send(result.command)
        self._prev = result.command
        return result.command

    @property
    def running(self) -> bool:
        """Whether the tick thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def _run(self, period: float) -> None:
        deadline = time.monotonic()
        while not self._stop.is_set():
            try:
                self.tick()
            except Exception:  # a tick must never kill the loop; the next tick holds if the state is bad
                log.exception("control tick failed")
            deadline += period
            now = time.monotonic()
            if now - deadline > period:
                self.overruns += 1
                deadline = now + period  # skip missed ticks: never burst (a burst tick would have dt ~ 0)
            self._stop.wait(max(0.0, deadline - now))

    # ------------------------------------------------------------------------------------------ snapshots
    def subscribe(self, listener: Listener) -> Callable[[], None]:
        """Call ``listener(snapshot)`` on the tick thread after every tick; returns a function that unsubscribes.

        A listener must return at once (store the snapshot, signal a consumer): the tick does not wait for it, and
        an exception in it is logged and ignored. :class:`LatestSnapshot` is such a listener.
        """
        with self._listeners_lock:
            self._listeners = [*self._listeners, listener]

        def unsubscribe() -> None:
            with self._listeners_lock:
                self._listeners = [x for x in self._listeners if x is not listener]

        return unsubscribe

    def latest_snapshot(self) -> Snapshot | None:
        """The most recently published snapshot (``None`` before the first tick)."""
        return self._latest

    def now(self) -> float:
        """The controller's clock, seconds."""
        return self._clock()

    # ------------------------------------------------------------------------------------------ leases
    def acquire_lease(self, client_id: str, secret: str | None = None) -> str:
        """Take control; returns the token. Raises :class:`LeaseConflict` (409) or :class:`LeaseError` (403)."""
        return self.leases.acquire(client_id, secret)

    def release_lease(self, token: str | None) -> None:
        """Give control back; the drive is released with it. Raises :class:`LeaseError` for a wrong token."""
        self.leases.release(token)
        with self._lock:
            self._intent.speed = 0.0
            self._intent.drive_stamp = -math.inf

    def lease_holder(self) -> str | None:
        """Id of the client holding control, or ``None``."""
        return self.leases.holder()

    # ------------------------------------------------------------------------------------------ intents
    def set_mode(self, mode: str, params: dict[str, Any] | None = None, token: str | None = None) -> None:
        """Switch mode. Parameters not given take the mode's defaults; the drive starts released at speed 0.

        Args:
            mode: one of :data:`app.snapshot.MODES`.
            params: optional :data:`app.modes.MODE_PARAMS` (``turning_radius_m``, ``theta_m_deg``, ``steering``,
                ``gait``).
            token: the lease token.

        Raises:
            ControlError: no lease, unknown mode or parameter, a value out of range, or (puppet) the doll is far
                from the robot's pose and ``puppet_engage`` is ``"refuse"`` (409, "move the doll to match").
        """
        self.leases.check(token)
        if not isinstance(mode, str) or mode not in MODES:
            raise ControlError(f"mode: unknown mode {mode!r}; expected one of {list(MODES)}")
        values = validate_params(dict(params or {}), MODE_PARAMS)
        shape = shape_with(DriveShape(), values)
        check_shape_for_mode(mode, shape, self.geometry)  # type: ignore[arg-type]
        with self._lock:
            if mode == "puppet":
                self._check_puppet_engagement()
            it = self._intent
            it.mode = mode  # type: ignore[assignment]
            it.shape = shape
            it.speed = 0.0
            it.drive_stamp = -math.inf
            it.transition = mode != "hold"
            it.mode_epoch += 1
        self.leases.touch(token or "")

    def _check_puppet_engagement(self) -> None:
        """Refuse puppet mode when the doll is far from the robot (called with the lock held)."""
        it = self._intent
        if it.puppet_angles is None or self.config.puppet_engage == "ramp":
            return
        # The bridge is only touched by the tick's thread: use the telemetry of the latest snapshot.
        latest = self._latest
        state = latest.state if latest is not None else None
        if state is not None:
            robot = np.asarray(state.joint_angles, dtype=float)
        elif self._prev is not None:
            robot = self._prev.joint_targets
        else:
            return
        message = self._engagement_gap(it.puppet_angles, it.puppet_mask, robot, it.puppet_source)
        if message is not None:
            raise ControlError(message, status=409, code="doll_mismatch")

    def _engagement_gap(
        self, puppet: np.ndarray, mask: np.ndarray | None, robot: np.ndarray, source: PuppetSource | None
    ) -> str | None:
        """:func:`_engagement_gap` with this controller's doll limits (for doll input) and tolerance."""
        doll_limits = self.doll_limits if source in ("virtual", "doll") else None
        return _engagement_gap(puppet, mask, robot, doll_limits, self.config.puppet_engage_tolerance_deg)

    def _puppet_mismatch(self, intent: _Intent, commanded: np.ndarray) -> str | None:
        """Re-check engagement whenever the puppet input changes hands (tick thread only).

        ``set_mode`` refuses a far doll at engagement; this closes the other doors: the first input after
        engagement, a switch of input source mid-puppet (API -> doll, virtual -> doll), and doll frames resuming
        after a stale hold. Until the input matches the commanded pose within the tolerance, the robot holds with
        an alarm naming the largest gap (``puppet_engage="ramp"`` follows at the rate limit instead).

        Returns:
            The alarm message while the input is far from the robot, else ``None``.
        """
        key = (intent.mode_epoch, intent.puppet_source, intent.doll_epoch)
        if intent.puppet_angles is None or self.config.puppet_engage == "ramp" or self._engaged == key:
            return None
        message = self._engagement_gap(intent.puppet_angles, intent.puppet_mask, commanded, intent.puppet_source)
        if message is None:
            self._engaged = key
        return message

    def set_drive(
        self,
        speed: float,
        turning_radius_m: float | None = KEEP,
        theta_m_deg: float = KEEP,
        steering: float = KEEP,
        token: str | None = None,
    ) -> None:
        """Set the drive (and refresh the hold-to-run heartbeat). Parameters left at ``KEEP`` keep their value.

        Args:
            speed: screw speed fraction, -1..1.
            turning_radius_m: signed radius, metres (positive = left); ``None`` = straight.
            theta_m_deg: M-configuration angle, degrees, (90, 180].
            steering: -1..1.
            token: the lease token.

        Raises:
            ControlError: no lease, a value out of range, or the current mode does not drive (hold: 409).
        """
        self.leases.check(token)
        given = {"speed": speed, "turning_radius_m": turning_radius_m, "theta_m_deg": theta_m_deg, "steering": steering}
        values = validate_params({k: v for k, v in given.items() if v is not KEEP}, DRIVE_PARAMS)
        with self._lock:
            mode = self._intent.mode
            if mode not in DRIVING_MODES:
                raise ControlError(
                    f"mode {mode!r} does not drive; switch to one of {sorted(DRIVING_MODES)} with PUT /mode first",
                    status=409,
                    code="not_driving",
                )
            shape = shape_with(self._intent.shape, values)
            check_shape_for_mode(mode, shape, self.geometry)
            self._intent.shape = shape
            self._intent.speed = float(values["speed"])
            self._intent.drive_stamp = self._clock()
        self.leases.touch(token or "")

    def release_drive(self, token: str | None = None) -> None:
        """Let go of the drive control: the screws slow to a stop. Raises :class:`LeaseError` without a lease."""
        self.leases.check(token)
        with self._lock:
            self._intent.speed = 0.0
            self._intent.drive_stamp = -math.inf
        self.leases.touch(token or "")

    def set_puppet_joints(
        self,
        angles: Any,
        mask: Any = None,
        source: PuppetSource = "api",
        token: str | None = None,
    ) -> None:
        """Record puppet joint angles; they drive the joints 1:1 while the mode is ``puppet``.

        Args:
            angles: ``(n - 1, 2)`` ``[pitch, yaw]`` deflections, radians. ``"api"`` input must lie inside the
                robot's limits (else 422); doll input (``"virtual"``, ``"doll"``) is projected into the doll's.
            mask: ``(n - 1,)`` bools, which joints are meant (the others keep their command), or ``None``.
            source: ``"virtual"`` (the browser's doll), ``"api"`` or ``"doll"``.
            token: the lease token.

        Raises:
            ControlError: no lease, wrong shape, non-finite or out-of-range angles, or an unknown source.
        """
        self.leases.check(token)
        q, m = self._validate_puppet(angles, mask, source)
        self._store_puppet(q, m, source)
        self.leases.touch(token or "")

    def _validate_puppet(self, angles: Any, mask: Any, source: Any) -> tuple[np.ndarray, np.ndarray | None]:
        if source not in PUPPET_SOURCES:
            raise ControlError(f"source: expected one of {list(PUPPET_SOURCES)}, got {source!r}")
        n_j = self.geometry.joints
        try:
            q = np.array(angles, dtype=float)
        except (TypeError, ValueError):
            raise ControlError(f"angles: expected {n_j} [pitch, yaw] pairs of numbers (radians)") from None
        if q.shape != (n_j, 2):
            raise ControlError(
                f"angles: expected {n_j} [pitch, yaw] pairs (shape ({n_j}, 2)) for {self.geometry.segments} "
                f"segments, got shape {q.shape}"
            )
        if not np.isfinite(q).all():
            raise ControlError("angles: every angle must be a finite number of radians")
        m = None
        if mask is not None:
            m = np.asarray(mask)
            if m.shape != (n_j,) or m.dtype != bool:
                raise ControlError(f"mask: expected {n_j} booleans (one per joint), got {mask!r}")
        if source == "api":
            inside = self.robot_limits.contains(q)
            if m is not None:
                inside = inside | ~m
            if not inside.all():
                k = int(np.argmin(inside))
                rng = self.geometry.robot_limits
                raise ControlError(
                    f"angles: joint {k} [pitch, yaw] = [{q[k, 0]:.3f}, {q[k, 1]:.3f}] rad is outside the robot's "
                    f"{rng.shape} limits pitch [{rng.pitch_min_rad:.3f}, {rng.pitch_max_rad:.3f}], yaw "
                    f"[{rng.yaw_min_rad:.3f}, {rng.yaw_max_rad:.3f}] rad"
                )
        return q, m

    def _store_puppet(
        self, q: np.ndarray, mask: np.ndarray | None, source: PuppetSource, faults: tuple[str | None, ...] = ()
    ) -> None:
        q.setflags(write=False)
        with self._lock:
            it = self._intent
            now = self._clock()
            if it.mode == "puppet" and source != it.puppet_source:
                if (
                    it.puppet_source == "doll"
                    and source != "doll"
                    and now - it.puppet_stamp <= self.config.doll_timeout_s
                ):
                    raise ControlError(
                        "the physical doll is streaming and drives puppet mode; stop its stream (or leave puppet "
                        "mode) to puppet from here",
                        status=409,
                        code="doll_streaming",
                    )
                if self._prev is not None and self.config.puppet_engage == "refuse":
                    message = self._engagement_gap(q, mask, self._prev.joint_targets, source)
                    if message is not None:
                        raise ControlError(message, status=409, code="doll_mismatch")
            self._intent.puppet_angles = q
            self._intent.puppet_mask = mask
            self._intent.puppet_source = source
            self._intent.puppet_stamp = now
            self._intent.doll_faults = faults

    def submit_doll_frame(self, frame: Any) -> np.ndarray | None:
        """Take one frame of the physical doll's stream (see :mod:`voodoo.stream`) as puppet input.

        No lease is needed: the doll is the operator's own device (the API guards its WebSocket).

        Args:
            frame: a frame as :func:`voodoo.stream.parse_doll_frame` accepts it (JSON text, bytes or a dict).

        Returns:
            ``(n - 1, 2)`` the doll's joint angles, radians, as recorded; ``None`` for the stream's hello.

        A frame that arrives out of order (its ``seq`` not above the last one since the hello), or late by the
        doll's own clock (more than ``doll_timeout_s`` behind the best arrival seen since the hello: a TCP backlog),
        is dropped with an error; the robot then holds through the stale-doll alarm if no fresh frame follows.

        Raises:
            ControlError: the frame is malformed, does not fit this robot, is out of order or late.
        """
        arrival = self._clock()
        parsed = _parse_doll_frame(frame, self.geometry)
        with self._lock:
            if parsed is None:  # hello: a new stream starts its own sequence and clock, and must engage anew
                self._doll_seq, self._doll_offset, self._doll_arrival = None, math.inf, arrival
                self._intent.doll_epoch += 1
                return None
            if parsed.seq is not None:
                if self._doll_seq is not None and parsed.seq <= self._doll_seq:
                    raise ControlError(
                        f"doll frame {parsed.seq} arrived after frame {self._doll_seq}: dropped",
                        code="doll_out_of_order",
                    )
                self._doll_seq = parsed.seq
            offset = arrival - float(parsed.stamp)  # doll clock -> station clock, plus the link's delay
            # The best (smallest) offset seen is the baseline; it may creep up by DOLL_CLOCK_DRIFT so that two
            # clocks drifting apart (no NTP on the doll) never make every frame look late.
            creep = DOLL_CLOCK_DRIFT * max(arrival - self._doll_arrival, 0.0)
            self._doll_offset = min(self._doll_offset + creep, offset)
            self._doll_arrival = arrival
            late = offset - self._doll_offset
            if late > self.config.doll_timeout_s:
                raise ControlError(
                    f"doll frame {parsed.seq} is {late * 1000:.0f} ms late by the doll's clock: dropped",
                    code="doll_late",
                )
        texts = parsed.faults or (None,) * len(parsed.healthy)
        faults = tuple((f or "fault") if not ok else None for ok, f in zip(parsed.healthy, texts, strict=True))
        q, m = self._validate_puppet(parsed.angles, np.asarray(parsed.healthy, dtype=bool), "doll")
        self._store_puppet(q, m, "doll", faults)
        return q

    def estop(self) -> None:
        """Latch the e-stop: screws stop within the next tick, joints hold. No lease needed; idempotent."""
        with self._lock:
            self._intent.estop = True
            self._intent.speed = 0.0
            self._intent.drive_stamp = -math.inf

    def reset_estop(self, token: str | None = None) -> None:
        """Clear a latched e-stop (the drive stays released). Raises :class:`LeaseError` without a lease."""
        self.leases.check(token)
        with self._lock:
            self._intent.estop = False
            self._intent.speed = 0.0
            self._intent.drive_stamp = -math.inf
        self.leases.touch(token or "")

    def sim_reset(self, token: str | None = None) -> None:
        """Simulator only: put the robot back at the start (done by the next tick; the mode becomes ``hold``)."""
        self.leases.check(token)
        self._require_sim()
        with self._lock:
            self._intent.sim_ops = (*self._intent.sim_ops, ("reset", None))
        self.leases.touch(token or "")

    def set_terrain(self, name: str, token: str | None = None) -> None:
        """Simulator only: change the terrain (applied by the next tick).

        Raises:
            ControlError: no lease, not the simulator (409), or an unknown terrain (the message lists them).
        """
        self.leases.check(token)
        self._require_sim()
        names = tuple(getattr(self.bridge, "TERRAINS", ()))
        if not isinstance(name, str) or name not in names:
            raise ControlError(f"name: unknown terrain {name!r}; expected one of {list(names)}")
        with self._lock:
            self._intent.sim_ops = (*self._intent.sim_ops, ("terrain", name))
        self.leases.touch(token or "")

    def terrains(self) -> tuple[str, ...]:
        """Terrain names of the simulator (empty for other backends)."""
        return tuple(getattr(self.bridge, "TERRAINS", ())) if self._is_sim else ()

    def _require_sim(self) -> None:
        if not self._is_sim:
            raise ControlError(
                f"only the simulator can do this; the robot backend is {self.bridge.name!r}",
                status=409,
                code="not_sim",
            )

    # ------------------------------------------------------------------------------------------ the tick
    def tick(self) -> Snapshot:
        """One control tick: read intent and telemetry, filter, send once, predict, publish. Returns the snapshot."""
        wall0 = time.perf_counter() if self.record_timing else 0.0
        now = self._clock()
        dt = self.period_s if self._last_tick is None else min(max(now - self._last_tick, 0.0), 2.0 * self.period_s)
        self._last_tick = now
        cfg = self.config

        with self._lock:
            it = self._intent
            ops, it.sim_ops = it.sim_ops, ()
            if ops and any(op == "reset" for op, _ in ops):
                it.mode, it.shape, it.speed, it.drive_stamp, it.transition = "hold", DriveShape(), 0.0, -math.inf, False
                it.mode_epoch += 1
            intent = replace(it)
        wall_intent = time.perf_counter() if self.record_timing else 0.0
        for op, arg in ops:
            if op == "reset":
                self.bridge.reset()  # type: ignore[attr-defined]
                self._prev = None
                self._fitter.clear()
            elif op == "terrain":
                self.bridge.set_terrain(arg)  # type: ignore[attr-defined]

        state = self.bridge.latest_state()
        alarms: list[Alarm] = []
        if state is not None and state.stamp != self._last_state_stamp:
            self._last_state_stamp = state.stamp
            self._last_state_seen = now
        telemetry_age = None if state is None else now - self._last_state_seen
        alarm_hold = False
        if state is None:
            alarms.append(Alarm("no_telemetry", "no telemetry from the robot yet: holding", "error"))
            alarm_hold = True
        else:
            if telemetry_age is not None and telemetry_age > cfg.telemetry_timeout_s:
                alarms.append(
                    Alarm(
                        "stale_telemetry",
                        f"robot telemetry is {telemetry_age * 1000:.0f} ms old (limit "
                        f"{cfg.telemetry_timeout_s * 1000:.0f} ms): holding",
                        "error",
                    )
                )
                alarm_hold = True
            if state.has_fault:
                faults = ", ".join(f"joint {k}: {f}" for k, f in enumerate(state.joint_faults) if f is not None)
                alarms.append(Alarm("joint_fault", f"joint fault ({faults}): holding", "error"))
                alarm_hold = True
            offline = [i for i, ok in enumerate(np.asarray(state.link.segments_online, dtype=bool)) if not ok]
            if not state.link.connected or offline:
                where = f" (segments offline: {', '.join(map(str, offline))})" if offline else ""
                alarms.append(Alarm("link_down", f"the robot link reports a disconnect{where}: holding", "error"))
                alarm_hold = True
        if intent.mode == "puppet" and intent.puppet_source == "doll":
            # The physical doll drives the joints 1:1: a silent stream or a joint it cannot read holds the robot.
            doll_age = now - intent.puppet_stamp
            if doll_age > cfg.doll_timeout_s:
                self._engaged = None  # frames resuming after a gap must match the robot again
                alarms.append(
                    Alarm(
                        "doll_stale",
                        f"no doll frame for {doll_age * 1000:.0f} ms (limit {cfg.doll_timeout_s * 1000:.0f} ms): "
                        "holding; check the doll's stream",
                        "error",
                    )
                )
                alarm_hold = True
            bad = [f"joint {k}: {f}" for k, f in enumerate(intent.doll_faults) if f is not None]
            if bad:
                alarms.append(Alarm("doll_fault", f"doll sensor fault ({', '.join(bad)}): holding", "error"))
                alarm_hold = True
        if self._prev is None and state is not None:
            q0 = self.robot_limits.project(np.asarray(state.joint_angles, dtype=float))
            self._prev = RobotCommand(q0, np.zeros(q0.shape[0], dtype=bool), np.zeros(q0.shape[0] + 1), now, "start")
        if intent.mode == "puppet" and self._prev is not None and not alarm_hold and not intent.estop:
            mismatch = self._puppet_mismatch(intent, self._prev.joint_targets)
            if mismatch is not None:
                alarms.append(Alarm("doll_mismatch", mismatch, "error"))
                alarm_hold = True
        if alarm_hold and not self._alarm_hold:
            # An alarm releases the drive: the operator presses again once it clears.
            with self._lock:
                self._intent.speed = 0.0
                self._intent.drive_stamp = -math.inf
            intent.speed, intent.drive_stamp = 0.0, -math.inf
        self._alarm_hold = alarm_hold
        if intent.estop:
            alarms.append(Alarm("estop", "e-stop latched: screws stopped, joints holding; reset to continue", "error"))
        if intent.estop or alarm_hold:
            # Whatever the puppet input did while the robot held, it must match the robot again before it leads.
            self._engaged = None

        heartbeat = (now - intent.drive_stamp) <= cfg.heartbeat_timeout_s
        hold = intent.estop or alarm_hold
        speed = intent.speed if (heartbeat and intent.mode in DRIVING_MODES and not hold) else 0.0
        if intent.mode == "gait" and not hold:
            if self._gait_epoch != intent.mode_epoch:
                self._gait_epoch, self._gait_time = intent.mode_epoch, 0.0
            if not intent.transition:
                self._gait_time += speed * dt

        sent = False
        transition = intent.transition
        if self._prev is None:
            n_j = self.geometry.joints
            command = RobotCommand.hold(np.zeros((n_j, 2)), now)
        else:
            prev = self._prev
            targets = mode_targets(
                intent.mode,
                intent.shape,
                speed,
                self.geometry,
                prev.joint_targets,
                gait_time_s=self._gait_time,
                puppet_angles=intent.puppet_angles,
                puppet_mask=intent.puppet_mask,
                puppet_from_doll=intent.puppet_source in ("virtual", "doll"),
            )
            measured = None if state is None else state.joint_angles
            result = self.safety.apply(
                targets.joint_targets,
                targets.screw_speeds,
                prev,
                dt=dt,
                stamp=now,
                compliant=targets.compliant,
                doll_rows=targets.doll_rows,
                measured_joints=measured,
                screws_enabled=(speed != 0.0) and not transition,
                hold=hold,
            )
            command = result.command
            if result.rejected_non_finite:
                alarms.append(Alarm("non_finite_target", "a non-finite target was rejected", "warning"))
            if transition and not hold and not result.rate_limited:
                transition = False
                with self._lock:
                    if self._intent.mode_epoch == intent.mode_epoch:
                        self._intent.transition = False
            self.bridge.send(command)
            sent = True
            self._prev = command
        wall_sent = time.perf_counter() if self.record_timing else 0.0

        drive_active = heartbeat and intent.mode in DRIVING_MODES and not hold and not transition
        snapshot = self._make_snapshot(now, intent, state, command, alarms, transition, telemetry_age, drive_active)
        if not sent:
            snapshot = replace(snapshot, command_sent=False)
        self._latest = snapshot
        for listener in self._listeners:
            try:
                listener(snapshot)
            except Exception:
                log.exception("snapshot listener failed")
        if self.record_timing:
            self.tick_stats.append((wall0, wall_intent, wall_sent))
        if self._after_tick is not None:
            self._after_tick(dt)
        return snapshot

    def _poses(
        self, state: RobotState | None, head_pose: HeadPose | None, command: RobotCommand
    ) -> tuple[SnakePoses, SnakePoses, np.ndarray | None]:
        """World poses of the measured robot and of the commanded ghost, and the near-limit flags (for the views).

        Views draw these and compute no kinematics of their own.
        """
        l = self.geometry.half_pitch_m
        if (
            state is not None
            and state.segment_positions_world is not None
            and state.segment_rotations_world is not None
        ):
            p = np.asarray(state.segment_positions_world, dtype=float)
            r = np.asarray(state.segment_rotations_world, dtype=float)
            robot = SnakePoses(p, r, p[:-1] - l * r[:-1, :, 0], r[1:])
        else:
            q = command.joint_targets if state is None else np.asarray(state.joint_angles, dtype=float)
            q = np.where(np.isfinite(q), q, command.joint_targets)  # a joint that reads nothing is drawn as told
            x, y, heading = (head_pose.x, head_pose.y, head_pose.heading) if head_pose else (0.0, 0.0, 0.0)
            base = np.array([x, y, self.geometry.blade_tip_radius_m])
            robot = forward_kinematics(q, l, planar_pose_to_rotation(heading), base)
        ghost = forward_kinematics(command.joint_targets, l, robot.segment_rotations[0], robot.segment_positions[0])
        near = None
        if state is not None:
            q = np.asarray(state.joint_angles, dtype=float)
            known = np.isfinite(q).all(axis=-1)  # an offline segment or a dropped encoder reads NaN
            q = np.where(known[:, None], q, 0.0)
            near = (self.robot_limits.distance_to_boundary(q) < NEAR_LIMIT_RAD) | (
                JointLimitSet.distance_to_singularity(q) < NEAR_LIMIT_RAD
            )
            near = near | ~known  # unknown is flagged too
        return robot, ghost, near

    def _make_snapshot(
        self,
        now: float,
        intent: _Intent,
        state: RobotState | None,
        command: RobotCommand,
        alarms: list[Alarm],
        transition: bool,
        telemetry_age: float | None,
        drive_active: bool,
    ) -> Snapshot:
        regime = regime_for_mode(intent.mode)
        head_pose, positions = _head_pose(state)
        screws = command.screw_speeds
        nominal = False
        if not screws.any():
            pattern = nominal_drive_screws(intent.mode, intent.shape, self.geometry)
            if pattern is not None and pattern.any():
                screws, nominal = pattern, True
        pred = predict_motion(self.geometry, command.joint_targets, screws, regime)
        predicted = Prediction(
            pred.twist,
            _radius_for_mode(intent.mode, pred),
            pred.icr,
            _to_world(head_pose, pred.icr),
            pred.segment_velocities,
            nominal_drive=nominal,
        )
        measured = None
        if state is not None:
            meas = predict_motion(self.geometry, state.joint_angles, state.screw_speeds, regime)
            measured = Prediction(
                meas.twist,
                _radius_for_mode(intent.mode, meas),
                meas.icr,
                _to_world(head_pose, meas.icr),
                meas.segment_velocities,
            )
        fitted = None
        fitted_center = None
        if head_pose is not None and positions is not None:
            # The fitted circle follows the point the mode's radius is about: the centroid in m_config.
            reference = ("m_config", intent.mode_epoch) if intent.mode == "m_config" else ("head", 0)
            if reference != self._fit_reference:
                self._fitter.clear()
                self._fit_reference = reference
            if intent.mode == "m_config":
                cx, cy = (float(v) for v in positions[:, :2].mean(axis=0))
            else:
                cx, cy = head_pose.x, head_pose.y
            self._fitter.add(now, cx, cy)
            fit = self._fitter.fit(now)
            if fit is not None:
                fitted, fitted_center = fit.radius_m, np.array(fit.center)
        robot_poses, ghost_poses, near = self._poses(state, head_pose, command)
        params: dict[str, float | str | None] = {"speed": intent.speed, **intent.shape.as_params()}
        self._seq += 1
        return Snapshot(
            seq=self._seq,
            stamp=now,
            mode=intent.mode,
            mode_params=params,
            estop=intent.estop,
            drive_active=drive_active,
            state=state,
            command=command,
            predicted=predicted,
            measured=measured,
            fitted_radius_m=fitted,
            head_pose=head_pose,
            doll_angles=intent.puppet_angles,
            alarms=tuple(alarms),
            backend=getattr(self.bridge, "name", "?"),
            terrain=getattr(self.bridge, "terrain", None) if self._is_sim else None,
            lease_holder=self.leases.holder(),
            transition=transition,
            fitted_center_world=fitted_center,
            telemetry_age_s=telemetry_age,
            segment_positions_world=positions,
            rate_hz=self.rate_hz,
            doll_source=intent.puppet_source,
            doll_age_s=now - intent.puppet_stamp if math.isfinite(intent.puppet_stamp) else None,
            robot_poses=robot_poses,
            ghost_poses=ghost_poses,
            joint_near_limit=near,
            heartbeat_stamp=intent.drive_stamp if math.isfinite(intent.drive_stamp) else None,
        )


def _radius_for_mode(mode: Mode, prediction: MotionPrediction) -> float | None:
    """The turning radius as the mode's operator sets it: about the centroid in ``m_config``, else the head's."""
    if mode != "m_config" or prediction.icr is None:
        return prediction.turning_radius_m
    return m_config_turning_radius(prediction.icr, prediction.segment_positions)


def _engagement_gap(
    puppet: np.ndarray,
    mask: np.ndarray | None,
    robot: np.ndarray,
    doll_limits: JointLimitSet | None,
    tolerance_deg: float,
) -> str | None:
    """ "Move the doll to match" message when the puppet input is far from the robot's pose, else ``None``.

    Args:
        puppet: ``(n - 1, 2)`` puppet input, radians (projected into ``doll_limits`` when given, as the filter will).
        mask: ``(n - 1,)`` rows the input means, or ``None`` for all.
        robot: ``(n - 1, 2)`` the robot's pose (measured or commanded), radians.
        doll_limits: the doll's limit set for doll input, ``None`` for API input.
        tolerance_deg: the largest gap that engages, degrees.
    """
    target = np.asarray(puppet, dtype=float)
    reference = np.asarray(robot, dtype=float)
    if doll_limits is not None:
        # A doll can only come as close as its own limits allow: a robot beyond them (a tight tunneling turn, a
        # steep M) is matched by the doll at its limit, and engaging then moves the robot there at the rate limit.
        target = doll_limits.project(target)
        reference = doll_limits.project(np.where(np.isfinite(reference), reference, 0.0))
        reference = np.where(np.isfinite(np.asarray(robot, dtype=float)), reference, np.nan)
    gap = np.abs(target - reference)
    gap = np.where(np.isfinite(gap), gap, np.inf)  # a NaN pose never counts as matching
    if mask is not None:
        gap[~np.asarray(mask, dtype=bool)] = 0.0
    k, axis = np.unravel_index(int(np.argmax(gap)), gap.shape)
    gap_deg = math.degrees(float(gap[k, axis]))
    if gap_deg <= tolerance_deg:
        return None
    return (
        f"move the doll to match the robot before engaging puppet mode: the largest joint gap is "
        f"{gap_deg:.1f} deg at joint {int(k)} {'pitch' if axis == 0 else 'yaw'} (at most {tolerance_deg:g} deg)"
    )


def _parse_doll_frame(frame: Any, geometry: SnakeGeometry) -> DollFrame | None:
    """Parse one message of the doll stream with :func:`voodoo.stream.parse_doll_frame`.

    Returns:
        The frame (an unhealthy joint keeps its command, and its fault text holds the robot with an alarm), or
        ``None`` for a ``doll_hello`` whose joint count matches.

    Raises:
        ControlError: a malformed message, or one for another joint count.
    """
    data = frame
    if isinstance(frame, bytes | bytearray | str):
        if len(frame) > MAX_MESSAGE_BYTES:  # before parsing: a huge or deeply nested message costs nothing
            raise ControlError(f"bad doll message: {len(frame)} bytes; at most {MAX_MESSAGE_BYTES} expected")
        try:
            data = json.loads(frame, parse_constant=_reject_json_constant)
        except (ValueError, UnicodeDecodeError, RecursionError) as exc:
            raise ControlError(f"bad doll message: not JSON ({type(exc).__name__}: {exc})") from None
    if isinstance(data, dict) and data.get("type") == HELLO_TYPE:
        joints = data.get("joints")
        if joints != geometry.joints:
            raise ControlError(
                f"bad doll hello: joints: this robot has {geometry.joints} joints, the doll says {joints!r}"
            )
        return None
    try:
        return parse_doll_frame(data, geometry.joints)
    except DollStreamError as exc:
        raise ControlError(f"bad doll frame: {exc}") from None


def _reject_json_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number JSON allows")
