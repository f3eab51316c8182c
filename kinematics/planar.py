"""The paper's planar closed-form models (tunneling mode and M-configuration), in this project's conventions.

Source: Schreiber et al., "ARCSnake", Sec. III "Kinematic Modelling" (tunneling mode and M-configuration). The
paper's equations mix signs; everything here follows :mod:`kinematics.conventions` instead:

* head frame ``H``: ``+x`` forward along the head segment, ``+y`` to its left, ``z`` up; segment 0 is the head;
* planar joint angles are yaw **deflections** (0 = straight, positive bends the head side left) unless a function
  says it takes the paper's planar angle ``theta`` (``pi`` = straight, signed by side, see
  :func:`kinematics.conventions.deflection_from_planar`);
* a planar body twist is ``(vx, vy, wz)``: the velocity of the frame's origin (m/s) and the yaw rate (rad/s,
  counter-clockwise positive), expressed in that frame;
* "axial" is the velocity component along a segment's own ``+x``, "radial" along its own ``+y`` (m/s);
* a screw spinning at ``w`` (rad/s about its ``+x``) rolling without slip moves its centre at ``-w r`` along its
  ``+y`` (a positive spin rolls it to its right).

Segment headings in the head frame follow from the chain ``R_{k+1,k} = Rz(yaw_k)``: ``phi_0 = 0`` and
``phi_i = -(yaw_0 + ... + yaw_{i-1})``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .conventions import YAW, deflection_from_planar, planar_from_deflection
from .fk import forward_kinematics
from .geometry import SnakeGeometry

ArrayLike = npt.ArrayLike

_STRAIGHT_TOL = 1e-12
"""Deflections (rad) below this are treated as straight when a radius is derived from an angle."""


# ----------------------------------------------------------------------------------------------- helpers
def _unit(angle: np.ndarray) -> np.ndarray:
    """``(..., 2)`` unit vectors ``(cos a, sin a)``."""
    return np.stack([np.cos(angle), np.sin(angle)], -1)


def planar_headings(yaw: ArrayLike) -> np.ndarray:
    """Heading of every segment in the head frame for planar yaw deflections.

    Args:
        yaw: ``(..., n - 1)`` yaw **deflections** in radians (0 = straight, positive bends the head side left).

    Returns:
        ``(..., n)`` headings ``phi_i`` in radians (counter-clockwise from the head's ``+x``); ``phi_0 = 0``.
    """
    yaw = np.asarray(yaw, dtype=float)
    zero = np.zeros((*yaw.shape[:-1], 1))
    return np.concatenate([zero, -np.cumsum(yaw, axis=-1)], axis=-1)


def transform_twist(twist_b: ArrayLike, transform_a_b: ArrayLike) -> np.ndarray:
    """Re-express a planar body twist given in frame ``b`` (at ``b``'s origin) in frame ``a`` (at ``a``'s origin).

    Args:
        twist_b: ``(..., 3)`` ``(vx, vy, wz)`` in frame ``b``, m/s and rad/s.
        transform_a_b: ``(3, 3)`` homogeneous planar transform ``T_a_b`` (maps points in ``b`` to ``a``).

    Returns:
        ``(..., 3)`` the same rigid motion as ``(vx, vy, wz)`` of ``a``'s origin, expressed in ``a``.
    """
    tw = np.asarray(twist_b, dtype=float)
    t_ab = np.asarray(transform_a_b, dtype=float)
    rot, trans = t_ab[:2, :2], t_ab[:2, 2]
    v = tw[..., :2] @ rot.T
    wz = tw[..., 2]
    # v_a(0) = R v_b(0) + wz * J (0 - t) with J the +90 deg rotation: J t = (-t_y, t_x).
    vx = v[..., 0] + wz * trans[1]
    vy = v[..., 1] - wz * trans[0]
    return np.stack([vx, vy, wz], -1)


# ------------------------------------------------------------------------------------- radius <-> angle
def joint_angle_for_radius(radius: float | ArrayLike | None, half_pitch_m: float) -> float | np.ndarray:
    """Paper planar joint angle for a tunneling turning radius, ``theta = 2 atan(R / l)`` (Sec. III-A).

    Args:
        radius: turning radius in metres, signed: positive turns left (centre at ``+y`` of the head), negative
            turns right; ``None`` or ``+-inf`` means straight. Scalar or array.
        half_pitch_m: ``l`` in metres.

    Returns:
        The paper's planar angle ``theta`` in radians (``pi`` = straight, ``(0, pi)`` left, ``(-pi, 0)`` right),
        a float for scalar input or an array of ``radius``'s shape. Radius 0 gives ``theta = 0`` (a full fold,
        outside any real joint range). Convert with :func:`kinematics.conventions.deflection_from_planar`.
    """
    if radius is None:
        return math.pi
    r = np.asarray(radius, dtype=float)
    theta = np.where(np.isinf(r), np.pi, 2.0 * np.arctan(r / float(half_pitch_m)))
    return float(theta) if theta.ndim == 0 else theta


def radius_for_joint_angle(theta: ArrayLike, half_pitch_m: float) -> float | np.ndarray:
    """Tunneling turning radius for a paper planar joint angle, ``R = l tan(theta / 2)`` (Sec. III-A).

    Args:
        theta: the paper's planar angle(s) in radians, ``[-pi, pi]`` (``+-pi`` = straight).
        half_pitch_m: ``l`` in metres.

    Returns:
        Signed radius in metres (positive = left), ``inf`` when straight; float or array like ``theta``.
    """
    th = np.asarray(theta, dtype=float)
    straight = np.abs(deflection_from_planar(th)) <= _STRAIGHT_TOL
    with np.errstate(over="ignore", invalid="ignore"):
        r = np.where(straight, np.inf, float(half_pitch_m) * np.tan(th / 2.0))
    return float(r) if r.ndim == 0 else r


def tunneling_min_radius(geometry: SnakeGeometry) -> float:
    """Tightest tunneling turning radius the robot's yaw range allows, metres (0.182 m on the prototype).

    Uses the smaller of the two yaw limits' magnitudes; at the 90 deg limit this is exactly ``l``.
    """
    rng = geometry.robot_limits
    max_defl = min(abs(rng.yaw_min_rad), abs(rng.yaw_max_rad))
    return float(radius_for_joint_angle(planar_from_deflection(max_defl), geometry.half_pitch_m))


# --------------------------------------------------------------------------------------------- tunneling
def tunneling_joint_angles(radius_m: float | None, geometry: SnakeGeometry, *, clamp: bool = False) -> np.ndarray:
    """Equal yaw deflections that make the tunneling snake turn about ``(0, R)`` in the head frame.

    Args:
        radius_m: signed turning radius in metres (positive = left); ``None`` or ``+-inf`` = straight.
        geometry: the robot (``n`` and ``l``; the yaw range when checking).
        clamp: if true, a radius tighter than the yaw range allows is clamped to the range; otherwise it raises.

    Returns:
        ``(n - 1, 2)`` ``[pitch, yaw]`` **deflections** in radians: pitch 0, every yaw
        ``deflection_from_planar(2 atan(R / l))``.

    Raises:
        ValueError: the radius is NaN, or (without ``clamp``) needs a yaw outside the robot's range.
    """
    if radius_m is not None and math.isnan(float(radius_m)):
        raise ValueError("radius_m must be a number (or None/inf for straight), got NaN")
    theta = joint_angle_for_radius(radius_m, geometry.half_pitch_m)
    yaw = float(deflection_from_planar(theta))
    rng = geometry.robot_limits
    if not clamp and not rng.yaw_min_rad - 1e-12 <= yaw <= rng.yaw_max_rad + 1e-12:
        raise ValueError(
            f"turning radius {radius_m} m needs a yaw of {math.degrees(yaw):.1f} deg, outside the robot's "
            f"range [{math.degrees(rng.yaw_min_rad):.1f}, {math.degrees(rng.yaw_max_rad):.1f}] deg; the "
            f"tightest tunneling turn is {tunneling_min_radius(geometry):.3f} m"
        )
    yaw = min(max(yaw, rng.yaw_min_rad), rng.yaw_max_rad)
    out = np.zeros((geometry.joints, 2))
    out[:, YAW] = yaw
    return out


def tunneling_screw_speeds(speed_fraction: float, geometry: SnakeGeometry) -> np.ndarray:
    """Screw speeds for equal axial push on every segment, ``w_i = h_i * f * w_max`` (Sec. III-A, ``v_a^i = v_a^j``).

    Each screw then advances like a nut at ``f * lead_speed`` along its own ``+x`` whatever its handedness.

    Args:
        speed_fraction: ``f`` in ``[-1, 1]``; positive drives forward (towards the head).
        geometry: the robot (handedness and maximum screw speed).

    Returns:
        ``(n,)`` screw speeds in rad/s about each segment's ``+x``.

    Raises:
        ValueError: ``speed_fraction`` is not a finite number in ``[-1, 1]``.
    """
    f = float(speed_fraction)
    if not math.isfinite(f) or abs(f) > 1.0:
        raise ValueError(f"speed_fraction must be in [-1, 1], got {speed_fraction!r}")
    return geometry.handedness * f * geometry.max_screw_speed_rad_s


def tunneling_segment_centres(yaw: ArrayLike, half_pitch_m: float) -> np.ndarray:
    """Closed-form segment centres in the head frame (the paper's tunneling-mode position equation).

    ``c_0 = 0`` and ``c_i = -l (u(phi_0) + 2 sum_{j=1}^{i-1} u(phi_j) + u(phi_i))`` with ``u(a) = (cos a, sin a)``
    and the headings of :func:`planar_headings`.

    Args:
        yaw: ``(..., n - 1)`` yaw **deflections** in radians.
        half_pitch_m: ``l`` in metres.

    Returns:
        ``(..., n, 2)`` centres ``(x, y)`` in metres, head frame.
    """
    l = float(half_pitch_m)
    u = _unit(planar_headings(yaw))  # (..., n, 2)
    inner = np.cumsum(u[..., 1:-1, :], axis=-2)  # sum_{j=1}^{i-1} u_j for i = 2..n-1
    zero = np.zeros_like(u[..., :1, :])
    partial = np.concatenate([zero, inner], axis=-2)  # (..., n - 1, 2) for i = 1..n-1
    rest = -l * (u[..., :1, :] + 2.0 * partial + u[..., 1:, :])
    return np.concatenate([zero, rest], axis=-2)


def tunneling_joint_velocities(yaw: ArrayLike, yaw_rate: ArrayLike, half_pitch_m: float) -> np.ndarray:
    """Velocities of the segment centres induced by the joints alone, head frame held fixed (``w_h^i``).

    Args:
        yaw: ``(..., n - 1)`` yaw **deflections** in radians.
        yaw_rate: ``(..., n - 1)`` yaw deflection rates in rad/s.
        half_pitch_m: ``l`` in metres.

    Returns:
        ``(..., n, 2)`` velocities in m/s in the head frame (row 0 is zero).
    """
    l = float(half_pitch_m)
    phi = planar_headings(yaw)
    rate = np.asarray(yaw_rate, dtype=float)
    phi_dot = np.concatenate([np.zeros((*rate.shape[:-1], 1)), -np.cumsum(rate, axis=-1)], axis=-1)
    du = np.stack([-np.sin(phi), np.cos(phi)], -1) * phi_dot[..., None]  # d u(phi_i) / dt
    inner = np.cumsum(du[..., 1:-1, :], axis=-2)
    zero = np.zeros_like(du[..., :1, :])
    partial = np.concatenate([zero, inner], axis=-2)
    rest = -l * (du[..., :1, :] + 2.0 * partial + du[..., 1:, :])
    return np.concatenate([zero, rest], axis=-2)


def tunneling_axial_radial(
    yaw: ArrayLike,
    twist: ArrayLike,
    half_pitch_m: float,
    yaw_rate: ArrayLike | None = None,
) -> np.ndarray:
    """Axial and radial velocity of every segment for a head-frame body twist (the paper's ``v_a^i, v_r^i``).

    ``v_i = (vx - wz y_i, vy + wz x_i) + w_h^i`` rotated into segment ``i``'s frame by ``-phi_i``.

    Args:
        yaw: ``(..., n - 1)`` yaw **deflections** in radians.
        twist: ``(..., 3)`` ``(vx, vy, wz)`` of the head frame, m/s and rad/s, in the head frame.
        half_pitch_m: ``l`` in metres.
        yaw_rate: optional ``(..., n - 1)`` joint yaw rates in rad/s (0 when omitted: joints held).

    Returns:
        ``(..., n, 2)`` ``[axial, radial]`` in m/s, along each segment's own ``+x`` and ``+y``.
    """
    tw = np.asarray(twist, dtype=float)
    centres = tunneling_segment_centres(yaw, half_pitch_m)
    vx, vy, wz = tw[..., 0:1], tw[..., 1:2], tw[..., 2:3]
    v = np.stack([vx - wz * centres[..., 1], vy + wz * centres[..., 0]], -1)
    if yaw_rate is not None:
        v = v + tunneling_joint_velocities(yaw, yaw_rate, half_pitch_m)
    phi = planar_headings(yaw)
    c, s = np.cos(phi), np.sin(phi)
    axial = c * v[..., 0] + s * v[..., 1]
    radial = -s * v[..., 0] + c * v[..., 1]
    return np.stack([axial, radial], -1)


# ------------------------------------------------------------------------------------------ M-configuration
def _m_deflection(theta_m: float) -> float:
    th = float(theta_m)
    if not (math.pi / 2 < th <= math.pi + 1e-12):
        raise ValueError(
            f"theta_m must be in (90, 180] deg (the paper's M-configuration angle, 180 = straight), "
            f"got {math.degrees(th):.2f} deg"
        )
    return max(math.pi - th, 0.0)


def m_config_joint_angles(theta_m: float, geometry: SnakeGeometry) -> np.ndarray:
    """Joint angles of the M-configuration (Sec. III-B): alternating yaw deflections ``+d, -d, ...``.

    Args:
        theta_m: the paper's planar M-configuration angle in radians, ``(pi/2, pi]`` (``pi`` = straight).
        geometry: the robot (``n``).

    Returns:
        ``(n - 1, 2)`` ``[pitch, yaw]`` **deflections** in radians: pitch 0, yaw ``(-1)^k d`` with
        ``d = pi - theta_m`` (the head joint, ``k = 0``, positive).

    Raises:
        ValueError: ``theta_m`` is outside ``(pi/2, pi]``.
    """
    d = _m_deflection(theta_m)
    out = np.zeros((geometry.joints, 2))
    out[:, YAW] = d * np.where(np.arange(geometry.joints) % 2 == 0, 1.0, -1.0)
    return out


def m_config_segment_centres(theta_m: float, geometry: SnakeGeometry) -> np.ndarray:
    """Segment centres in the m-frame, ``(0, (n - 1 - 2 i) l cos(d / 2))`` (Sec. III-B, general ``n``).

    The m-frame has its origin at the centroid of the centres, ``y_m`` along the line of centres towards the head
    and ``x_m = Rz(-90 deg) y_m`` the direction of travel (see :func:`m_frame_from_head`).

    Args:
        theta_m: paper planar angle in radians, ``(pi/2, pi]``.
        geometry: the robot (``n`` and ``l``).

    Returns:
        ``(n, 2)`` centres in metres, m-frame.
    """
    d = _m_deflection(theta_m)
    n = geometry.segments
    y = (n - 1 - 2.0 * np.arange(n)) * geometry.half_pitch_m * math.cos(d / 2.0)
    return np.stack([np.zeros(n), y], -1)


def m_config_segment_headings(theta_m: float, geometry: SnakeGeometry) -> np.ndarray:
    """Heading of each segment's ``+x`` in the m-frame, ``pi/2 + (-1)^i d / 2`` radians, shape ``(n,)``.

    Args:
        theta_m: paper planar angle in radians, ``(pi/2, pi]``.
        geometry: the robot (``n``).
    """
    d = _m_deflection(theta_m)
    sign = np.where(np.arange(geometry.segments) % 2 == 0, 1.0, -1.0)
    return np.pi / 2 + sign * d / 2.0


def m_config_axial_radial(theta_m: float, twist_m: ArrayLike, geometry: SnakeGeometry) -> np.ndarray:
    """Axial and radial velocity of every segment for an m-frame twist (the paper's ``u_a^i, u_r^i``).

    ``[u_a, u_r] = R(-alpha_i) (vx - y_i wz, vy + x_i wz)`` with ``alpha_i`` from
    :func:`m_config_segment_headings` (``x_i = 0``).

    Args:
        theta_m: paper planar angle in radians, ``(pi/2, pi]``.
        twist_m: ``(..., 3)`` ``(vx, vy, wz)`` of the m-frame origin in the m-frame, m/s and rad/s.
        geometry: the robot.

    Returns:
        ``(..., n, 2)`` ``[axial, radial]`` in m/s along each segment's own ``+x`` and ``+y``.
    """
    tw = np.asarray(twist_m, dtype=float)
    centres = m_config_segment_centres(theta_m, geometry)
    alpha = m_config_segment_headings(theta_m, geometry)
    vx, vy, wz = tw[..., 0:1], tw[..., 1:2], tw[..., 2:3]
    v0 = vx - centres[:, 1] * wz
    v1 = vy + centres[:, 0] * wz
    c, s = np.cos(alpha), np.sin(alpha)
    return np.stack([c * v0 + s * v1, -s * v0 + c * v1], -1)


def m_config_screw_speeds(
    forward_m_s: float,
    yaw_rate_rad_s: float,
    theta_m: float,
    geometry: SnakeGeometry,
    slip: float = 0.0,
) -> np.ndarray:
    """Screw speeds that roll the M-configuration at ``(vx, 0, wz)`` in the m-frame (the paper's inverse model).

    In our rolling convention ``u_r^i = -(1 - s) w_i r`` and ``u_r^i = -cos(d/2) (vx - y_i wz)``, so
    ``w_i = cos(d / 2) (vx - y_i wz) / ((1 - s) r)`` (positive speeds drive ``+x_m``).

    Args:
        forward_m_s: ``vx`` of the m-frame origin along ``x_m``, m/s.
        yaw_rate_rad_s: ``wz``, rad/s, counter-clockwise positive.
        theta_m: paper planar angle in radians, ``(pi/2, pi]``.
        geometry: the robot (``n``, ``l``, ``screw_radius_m``).
        slip: slip ratio ``s`` in ``[0, 1)``, the same on every segment.

    Returns:
        ``(n,)`` screw speeds in rad/s (not clipped to the maximum).
    """
    s = float(slip)
    if not 0.0 <= s < 1.0:
        raise ValueError(f"slip must be in [0, 1), got {slip!r}")
    d = _m_deflection(theta_m)
    y = m_config_segment_centres(theta_m, geometry)[:, 1]
    return math.cos(d / 2.0) * (forward_m_s - y * yaw_rate_rad_s) / ((1.0 - s) * geometry.screw_radius_m)


def m_config_screw_ratios(radius_m: float | None, theta_m: float, geometry: SnakeGeometry) -> np.ndarray:
    """Relative screw speeds for an M-configuration turning radius (Sec. III-B): ``w_i / w_j = (y_i - R) / (y_j - R)``.

    Args:
        radius_m: signed turning radius of the m-frame origin in metres (positive = left of ``x_m``, centre at
            ``(0, R)`` in the m-frame); ``None`` or ``+-inf`` = straight (equal speeds); ``0`` = turn in place
            (counter-clockwise for positive speeds).
        theta_m: paper planar angle in radians, ``(pi/2, pi]``.
        geometry: the robot.

    Returns:
        ``(n,)`` ratios with ``max |w| = 1``, signed so that a positive overall speed drives the m-frame along
        ``+x_m`` (or, for ``R = 0``, turns it counter-clockwise). Multiply by a speed in rad/s to command.

    Raises:
        ValueError: ``theta_m`` is out of range or ``radius_m`` is NaN.
    """
    y = m_config_segment_centres(theta_m, geometry)[:, 1]
    if radius_m is None or math.isinf(float(radius_m)):
        return np.ones(geometry.segments)
    r = float(radius_m)
    if math.isnan(r):
        raise ValueError("radius_m must be a number (or None/inf for straight), got NaN")
    # w_i is proportional to vx - y_i wz = wz (R - y_i); pick wz's sign so that vx = wz R >= 0.
    w = (r - y) if r >= 0.0 else (y - r)
    return w / np.max(np.abs(w))


def slip_ratio(radial_velocity: ArrayLike, screw_speed: ArrayLike, screw_radius_m: float) -> np.ndarray:
    """Wheel slip ratio ``s = 1 - u_r / (-w r)`` (Sec. III-B, in our rolling convention).

    The paper writes ``s = 1 - u_r / (w r)`` with ``u_r`` measured in the direction a positive spin rolls; here
    ``u_r`` is along the segment's ``+y`` and a positive spin rolls towards ``-y``, hence the minus sign.

    Args:
        radial_velocity: ``u_r`` in m/s along each segment's ``+y``.
        screw_speed: ``w`` in rad/s (non-zero).
        screw_radius_m: ``r_s`` in metres.

    Returns:
        The slip ratio (0 = pure rolling, 1 = spinning in place), broadcast shape.
    """
    u = np.asarray(radial_velocity, dtype=float)
    w = np.asarray(screw_speed, dtype=float)
    return 1.0 + u / (w * float(screw_radius_m))


def radial_velocity_for_slip(screw_speed: ArrayLike, slip: ArrayLike, screw_radius_m: float) -> np.ndarray:
    """Inverse of :func:`slip_ratio` for the velocity: ``u_r = -(1 - s) w r`` in m/s along the segment's ``+y``."""
    return -(1.0 - np.asarray(slip, dtype=float)) * np.asarray(screw_speed, dtype=float) * float(screw_radius_m)


def screw_speed_for_radial_velocity(radial_velocity: ArrayLike, slip: ArrayLike, screw_radius_m: float) -> np.ndarray:
    """Inverse of :func:`slip_ratio` for the speed: ``w = -u_r / ((1 - s) r)`` in rad/s (``s < 1``)."""
    u = np.asarray(radial_velocity, dtype=float)
    return -u / ((1.0 - np.asarray(slip, dtype=float)) * float(screw_radius_m))


def m_frame_from_head(joint_angles: ArrayLike, geometry: SnakeGeometry) -> np.ndarray:
    """Planar transform ``T_head_m`` from the m-frame to the head frame for a (near) M-configuration.

    The m-frame's origin is the centroid of the segment centres (projected on the head's ``xy`` plane), ``y_m``
    points from the tail's centre to the head's centre (the line of centres, exact for an M-configuration) and
    ``x_m = Rz(-90 deg) y_m`` is the direction of travel.

    Args:
        joint_angles: ``(n - 1, 2)`` ``[pitch, yaw]`` **deflections** in radians.
        geometry: the robot (``l``).

    Returns:
        ``(3, 3)`` homogeneous matrix: ``p_head = T @ (x_m, y_m, 1)``. Invert with ``np.linalg.inv``.
    """
    q = np.asarray(joint_angles, dtype=float)
    if q.shape != (geometry.joints, 2):
        raise ValueError(f"joint_angles must have shape ({geometry.joints}, 2), got {q.shape}")
    return m_frame_from_centres(forward_kinematics(q, geometry.half_pitch_m).segment_positions[:, :2])


def m_frame_from_centres(centres: ArrayLike) -> np.ndarray:
    """``T_head_m`` (see :func:`m_frame_from_head`) from planar segment centres ``(n, 2)`` in the head frame."""
    c = np.asarray(centres, dtype=float)
    origin = c.mean(axis=0)
    y_axis = c[0] - c[-1]
    y_axis = y_axis / np.linalg.norm(y_axis)
    x_axis = np.array([y_axis[1], -y_axis[0]])  # Rz(-90 deg) y_m
    out = np.eye(3)
    out[:2, 0], out[:2, 1], out[:2, 2] = x_axis, y_axis, origin
    return out


def m_config_turning_radius(icr_head: ArrayLike, centres: ArrayLike) -> float:
    """The paper's M-configuration turning radius ``R = x_m_dot / phi_m_dot``: the ICR's ``y_m`` coordinate.

    The operator sets this radius (``m_config_screw_ratios``); it is measured from the body's centroid along the
    line of centres, not from the head.

    Args:
        icr_head: ``(2,)`` instantaneous centre of rotation in the head frame, metres.
        centres: ``(n, 2)`` planar segment centres in the head frame, metres.

    Returns:
        ``R`` in metres (0 = turning in place about the centroid; positive towards the head's side).
    """
    t = m_frame_from_centres(centres)
    offset = np.asarray(icr_head, dtype=float) - t[:2, 2]
    return float(offset @ t[:2, 1])


__all__ = [
    "joint_angle_for_radius",
    "m_config_axial_radial",
    "m_config_joint_angles",
    "m_config_screw_ratios",
    "m_config_screw_speeds",
    "m_config_segment_centres",
    "m_config_segment_headings",
    "m_config_turning_radius",
    "m_frame_from_centres",
    "m_frame_from_head",
    "planar_headings",
    "radial_velocity_for_slip",
    "radius_for_joint_angle",
    "screw_speed_for_radial_velocity",
    "slip_ratio",
    "transform_twist",
    "tunneling_axial_radial",
    "tunneling_joint_angles",
    "tunneling_joint_velocities",
    "tunneling_min_radius",
    "tunneling_screw_speeds",
    "tunneling_segment_centres",
]
