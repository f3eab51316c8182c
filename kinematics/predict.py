"""General motion prediction for any joint configuration and screw state: "where the robot will go".

:func:`predict_motion` projects the 3D shape (forward kinematics in the head frame) onto the ground plane and
solves the resistive balance of :mod:`kinematics.resistive` under one of the paper's two regimes:

``"screw"`` (tunneling, Sec. III-A)
    Each screw grips the medium like a nut: it wishes to move along its axis at ``h_i w_i lead / (2 pi)`` and
    not at all radially (``v_r = 0``, weighted ``RADIAL_WEIGHT`` times more than the axial wish, standing in for
    the paper's hard constraint). With equal planar angles the wishes are consistent and the solution is the
    paper's: turning radius ``R = l tan(theta / 2)``, centre on the side the body bends to.

``"wheel"`` (M-configuration, Sec. III-B)
    Each screw rolls like a wheel: it wishes to move along its normal at ``-w_i r_s (1 - s)`` (a positive spin
    rolls a segment to its right) and slides freely along its axis (``AXIAL_WEIGHT_WHEEL``, tiny). With the
    paper's screw-speed ratios the wishes are consistent and the centre is where the paper puts it.

The frame of every result is the head frame ``H`` (x forward, y left, centre of the head segment).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from .fk import forward_kinematics
from .geometry import SnakeGeometry
from .resistive import instantaneous_centre, solve_planar_twist

Regime = Literal["screw", "wheel"]

RADIAL_WEIGHT = 100.0
"""Screw regime: weight of the no-radial-slip wish relative to the axial push (a soft hard constraint)."""
AXIAL_WEIGHT_WHEEL = 1e-6
"""Wheel regime: weight of axial sliding relative to rolling (the paper's model lets segments slide axially)."""
_FD_STEP = 1e-6  # rad, for joint-induced velocities by central differences of forward kinematics


@dataclass(frozen=True)
class MotionPrediction:
    """Predicted instantaneous planar motion of the whole snake, in the head frame.

    Attributes:
        twist: ``(3,)`` ``(forward m/s, left m/s, yaw rate rad/s)`` of the head segment's centre.
        turning_radius_m: signed distance from the head centre to the centre of rotation, positive when the
            centre is to the left; ``None`` when straight (or still).
        icr: ``(2,)`` instantaneous centre of rotation in the head frame, ``None`` when straight or still.
        segment_velocities: ``(n, 2)`` planar velocity of each segment centre, m/s.
        segment_positions: ``(n, 2)`` planar segment centres used for the solve, metres.
        regime: the regime the prediction assumed.
    """

    twist: np.ndarray
    turning_radius_m: float | None
    icr: np.ndarray | None
    segment_velocities: np.ndarray
    segment_positions: np.ndarray
    regime: Regime

    @property
    def speed_m_s(self) -> float:
        """Planar speed of the head centre, m/s."""
        return float(np.hypot(self.twist[0], self.twist[1]))


def regime_wishes(
    geometry: SnakeGeometry, screw_speeds: np.ndarray, regime: Regime, slip: float | np.ndarray = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-segment wished axial/normal velocities and weights of a regime.

    Args:
        geometry: the robot.
        screw_speeds: ``(n,)`` shell speeds, rad/s.
        regime: ``"screw"`` or ``"wheel"``.
        slip: wheel slip ratio ``s`` in ``[0, 1)``, scalar or ``(n,)``.

    Returns:
        ``(desired_axial, desired_normal, weight_axial, weight_normal)``, each ``(n,)``.
    """
    w = np.asarray(screw_speeds, dtype=float)
    ones = np.ones_like(w)
    if regime == "screw":
        desired_axial = geometry.handedness * w * geometry.screw_lead_m / (2.0 * np.pi)
        return desired_axial, np.zeros_like(w), ones, RADIAL_WEIGHT * ones
    if regime == "wheel":
        desired_normal = -w * geometry.screw_radius_m * (1.0 - np.asarray(slip, dtype=float))
        return np.zeros_like(w), desired_normal, AXIAL_WEIGHT_WHEEL * ones, ones
    raise ValueError(f"regime must be 'screw' or 'wheel', got {regime!r}")


def _ground_shape(q: np.ndarray, half_pitch_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Planar centres ``(n, 2)``, unit planar axes ``(n, 2)`` and horizontal axis length ``(n,)`` in the head frame.

    A planar pose (every pitch zero, the common case on the control tick) takes a closed form that is several
    times cheaper than 3D forward kinematics and equal to it (``tests/test_kinematics_predict.py`` checks both).
    """
    n = q.shape[0] + 1
    if not q[:, 0].any():
        heading = np.zeros(n)
        np.cumsum(-q[:, 1], out=heading[1:])  # positive yaw turns the head side left of the tail side
        axes = np.empty((n, 2))
        axes[:, 0] = np.cos(heading)
        axes[:, 1] = np.sin(heading)
        positions = np.zeros((n, 2))
        np.cumsum(-half_pitch_m * (axes[:-1] + axes[1:]), axis=0, out=positions[1:])
        return positions, axes, np.ones(n)
    poses = forward_kinematics(q, half_pitch_m)
    axes3 = poses.segment_rotations[:, :, 0]
    horizontal = np.hypot(axes3[:, 0], axes3[:, 1])
    axes = axes3[:, :2] / np.maximum(horizontal, 1e-9)[:, None]
    return poses.segment_positions[:, :2], axes, horizontal


def predict_motion(
    geometry: SnakeGeometry,
    joint_angles: npt.ArrayLike,
    screw_speeds: npt.ArrayLike,
    regime: Regime = "screw",
    *,
    slip: float | npt.ArrayLike = 0.0,
    joint_velocities: npt.ArrayLike | None = None,
    contact: npt.ArrayLike | None = None,
) -> MotionPrediction:
    """Predict the planar motion of a snake from its joint angles and screw speeds.

    Args:
        geometry: the robot (segment count, ``l``, screw radius and lead, handedness).
        joint_angles: ``(n - 1, 2)`` ``[pitch, yaw]`` deflections, radians (:mod:`kinematics.conventions`).
        screw_speeds: ``(n,)`` shell speeds about each segment's ``+x``, rad/s.
        regime: ``"screw"`` (propel axially, no radial slip) or ``"wheel"`` (roll with slip ratio ``slip``).
        slip: wheel slip ratio in ``[0, 1)``, scalar or ``(n,)``; ignored in the screw regime.
        joint_velocities: optional ``(n - 1, 2)`` joint rates, rad/s; their induced segment velocities (the
            paper's ``w_i``) enter the balance.
        contact: optional ``(n,)`` weights in ``[0, 1]`` (or bools) of ground contact; all segments by default.

    Returns:
        A :class:`MotionPrediction` in the head frame.

    Raises:
        ValueError: shapes that do not match the geometry, or an unknown regime.
    """
    n = geometry.segments
    q = np.asarray(joint_angles, dtype=float)
    w = np.asarray(screw_speeds, dtype=float)
    if q.shape != (n - 1, 2):
        raise ValueError(f"joint_angles must have shape ({n - 1}, 2) for {n} segments, got {q.shape}")
    if w.shape != (n,):
        raise ValueError(f"screw_speeds must have shape ({n},), got {w.shape}")
    positions, axes, horizontal = _ground_shape(q, geometry.half_pitch_m)
    desired_a, desired_n, weight_a, weight_n = regime_wishes(geometry, w, regime, np.asarray(slip, dtype=float))
    # A segment standing on end has no footprint to push with; it fades out with its horizontal projection.
    footprint = horizontal if contact is None else horizontal * np.asarray(contact, dtype=float)
    base = None
    if joint_velocities is not None:
        qd = np.asarray(joint_velocities, dtype=float)
        ahead = forward_kinematics(q + _FD_STEP * qd, geometry.half_pitch_m).segment_positions[:, :2]
        behind = forward_kinematics(q - _FD_STEP * qd, geometry.half_pitch_m).segment_positions[:, :2]
        base = (ahead - behind) / (2.0 * _FD_STEP)
    solution = solve_planar_twist(
        positions,
        axes,
        desired_a,
        desired_n,
        weight_a * footprint,
        weight_n * footprint,
        base_velocities=base,
    )
    icr, radius = instantaneous_centre(solution.twist)
    return MotionPrediction(
        twist=solution.twist,
        turning_radius_m=radius,
        icr=icr,
        segment_velocities=solution.segment_velocities,
        segment_positions=positions,
        regime=regime,
    )
