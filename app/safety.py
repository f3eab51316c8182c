"""The ONE safety filter: every joint and screw target passes through :meth:`SafetyFilter.apply` before the bridge.

Whatever a mode, the doll or an API client asked for, the filter guarantees, for the command it returns:

* **finite**: a non-finite joint target keeps that joint at its previous command; a non-finite screw target is 0;
* **inside the robot's joint limits** (and first inside the doll's for rows that came from a doll, physical or
  virtual), by :meth:`kinematics.limits.JointLimitSet.project`;
* **joint rate limit**: each joint's target moves at most ``joint_rate_rad_s * dt`` per tick (largest of pitch
  and yaw; the step is scaled as a vector, so it stays on the segment from the previous command to the projected
  target and therefore inside any convex limit set the previous command was in);
* **screw speed limit** ``|w| <= screw_speed_max_rad_s`` and **acceleration limit**: speeding up at most
  ``screw_accel_rad_s2``, slowing down (hold-to-run released, mode transition) at most ``screw_stop_decel_rad_s2``;
  all screws ramp together along one line so their ratios (the turning radius) hold through ramps and stops;
* **hold** (e-stop latched, alarm): screws are 0 at once (within this very tick) and every joint holds its previous
  command, stiff (no compliance).

Compliant rows (back-drivable joints, ignored by the robot) take the *measured* angle as target, so that when
compliance ends the joint holds where it really is and any later motion is rate-limited from there.

The filter is a pure function of its arguments (no clock, no threads): the controller owns time and state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from robot_bridge import RobotCommand


class LimitSet(Protocol):
    """What the filter needs from :class:`kinematics.limits.JointLimitSet`."""

    def project(self, angles: np.ndarray) -> np.ndarray:
        """Closest allowed ``(..., 2)`` ``[pitch, yaw]`` to each row, radians."""
        ...


@dataclass(frozen=True)
class SafetyLimits:
    """Rate and speed limits of the filter (SI units, radians).

    Attributes:
        joint_rate_rad_s: largest joint target speed (max of pitch and yaw), rad/s.
        screw_speed_max_rad_s: largest screw shell speed, rad/s (the geometry's full speed by default).
        screw_accel_rad_s2: largest rise of ``|w|`` per second, rad/s^2.
        screw_stop_decel_rad_s2: largest fall of ``|w|`` per second when stopping or slowing, rad/s^2. Large, so
            that hold-to-run stops the screws well within 250 ms; the e-stop ignores it and stops at once.
    """

    joint_rate_rad_s: float = 1.5
    screw_speed_max_rad_s: float = 8.9
    screw_accel_rad_s2: float = 20.0
    screw_stop_decel_rad_s2: float = 150.0

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first limit that is not a positive finite number."""
        for key in ("joint_rate_rad_s", "screw_speed_max_rad_s", "screw_accel_rad_s2", "screw_stop_decel_rad_s2"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"safety.{key}: expected a positive number, got {value!r}")

    def stop_time_s(self) -> float:
        """Time to stop the screws from full speed at the stop deceleration, seconds."""
        return self.screw_speed_max_rad_s / self.screw_stop_decel_rad_s2


@dataclass(frozen=True)
class FilterResult:
    """The filtered command and what the filter had to do to the request.

    Attributes:
        command: the command that may go to the bridge.
        rejected_non_finite: some target was NaN or infinite and was replaced.
        projected: some joint target lay outside its limits and was projected.
        rate_limited: some joint target was slowed by the joint rate limit.
    """

    command: RobotCommand
    rejected_non_finite: bool
    projected: bool
    rate_limited: bool


class SafetyFilter:
    """Turns a requested set-point into a safe one, relative to the previous safe command.

    Args:
        robot_limits: the robot's joint limit set.
        doll_limits: the doll's joint limit set (a convex subset of the robot's).
        limits: rate and speed limits.
    """

    def __init__(self, robot_limits: LimitSet, doll_limits: LimitSet, limits: SafetyLimits) -> None:
        limits.validate()
        self.robot_limits = robot_limits
        self.doll_limits = doll_limits
        self.limits = limits

    def apply(
        self,
        joint_targets: np.ndarray,
        screw_speeds: np.ndarray,
        previous: RobotCommand,
        *,
        dt: float,
        stamp: float,
        compliant: np.ndarray | None = None,
        doll_rows: np.ndarray | None = None,
        measured_joints: np.ndarray | None = None,
        screws_enabled: bool = True,
        hold: bool = False,
    ) -> FilterResult:
        """Filter one tick's request.

        Args:
            joint_targets: ``(n - 1, 2)`` requested ``[pitch, yaw]``, radians (may hold NaN/inf: rejected).
            screw_speeds: ``(n,)`` requested shell speeds, rad/s.
            previous: the previous command this filter returned (its joint targets must be inside the limits).
            dt: time since the previous command, seconds (the rate limits scale with it).
            stamp: stamp of the new command, seconds.
            compliant: ``(n - 1,)`` bool, joints to make back-drivable (``None``: none).
            doll_rows: ``(n - 1,)`` bool, rows that came from a doll (projected into the doll's limits first).
            measured_joints: ``(n - 1, 2)`` measured angles, the target of compliant rows (``None``: previous).
            screws_enabled: hold-to-run is satisfied and no transition is under way; if not, screws slow to 0 at
                the stop deceleration.
            hold: e-stop or alarm: screws 0 now, joints hold the previous command, nothing compliant.

        Returns:
            :class:`FilterResult` with the command for the bridge.
        """
        lim = self.limits
        prev_q = np.asarray(previous.joint_targets, dtype=float)
        prev_w = np.asarray(previous.screw_speeds, dtype=float)
        m = prev_q.shape[0]
        dt = float(dt) if math.isfinite(dt) and dt > 0 else 0.0
        if hold:
            cmd = RobotCommand(prev_q.copy(), np.zeros(m, dtype=bool), np.zeros(m + 1), stamp, "stop")
            return FilterResult(cmd, False, False, False)

        q = np.array(joint_targets, dtype=float, copy=True).reshape(m, 2)
        w = np.array(screw_speeds, dtype=float, copy=True).reshape(m + 1)
        bad_q = ~np.isfinite(q)
        bad_w = ~np.isfinite(w)
        rejected = bool(bad_q.any() or bad_w.any())
        if rejected:
            # A joint with any bad component keeps its previous command; a bad screw speed becomes a stop.
            rows = bad_q.any(axis=1)
            q[rows] = prev_q[rows]
            w[bad_w] = 0.0

        comp = np.zeros(m, dtype=bool) if compliant is None else np.asarray(compliant, dtype=bool).reshape(m)
        if comp.any():
            source = prev_q if measured_joints is None else np.asarray(measured_joints, dtype=float).reshape(m, 2)
            ok = comp & np.isfinite(source).all(axis=1)
            q[ok] = source[ok]
            comp = ok
        # Finite but absurd angles (1e300) would only overflow the projection; nothing beyond +-pi means more.
        np.clip(q, -math.pi, math.pi, out=q)
        if doll_rows is not None:
            rows = np.asarray(doll_rows, dtype=bool).reshape(m) & ~comp
            if rows.any():
                q[rows] = self.doll_limits.project(q[rows])
        projected_q = self.robot_limits.project(q)
        projected = bool(np.any(np.abs(projected_q - q) > 1e-12))
        q = projected_q

        # Joint rate limit on the stiff rows: scale each joint's step as a vector.
        step = q - prev_q
        max_step = lim.joint_rate_rad_s * dt
        size = np.max(np.abs(step), axis=1)
        scale = np.ones(m)
        over = (size > max_step) & ~comp
        rate_limited = bool(over.any())
        if rate_limited:
            scale[over] = max_step / size[over]
        q = prev_q + step * scale[:, None]

        # Screws: speed limit, then acceleration limits relative to the previous command.
        target_w = np.clip(w, -lim.screw_speed_max_rad_s, lim.screw_speed_max_rad_s) if screws_enabled else 0.0 * w
        new_w = _limit_screw_speeds(prev_w, target_w, lim.screw_accel_rad_s2 * dt, lim.screw_stop_decel_rad_s2 * dt)
        new_w = np.clip(new_w, -lim.screw_speed_max_rad_s, lim.screw_speed_max_rad_s)
        cmd = RobotCommand(q, comp, new_w, stamp, "start")
        return FilterResult(cmd, rejected, projected, rate_limited)


def _limit_screw_speeds(prev: np.ndarray, target: np.ndarray, up: float, down: float) -> np.ndarray:
    """Move ``prev`` towards ``target`` along the straight line between them, as far as the limits allow.

    A screw whose ``|w|`` grows may change by at most ``up`` this tick, one whose ``|w|`` shrinks by at most
    ``down`` (a sign change counts as growing). All screws share one scale factor, so the *ratios* between them,
    which set the turning radius (tunneling's equal pushes, the M-configuration's ``(y_i - R)`` ratios), hold
    during every ramp and every stop: the robot speeds up and slows down on the path the operator asked for.
    """
    step = target - prev
    size = np.abs(step)
    shrinking = (np.abs(target) <= np.abs(prev)) & (prev * target >= 0.0)
    allowed = np.where(shrinking, down, up)
    moving = size > 0.0
    if not moving.any():
        return prev.copy()
    with np.errstate(over="ignore"):  # a denormal step over a finite limit is simply "no limit"
        scale = min(1.0, float(np.min(allowed[moving] / size[moving])))
    out = prev + scale * step
    if scale == 1.0:
        return out
    # Snap screws that were asked to stop and are within rounding of rest.
    out[(target == 0.0) & (np.abs(out) < 1e-12)] = 0.0
    return out
