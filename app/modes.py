"""The teleop modes: what each mode asks of the joints and screws, before the safety filter.

Every mode is a pure function of the operator's intent (:class:`DriveShape`, the drive speed, the latest puppet
angles), the previous safe command and the measured state; the kinematics is all in :mod:`kinematics`:

``hold``
    joints hold their previous command, screws stop.
``puppet``
    doll (physical or virtual) or API joint angles 1:1 to the joints (masked joints keep their command); the drive
    control may turn the screws at the same time in the tunneling pattern (the paper's ledge climb).
``tunneling``
    turning radius + speed -> equal yaw deflections (:func:`kinematics.planar.tunneling_joint_angles`) and equal
    axial pushes (:func:`kinematics.planar.tunneling_screw_speeds`).
``m_config``
    ``theta_m`` + radius + speed -> zig-zag joints (:func:`kinematics.planar.m_config_joint_angles`) and screw
    ratios (:func:`kinematics.planar.m_config_screw_ratios`); radius 0 turns in place. The radius is measured
    from the m-frame origin (the centroid of the segment centres).
``compliant``
    every joint but the head joint is back-drivable; the operator steers the head joint's yaw
    (``steering * COMPLIANT_HEAD_YAW_FRACTION * yaw limit``); screws drive in the tunneling pattern.
``gait``
    a compound-serpenoid preset (:mod:`kinematics.gaits`); the gait's own clock advances with the drive speed, so
    the body freezes when the drive is released and never jumps when the speed changes.

The parameters a client may set are declared once, in :data:`DRIVE_PARAMS` and :data:`MODE_PARAMS`; the controller
validates with :func:`validate_params` and the API's pydantic models are generated from the same table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np

from kinematics import SnakeGeometry
from kinematics.gaits import GaitError, gait_joint_angles, gait_preset, gait_preset_names, gait_screw_speeds
from kinematics.planar import (
    m_config_joint_angles,
    m_config_screw_ratios,
    tunneling_joint_angles,
    tunneling_min_radius,
    tunneling_screw_speeds,
)
from kinematics.predict import Regime

from .leases import ControlError
from .snapshot import MODES, Mode

DRIVING_MODES: frozenset[Mode] = frozenset({"puppet", "tunneling", "m_config", "compliant", "gait"})
"""Modes where the drive control turns the screws (hold-to-run applies)."""

COMPLIANT_HEAD_YAW_FRACTION = 2.0 / 3.0
"""Compliant mode: ``steering = +-1`` yaws the head joint to this fraction of its yaw limit (60 deg of 90)."""

DEFAULT_THETA_M_DEG = 140.0
"""M-configuration angle when none is given: the most consistent across surfaces (paper, Table III)."""

PuppetSource = Literal["virtual", "api", "doll"]
PUPPET_SOURCES: tuple[PuppetSource, ...] = ("virtual", "api", "doll")


@dataclass(frozen=True)
class ParamSpec:
    """One operator parameter: its JSON type, bounds and meaning (the single declaration of it).

    Attributes:
        kind: ``"number"`` (a finite float) or ``"string"``.
        description: for people, with the unit.
        minimum: inclusive lower bound, or ``None``.
        maximum: inclusive upper bound, or ``None``.
        exclusive_minimum: whether ``minimum`` itself is excluded.
        nullable: ``null`` is allowed (and means what the description says).
    """

    kind: Literal["number", "string"]
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    nullable: bool = False


DRIVE_PARAMS: dict[str, ParamSpec] = {
    "speed": ParamSpec("number", "screw speed as a fraction of full speed, -1..1; the sign is the direction", -1, 1),
    "turning_radius_m": ParamSpec(
        "number",
        "signed turning radius in metres, positive = left; null = straight. Tunneling: |R| >= the tightest "
        "radius the yaw range allows (0.182 m on the prototype). M-configuration: any number, 0 turns in place.",
        nullable=True,
    ),
    "theta_m_deg": ParamSpec(
        "number", "M-configuration planar angle in degrees, (90, 180]; 180 = straight", 90, 180, True
    ),
    "steering": ParamSpec("number", "steering, -1 (right) .. 1 (left): compliant head yaw, gait yaw offset", -1, 1),
}
"""Parameters of ``set_drive`` (and of ``set_mode``): speed and the shape of the motion."""

MODE_PARAMS: dict[str, ParamSpec] = {
    "turning_radius_m": DRIVE_PARAMS["turning_radius_m"],
    "theta_m_deg": DRIVE_PARAMS["theta_m_deg"],
    "steering": DRIVE_PARAMS["steering"],
    "gait": ParamSpec("string", "gait preset name (gait mode)"),
}
"""Parameters ``set_mode`` accepts besides the mode (the drive speed always starts at 0 in a new mode)."""


def _describe_spec(spec: ParamSpec) -> str:
    lo = "" if spec.minimum is None else f"{'>' if spec.exclusive_minimum else '>='} {spec.minimum:g}"
    hi = "" if spec.maximum is None else f"<= {spec.maximum:g}"
    bounds = " and ".join(b for b in (lo, hi) if b)
    null = " or null" if spec.nullable else ""
    return f"a number{' ' + bounds if bounds else ''}{null}" if spec.kind == "number" else f"a string{null}"


def validate_value(key: str, value: Any, spec: ParamSpec) -> Any:
    """Check one parameter against its spec and return it normalised (floats for numbers).

    Raises:
        ControlError: naming ``key``, what was given and what was expected.
    """
    expected = _describe_spec(spec)
    if value is None:
        if spec.nullable:
            return None
        raise ControlError(f"{key}: expected {expected}, got null")
    if spec.kind == "string":
        if not isinstance(value, str):
            raise ControlError(f"{key}: expected {expected}, got {value!r}")
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ControlError(f"{key}: expected {expected}, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ControlError(f"{key}: expected {expected}, got {value!r} (not a finite number)")
    too_low = spec.minimum is not None and (x <= spec.minimum if spec.exclusive_minimum else x < spec.minimum)
    too_high = spec.maximum is not None and x > spec.maximum
    if too_low or too_high:
        raise ControlError(f"{key}: expected {expected}, got {value!r}")
    return x


def validate_params(params: dict[str, Any], table: dict[str, ParamSpec]) -> dict[str, Any]:
    """Validate a dict of parameters against a table; unknown keys are errors.

    Raises:
        ControlError: the first bad or unknown key.
    """
    unknown = sorted(set(params) - set(table))
    if unknown:
        raise ControlError(f"unknown parameter(s) {unknown}; expected some of {sorted(table)}")
    return {key: validate_value(key, value, table[key]) for key, value in params.items()}


@dataclass(frozen=True)
class DriveShape:
    """The shape of the motion the operator asks for (everything but the speed and the hold-to-run state).

    Attributes:
        turning_radius_m: signed radius, metres (positive = left), ``None`` straight.
        theta_m_deg: M-configuration angle, degrees.
        steering: -1..1.
        gait: gait preset name.
    """

    turning_radius_m: float | None = None
    theta_m_deg: float = DEFAULT_THETA_M_DEG
    steering: float = 0.0
    gait: str = "lateral_undulation"

    def as_params(self) -> dict[str, float | str | None]:
        """The shape as a parameter dict (for the snapshot's ``mode_params``)."""
        return {
            "turning_radius_m": self.turning_radius_m,
            "theta_m_deg": self.theta_m_deg,
            "steering": self.steering,
            "gait": self.gait,
        }


def check_shape_for_mode(mode: Mode, shape: DriveShape, geometry: SnakeGeometry) -> None:
    """Mode-specific checks of a shape that the parameter table cannot express.

    Raises:
        ControlError: with what is wrong and what the mode expects.
    """
    if mode not in MODES:
        raise ControlError(f"mode: unknown mode {mode!r}; expected one of {list(MODES)}")
    if mode == "tunneling" and shape.turning_radius_m is not None:
        r_min = tunneling_min_radius(geometry)
        if abs(shape.turning_radius_m) < r_min - 1e-9:
            raise ControlError(
                f"turning_radius_m: tunneling cannot turn tighter than {r_min:.3f} m (the joints' yaw limit); "
                f"got {shape.turning_radius_m:g}; give |R| >= {r_min:.3f} or null for straight"
            )
    if mode == "gait":
        try:
            gait_preset(shape.gait)
        except GaitError as exc:
            raise ControlError(f"gait: {exc}") from None


def shape_with(shape: DriveShape, params: dict[str, Any]) -> DriveShape:
    """A copy of ``shape`` with the given (already validated) parameters replaced."""
    fields = {k: v for k, v in params.items() if k in ("turning_radius_m", "theta_m_deg", "steering", "gait")}
    if fields.get("theta_m_deg", 0.0) is None:
        fields.pop("theta_m_deg")
    return replace(shape, **fields)


def gait_names() -> tuple[str, ...]:
    """Names of the gait presets."""
    return gait_preset_names()


def regime_for_mode(mode: Mode) -> Regime:
    """The prediction regime of a mode: ``"wheel"`` for the M-configuration, ``"screw"`` otherwise."""
    return "wheel" if mode == "m_config" else "screw"


@dataclass(frozen=True)
class ModeTargets:
    """What a mode asks for this tick, before the safety filter.

    Attributes:
        joint_targets: ``(n - 1, 2)`` requested ``[pitch, yaw]``, radians.
        screw_speeds: ``(n,)`` requested shell speeds at the current speed, rad/s.
        compliant: ``(n - 1,)`` bool, back-drivable joints.
        doll_rows: ``(n - 1,)`` bool, rows that came from a doll (projected into the doll's limits too).
    """

    joint_targets: np.ndarray
    screw_speeds: np.ndarray
    compliant: np.ndarray
    doll_rows: np.ndarray


def nominal_drive_screws(mode: Mode, shape: DriveShape, geometry: SnakeGeometry) -> np.ndarray | None:
    """The mode's screw pattern at full forward drive, ``(n,)`` rad/s, or ``None`` where the mode does not drive.

    The live prediction uses it while the screws are stopped, so the operator sees the turning circle a mode and
    its parameters will give before pressing drive. It is the same pattern :func:`mode_targets` commands.
    """
    if mode not in DRIVING_MODES:
        return None
    if mode == "gait":
        return gait_screw_speeds(gait_preset(shape.gait), geometry, speed=1.0)
    if mode == "m_config":
        theta_m = math.radians(shape.theta_m_deg)
        return geometry.max_screw_speed_rad_s * m_config_screw_ratios(shape.turning_radius_m, theta_m, geometry)
    return tunneling_screw_speeds(1.0, geometry)


def mode_targets(
    mode: Mode,
    shape: DriveShape,
    speed: float,
    geometry: SnakeGeometry,
    previous_joints: np.ndarray,
    *,
    gait_time_s: float = 0.0,
    puppet_angles: np.ndarray | None = None,
    puppet_mask: np.ndarray | None = None,
    puppet_from_doll: bool = False,
) -> ModeTargets:
    """The raw targets of ``mode`` (shapes validated beforehand by :func:`check_shape_for_mode`).

    Args:
        mode: the mode.
        shape: the operator's shape parameters.
        speed: drive speed fraction, -1..1 (0 when hold-to-run is not satisfied).
        geometry: the robot.
        previous_joints: ``(n - 1, 2)`` previous safe joint command, radians (held joints keep it).
        gait_time_s: the gait's own clock, seconds (advanced by the controller with the speed).
        puppet_angles: ``(n - 1, 2)`` latest puppet input, radians, or ``None``.
        puppet_mask: ``(n - 1,)`` bool, which puppet rows are meant, or ``None`` (all).
        puppet_from_doll: the puppet input came from a doll (physical or virtual).
    """
    m = geometry.joints
    no = np.zeros(m, dtype=bool)
    zeros_w = np.zeros(m + 1)
    speed = float(np.clip(speed, -1.0, 1.0))
    if mode == "tunneling":
        q = tunneling_joint_angles(shape.turning_radius_m, geometry, clamp=True)
        return ModeTargets(q, tunneling_screw_speeds(speed, geometry), no, no)
    if mode == "m_config":
        theta_m = math.radians(shape.theta_m_deg)
        q = m_config_joint_angles(theta_m, geometry)
        w = speed * geometry.max_screw_speed_rad_s * m_config_screw_ratios(shape.turning_radius_m, theta_m, geometry)
        return ModeTargets(q, w, no, no)
    if mode == "puppet":
        q = np.array(previous_joints, dtype=float, copy=True)
        rows = no
        if puppet_angles is not None:
            rows = np.ones(m, dtype=bool) if puppet_mask is None else np.asarray(puppet_mask, dtype=bool)
            q[rows] = np.asarray(puppet_angles, dtype=float)[rows]
        return ModeTargets(q, tunneling_screw_speeds(speed, geometry), no, rows if puppet_from_doll else no)
    if mode == "compliant":
        q = np.array(previous_joints, dtype=float, copy=True)
        q[0] = (0.0, shape.steering * COMPLIANT_HEAD_YAW_FRACTION * geometry.robot_limits.yaw_max_rad)
        comp = np.ones(m, dtype=bool)
        comp[0] = False
        return ModeTargets(q, tunneling_screw_speeds(speed, geometry), comp, no)
    if mode == "gait":
        params = gait_preset(shape.gait)
        q = gait_joint_angles(params, gait_time_s, geometry, speed=1.0, steering=shape.steering)
        return ModeTargets(q, gait_screw_speeds(params, geometry, speed=speed), no, no)
    # hold
    return ModeTargets(np.array(previous_joints, dtype=float, copy=True), zeros_w, no, no)
