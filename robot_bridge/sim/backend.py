"""The simulator as a :class:`robot_bridge.RobotBridge`: ``SimBackend``, registered as ``"sim"``.

Two ways to run it:

* **Stepped** (tests, fitting, benchmarks): ``SimBackend(geometry, realtime=False)``, then ``send(...)`` and
  ``step(dt)`` as often as wanted. Deterministic: no sleeping, no wall clock, every random draw from one seeded
  :class:`numpy.random.Generator` (``config.seed`` or ``seed=``).
* **Real time** (the app): ``connect()`` starts a runner thread that calls ``step(1 / rate_hz)`` on monotonic
  deadlines (75 Hz by default, the robot's loop rate, Sec. IV-A), waiting on an event between ticks (never a busy
  loop) and re-synchronising instead of bursting when it falls behind.

Per step: the newest command that has crossed the emulated link is applied (faults override it), the body
(:mod:`robot_bridge.sim.model`) advances, the sensors (:mod:`robot_bridge.sim.sensors`) are read, and the state
is published unless the link loses the frame. Run states: ``"start"`` drives; ``"stop"`` holds the joints where
they are and stops the screws (motors powered); ``"off"`` unpowers everything: the screws coast down and the
joints go limp (compliant).

Clock: ``RobotState.stamp`` is the measurement time. Stepped, it is simulation time (0 at construction); in real
time it is the ``clock`` (``time.monotonic``) the runner follows.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from kinematics import PAPER_ROBOT, SnakeGeometry

from ..base import BridgeError, StateListener, register_backend
from ..types import ImuReading, LinkHealth, RobotCommand, RobotState
from .config import SimConfig, load_sim_config, sim_config_from_dict
from .link import LinkEmulator
from .model import BodyModel
from .sensors import SensorModel
from .terrain import TERRAINS, Terrain, get_terrain


@register_backend("sim")
class SimBackend:
    """Simulated ARCSnake behind the :class:`robot_bridge.RobotBridge` protocol.

    Args:
        geometry: the robot (any ``n >= 2``); the paper's prototype by default.
        config: a :class:`SimConfig`, a parsed ``[sim]`` table, or a TOML file path (its ``[sim]`` table).
        realtime: ``connect()`` starts the 75 Hz runner thread when true; stepped use when false.
        seed: overrides ``config.seed``.
        terrain: overrides ``config.terrain``.
        rate_hz: overrides ``config.rate_hz``.
        clock: monotonic clock of the real-time runner, seconds.
    """

    name = "sim"
    TERRAINS: tuple[str, ...] = TERRAINS

    def __init__(
        self,
        geometry: SnakeGeometry = PAPER_ROBOT,
        *,
        config: SimConfig | dict[str, Any] | str | Path | None = None,
        realtime: bool = True,
        seed: int | None = None,
        terrain: str | None = None,
        rate_hz: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if config is None:
            cfg = SimConfig()
        elif isinstance(config, SimConfig):
            cfg = config
        elif isinstance(config, dict):
            cfg = sim_config_from_dict(config)
        else:
            cfg = load_sim_config(config)
        changes: dict[str, Any] = {}
        if seed is not None:
            changes["seed"] = int(seed)
        if terrain is not None:
            changes["terrain"] = terrain
        if rate_hz is not None:
            changes["rate_hz"] = float(rate_hz)
        cfg = replace(cfg, **changes)
        cfg.validate()
        self.geometry = geometry
        self.config = cfg
        self.realtime = realtime
        self._clock = clock
        self._lock = threading.RLock()
        self._listeners: list[StateListener] = []
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._closed = False
        self._connected = False
        self._rng = np.random.default_rng(cfg.seed)
        self._time = 0.0
        self._epoch = 0.0
        self._body = BodyModel(geometry, cfg, get_terrain(cfg.terrain))
        self._sensors = SensorModel(geometry, cfg, self._rng)
        self._link = LinkEmulator(cfg.link, geometry.segments, self._rng)
        self._link.schedule(cfg.faults)
        self._reset_locked()

    # ------------------------------------------------------------------------------------------ protocol
    def connect(self) -> None:
        """Open the (emulated) link; in real-time mode start the runner thread. Idempotent."""
        with self._lock:
            if self._closed:
                raise BridgeError("the simulator was closed; make a new one")
            self._connected = True
            if not self.realtime or self._thread is not None:
                return
            self._epoch = self._clock() - self._time
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="sim-runner", daemon=True)
            self._thread.start()

    def send(self, command: RobotCommand) -> None:
        """Queue a command; it reaches the robot after the link's down-link delay (or is lost).

        Raises:
            BridgeError: closed, or the command's shapes do not match the geometry.
        """
        n = self.geometry.segments
        q = np.asarray(command.joint_targets, dtype=float)
        comp = np.asarray(command.compliant, dtype=bool)
        w = np.asarray(command.screw_speeds, dtype=float)
        if q.shape != (n - 1, 2) or comp.shape != (n - 1,) or w.shape != (n,):
            raise BridgeError(
                f"command shapes must be joint_targets ({n - 1}, 2), compliant ({n - 1},), screw_speeds ({n},); "
                f"got {q.shape}, {comp.shape}, {w.shape}"
            )
        if command.robot_state not in ("start", "stop", "off"):
            raise BridgeError(f"robot_state must be 'start', 'stop' or 'off', got {command.robot_state!r}")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(w))):
            raise BridgeError("command contains non-finite numbers")
        with self._lock:
            if self._closed:
                raise BridgeError("the simulator was closed")
            self._link.push_command(self._now_sim(), RobotCommand(q.copy(), comp.copy(), w.copy(),
                                                                   command.stamp, command.robot_state))

    def latest_state(self) -> RobotState | None:
        """The newest telemetry that crossed the link, with its age at the time of reading."""
        with self._lock:
            state = self._state
            if state is None:
                return None
            age = max(0.0, self._now_sim() + self._epoch - state.stamp) + self._up_delay_s
        return _with_data_age(state, age)

    def subscribe(self, listener: StateListener) -> Callable[[], None]:
        """Call ``listener(state)`` after every published step (from the stepping thread)."""
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def close(self) -> None:
        """Stop the runner thread (joined) and refuse further commands. Safe to call twice."""
        with self._lock:
            self._closed = True
            self._connected = False
            thread, self._thread = self._thread, None
        self._stop.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)

    # ------------------------------------------------------------------------------------------ sim extras
    @property
    def terrain(self) -> str:
        """Name of the current terrain preset."""
        return self._body.terrain.name

    @property
    def terrain_preset(self) -> Terrain:
        """The current terrain's parameters."""
        return self._body.terrain

    def set_terrain(self, name: str) -> None:
        """Switch the terrain preset (takes effect at the next step).

        Raises:
            BridgeError: unknown name (the message lists the presets).
        """
        try:
            preset = get_terrain(name)
        except ValueError as exc:
            raise BridgeError(str(exc)) from None
        with self._lock:
            self._body.terrain = preset

    def reset(self, joint_angles: np.ndarray | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Put the robot back at rest at ``pose`` (world x, y in m, heading rad) with ``joint_angles`` (straight).

        Clears injected faults (faults from the config are re-armed), the link queues and the thermal state.
        Simulation time keeps running so stamps never go backwards.
        """
        with self._lock:
            self._reset_locked(joint_angles, pose)

    def inject_fault(self, kind: str, index: int) -> None:
        """Start a fault now: ``"joint_stuck"``/``"encoder_dropout"`` (joint index) or ``"segment_offline"``."""
        with self._lock:
            try:
                self._link.inject(kind, index)
            except ValueError as exc:
                raise BridgeError(str(exc)) from None

    def clear_faults(self, kind: str | None = None) -> None:
        """Clear active and scheduled faults (all, or one kind)."""
        with self._lock:
            self._link.clear(kind)

    @property
    def time_s(self) -> float:
        """Simulation time, seconds."""
        return self._time

    @property
    def pose(self) -> np.ndarray:
        """True world ``(x, y, heading)`` of the head's ground projection, m and rad (copy)."""
        return self._body.pose.copy()

    def world_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """True ``(positions (n, 3), rotations (n, 3, 3))`` of the segments in the world frame."""
        with self._lock:
            return self._body.world_poses()

    @property
    def true_joint_angles(self) -> np.ndarray:
        """True ``(n - 1, 2)`` joint deflections, rad (copy)."""
        return self._body.q.copy()

    @property
    def contact(self) -> np.ndarray:
        """``(n,)`` bool, which segments touch the ground now."""
        return self._body.support.contact.copy()

    def step(self, dt: float | None = None) -> RobotState | None:
        """Advance the simulation by ``dt`` seconds (default ``1 / rate_hz``) and publish the new state.

        Returns:
            The state published by this step, or ``None`` if the link lost it.
        """
        dt = 1.0 / self.config.rate_hz if dt is None else float(dt)
        if not (dt > 0 and math.isfinite(dt)):
            raise BridgeError(f"dt must be a positive number of seconds, got {dt!r}")
        with self._lock:
            state = self._step_locked(dt)
            listeners = list(self._listeners) if state is not None else []
        for listener in listeners:
            listener(state)
        return state

    # ------------------------------------------------------------------------------------------ internals
    def _now_sim(self) -> float:
        if self.realtime and self._thread is not None:
            return self._clock() - self._epoch
        return self._time

    def _reset_locked(self, joint_angles: np.ndarray | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
                      ) -> None:
        n = self.geometry.segments
        self._body.reset(joint_angles, pose)
        self._sensors.reset()
        self._link.reset()
        self._link.schedule(self.config.faults)
        self._applied = RobotCommand.hold(self._body.q.copy())
        self._held_q = self._body.q.copy()
        self._last_good_q = self._body.q.copy()
        self._state: RobotState | None = None
        self._up_delay_s = 0.5e-3 * self._link.mean_round_trip_ms
        del n

    def _step_locked(self, dt: float) -> RobotState | None:
        body, link = self._body, self._link
        t_end = self._time + dt
        link.activate_due(t_end)
        faults = link.faults
        arrived = link.pop_arrived(t_end)
        if arrived is not None:
            assert isinstance(arrived, RobotCommand)
            prev = self._applied
            # an offline segment hears nothing: its screw and its U-joint keep the old command
            if faults.any_offline:
                seg = faults.offline
                jnt = seg[1:]
                q = np.where(jnt[:, None], prev.joint_targets, arrived.joint_targets)
                comp = np.where(jnt, prev.compliant, arrived.compliant)
                w = np.where(seg, prev.screw_speeds, arrived.screw_speeds)
                arrived = RobotCommand(q, comp, w, arrived.stamp, arrived.robot_state)
            self._applied = arrived
        cmd = self._applied
        # the command's arrays are private copies (send) that nothing writes to: used as they are
        targets, compliant, screws = cmd.joint_targets, cmd.compliant, cmd.screw_speeds
        if cmd.robot_state == "stop":
            targets = self._held_q
            compliant = np.zeros_like(compliant)
            screws = np.zeros_like(screws)
        elif cmd.robot_state == "off":
            compliant = np.ones_like(compliant)
            screws = np.zeros_like(screws)
        else:
            self._held_q = body.q  # body.step replaces body.q, never writes into it
        # faults override: an offline segment's screw stops and its joint holds; a joint without a valid
        # encoder holds where it is; a stuck joint cannot move at all
        if faults.any_offline or faults.any_dropout:
            hold = faults.offline[1:] | faults.dropout
            targets = np.where(hold[:, None], body.q, targets)
            compliant = compliant & ~hold
        if faults.any_offline:
            screws = np.where(faults.offline, 0.0, screws)
        stuck = faults.stuck if faults.any_stuck else None
        body.step(dt, targets, compliant, screws, stuck)
        self._time = t_end
        r = self._sensors.read(body, dt)
        stamp = self._epoch + t_end
        q_meas, qd_meas = r.joint_angles, r.joint_velocities
        if faults.any_dropout:
            q_meas = np.where(faults.dropout[:, None], self._last_good_q, q_meas)
            qd_meas = np.where(faults.dropout[:, None], 0.0, qd_meas)
        self._last_good_q = q_meas
        if faults.any_offline:
            off, off_j = faults.offline, faults.offline[1:]
            nan = np.nan
            q_meas = np.where(off_j[:, None], nan, q_meas)
            qd_meas = np.where(off_j[:, None], nan, qd_meas)
            r.joint_currents_a = np.where(off_j[:, None], nan, r.joint_currents_a)
            r.screw_speeds = np.where(off, nan, r.screw_speeds)
            r.screw_currents_a = np.where(off, nan, r.screw_currents_a)
            r.temperatures_c = np.where(off, nan, r.temperatures_c)
            r.orientation_wxyz = np.where(off[:, None], nan, r.orientation_wxyz)
            r.angular_velocity = np.where(off[:, None], nan, r.angular_velocity)
            r.linear_acceleration = np.where(off[:, None], nan, r.linear_acceleration)
        round_trip = link.sample_round_trip_ms()
        if link.lost():
            return None
        pos, rot = body.world_poses()
        # positional construction of the frozen records (same fields, a fraction of the keyword cost)
        state = RobotState(
            stamp,
            q_meas,
            qd_meas,
            r.screw_speeds,
            ImuReading(r.orientation_wxyz, r.angular_velocity, r.linear_acceleration),
            r.joint_currents_a,
            r.screw_currents_a,
            r.temperatures_c,
            r.bus_voltage_v,
            faults.texts,
            LinkHealth(not faults.any_offline and not self._closed, round_trip, self._up_delay_s, ~faults.offline,
                       link.dropped),
            pos,
            rot,
            compliant & ~faults.stuck if faults.any_stuck else compliant.copy(),
        )
        self._state = state
        return state

    def _run(self) -> None:
        period = 1.0 / self.config.rate_hz
        deadline = self._clock()
        while not self._stop.is_set():
            deadline += period
            try:
                self.step(period)
            except Exception:
                import logging

                logging.getLogger(__name__).exception("simulator step failed")
            delay = deadline - self._clock()
            if delay < -5.0 * period:  # fell far behind (debugger, suspended machine): resynchronise
                deadline = self._clock()
            elif delay > 0.0:
                self._stop.wait(delay)


def body_compliant(compliant: np.ndarray, stuck: np.ndarray) -> np.ndarray:
    """``(n - 1,)`` which joints are back-drivable right now (a stuck joint is not)."""
    return np.asarray(compliant, dtype=bool) & ~np.asarray(stuck, dtype=bool)


def _with_data_age(state: RobotState, age_s: float) -> RobotState:
    """``replace(state, link=replace(state.link, data_age_s=age_s))`` without ``dataclasses.replace``'s cost.

    Both records are frozen dataclasses without ``__post_init__``: a shallow copy of their fields is exactly what
    ``replace`` builds, at a tenth of the price (the app reads the state every tick).
    """
    link = object.__new__(LinkHealth)
    link.__dict__.update(state.link.__dict__)
    link.__dict__["data_age_s"] = age_s
    out = object.__new__(RobotState)
    out.__dict__.update(state.__dict__)
    out.__dict__["link"] = link
    return out
