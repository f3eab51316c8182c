"""The one state snapshot the control tick publishes to every view and API stream.

Views draw it and never compute kinematics of their own: everything they show (poses of the robot and of the
commanded ghost, the predicted turning circle, alarms) is in here. Arrays are numpy; units SI and radians.
Frames are those of :mod:`kinematics.conventions`; "world" has ``z`` up and the ground at ``z = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from kinematics import SnakePoses
from robot_bridge import RobotCommand, RobotState

Mode = Literal["hold", "puppet", "tunneling", "m_config", "compliant", "gait"]
NEAR_LIMIT_RAD = np.radians(8.0)
"""A measured joint this close (radians) to a limit or the singularity is flagged in the snapshot."""
MODES: tuple[Mode, ...] = ("hold", "puppet", "tunneling", "m_config", "compliant", "gait")
Severity = Literal["info", "warning", "error"]


@dataclass(frozen=True)
class Alarm:
    """Something the operator must know. ``code`` is stable for programs; ``message`` is for people."""

    code: str
    message: str
    severity: Severity = "warning"


@dataclass(frozen=True)
class Prediction:
    """Where the robot goes, from :func:`kinematics.predict_motion`.

    Attributes:
        twist: ``(3,)`` planar body twist of the head ``(forward m/s, left m/s, yaw rate rad/s)`` in the head frame.
        turning_radius_m: signed turning radius, ``None`` when straight or still. Measured from the head centre
            (positive = centre of rotation on the head's left) except in ``m_config``, where it is the paper's
            ``R``: from the body's centroid along the line of centres, positive towards the head's end (the
            radius the operator sets; 0 turns in place). ``fitted_radius_m`` follows the same point.
        icr_head: ``(2,)`` instantaneous centre of rotation in the head frame (x forward, y left), or ``None``.
        icr_world: ``(2,)`` the same centre in the world frame where the head's world pose is known, else ``None``.
        segment_velocities: ``(n, 2)`` planar velocity of each segment centre in the head frame, m/s.
        nominal_drive: the screws are stopped, so this is where the robot *would* go at full forward drive with
            the mode's screw pattern (the turning circle does not depend on the speed); ``False`` when it is the
            prediction of the screws actually commanded.
    """

    twist: np.ndarray
    turning_radius_m: float | None
    icr_head: np.ndarray | None
    icr_world: np.ndarray | None
    segment_velocities: np.ndarray
    nominal_drive: bool = False


@dataclass(frozen=True)
class HeadPose:
    """Planar world pose of the head segment's centre: metres and radians (heading 0 = world ``+x``)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Snapshot:
    """Everything one control tick knows, published once per tick.

    Attributes:
        seq: tick counter, increasing by one per published snapshot.
        stamp: monotonic time of the tick, seconds.
        mode: the current mode.
        mode_params: the mode's parameters as the operator set them (``turning_radius_m``, ``theta_m_deg``...).
        estop: the e-stop is latched.
        drive_active: the screws are allowed to turn (hold-to-run held / heartbeat fresh, no e-stop, no alarm hold).
        state: the newest robot telemetry (``None`` before the first).
        command: the command sent this tick, after the safety filter.
        predicted: prediction from the commanded targets ("where the robot will go").
        measured: prediction from the measured state ("where it goes"), ``None`` without telemetry.
        fitted_radius_m: radius of a circle fitted to the recent head trajectory (simulation), ``None`` if unknown.
        head_pose: the head's planar world pose, ``None`` where the backend cannot know it.
        doll_angles: ``(n - 1, 2)`` latest doll (physical or virtual) joint angles, or ``None``.
        alarms: active alarms.
        backend: name of the robot backend.
        terrain: terrain name in simulation, else ``None``.
        lease_holder: id of the client holding control, or ``None``.
        extras: free-form additions (kept for compatibility; prefer a typed field).
        transition: a mode change is moving the joints to the new mode's pose (screws held at rest meanwhile).
        fitted_center_world: ``(2,)`` world centre of the fitted trajectory circle, metres, or ``None``.
        telemetry_age_s: seconds since the newest telemetry arrived (controller clock), ``None`` without any.
        segment_positions_world: ``(n, 3)`` world positions of the segment centres where known, else ``None``.
        command_sent: the command went to the bridge (``False`` before the first telemetry: nothing to hold).
        rate_hz: the control tick rate, Hz.
        heartbeat_stamp: controller-clock time of the last drive command (hold-to-run heartbeat), ``None`` when
            the drive is released.
        doll_source: where the latest puppet angles came from (``"virtual"``, ``"api"``, ``"doll"``) or ``None``.
        doll_age_s: seconds since the latest puppet angles arrived (controller clock), ``None`` without any.
        robot_poses: the measured robot in the world frame: the backend's world poses where it knows them (the
            simulator), else forward kinematics of the measured joints from the head pose (or the origin, the head
            resting at blade-tip height). Joint frames as :class:`kinematics.SnakePoses` gives them.
        ghost_poses: the commanded joint targets posed from the measured head: "where the body is told to be".
        joint_near_limit: ``(n - 1,)`` measured joints within ``NEAR_LIMIT_RAD`` of the robot's limits or of the
            90 deg singularity (the view turns their rays amber).
    """

    seq: int
    stamp: float
    mode: Mode
    mode_params: dict[str, float | str | None]
    estop: bool
    drive_active: bool
    state: RobotState | None
    command: RobotCommand
    predicted: Prediction
    measured: Prediction | None
    fitted_radius_m: float | None
    head_pose: HeadPose | None
    doll_angles: np.ndarray | None
    alarms: tuple[Alarm, ...] = ()
    backend: str = "sim"
    terrain: str | None = None
    lease_holder: str | None = None
    extras: dict[str, object] = field(default_factory=dict)
    transition: bool = False
    fitted_center_world: np.ndarray | None = None
    telemetry_age_s: float | None = None
    segment_positions_world: np.ndarray | None = None
    command_sent: bool = True
    rate_hz: float = 75.0
    doll_source: str | None = None
    doll_age_s: float | None = None
    robot_poses: SnakePoses | None = None
    ghost_poses: SnakePoses | None = None
    joint_near_limit: np.ndarray | None = None
    heartbeat_stamp: float | None = None
