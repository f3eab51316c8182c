"""Typed records that cross the robot link: commands down, state up.

Units are SI and radians; arrays are numpy. Joint arrays follow :mod:`kinematics.conventions`:
``(n - 1, 2)`` with column 0 = pitch and column 1 = yaw; segment arrays are ``(n,)`` from the head.
Records are frozen dataclasses: a backend never mutates a command it was given, and a state snapshot it has
published never changes under a reader.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class RobotCommand:
    """One set-point for the whole robot, sent once per control tick.

    Attributes:
        joint_targets: ``(n - 1, 2)`` ``[pitch, yaw]`` target deflections, radians.
        compliant: ``(n - 1,)`` bool; ``True`` makes that U-joint back-drivable (its target is ignored and the
            joint follows the terrain), ``False`` holds it at its target.
        screw_speeds: ``(n,)`` signed shell angular velocity targets about each segment's ``+x``, rad/s.
        stamp: time of the command on the sender's monotonic clock, seconds.
        robot_state: the robot's run state, ``"start"`` (drive), ``"stop"`` (hold, motors powered) or ``"off"``.
    """

    joint_targets: np.ndarray
    compliant: np.ndarray
    screw_speeds: np.ndarray
    stamp: float = 0.0
    robot_state: str = "start"

    @classmethod
    def hold(cls, joint_targets: np.ndarray, stamp: float = 0.0) -> RobotCommand:
        """Hold the given joint angles with the screws stopped."""
        q = np.asarray(joint_targets, dtype=float)
        return cls(q.copy(), np.zeros(q.shape[0], dtype=bool), np.zeros(q.shape[0] + 1), stamp, "start")

    @property
    def segments(self) -> int:
        """Segment count ``n``."""
        return int(np.asarray(self.screw_speeds).shape[0])


@dataclass(frozen=True)
class ImuReading:
    """A BNO055-like IMU reading per segment, in the segment's body frame.

    Attributes:
        orientation_wxyz: ``(n, 4)`` unit quaternions ``q_world_segment`` (w, x, y, z).
        angular_velocity: ``(n, 3)`` rad/s.
        linear_acceleration: ``(n, 3)`` m/s^2, gravity included (what an accelerometer reads).
    """

    orientation_wxyz: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray


@dataclass(frozen=True)
class LinkHealth:
    """How the link to the robot is doing.

    Attributes:
        connected: the backend hears from every segment.
        round_trip_ms: latest command-to-feedback round trip, milliseconds (``None`` if not measured yet).
        data_age_s: age of the newest telemetry when the state was read, seconds.
        segments_online: ``(n,)`` bool, which segments answer.
        dropped_messages: messages lost since connect.
    """

    connected: bool
    round_trip_ms: float | None
    data_age_s: float
    segments_online: np.ndarray
    dropped_messages: int = 0


@dataclass(frozen=True)
class RobotState:
    """One telemetry snapshot of the whole robot.

    Attributes:
        stamp: time the telemetry was measured, seconds on the receiver's monotonic clock.
        joint_angles: ``(n - 1, 2)`` measured ``[pitch, yaw]``, radians.
        joint_velocities: ``(n - 1, 2)`` rad/s.
        screw_speeds: ``(n,)`` measured shell speeds, rad/s.
        imu: per-segment IMU readings.
        joint_currents_a: ``(n - 1, 2)`` U-joint motor currents, amperes.
        screw_currents_a: ``(n,)`` screw motor currents, amperes.
        temperatures_c: ``(n,)`` power-electronics temperature per segment, degrees Celsius.
        bus_voltage_v: supply voltage at the tail, volts.
        joint_faults: ``(n - 1,)`` ``None`` or a short text per joint ("stuck", "encoder dropout", ...).
        link: link health.
        segment_positions_world: ``(n, 3)`` world positions of the segment centres where the backend knows them
            (the simulator does), else ``None``.
        segment_rotations_world: ``(n, 3, 3)`` ``R_world_segment`` where known, else ``None``.
        compliant: ``(n - 1,)`` bool, which joints are back-drivable right now.
    """

    stamp: float
    joint_angles: np.ndarray
    joint_velocities: np.ndarray
    screw_speeds: np.ndarray
    imu: ImuReading
    joint_currents_a: np.ndarray
    screw_currents_a: np.ndarray
    temperatures_c: np.ndarray
    bus_voltage_v: float
    joint_faults: tuple[str | None, ...]
    link: LinkHealth
    segment_positions_world: np.ndarray | None = None
    segment_rotations_world: np.ndarray | None = None
    compliant: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def segments(self) -> int:
        """Segment count ``n``."""
        return int(self.screw_speeds.shape[0])

    @property
    def has_fault(self) -> bool:
        """Whether any joint reports a fault."""
        return any(f is not None for f in self.joint_faults)
