"""The one place where frames, joint-angle order and the paper's planar angle are defined.

Frames (right-handed, metres, radians):

* Segments are numbered from the head: segment ``0`` is the head (camera end), segment ``n - 1`` the tail.
  Joint ``k`` (``0 <= k < n - 1``) is the U-joint between segment ``k`` and segment ``k + 1``.
  The paper numbers from 1; ``paper index = our index + 1``.
* Every segment frame ``S_i`` sits at the centre of the screw body: ``+x`` along the body towards the head
  (the direction of forward travel), ``+z`` up when the body lies level, ``+y`` to the body's left.
  The joint in front of segment ``i + 1`` is at ``(+l, 0, 0)`` in ``S_{i+1}``, and the joint behind segment ``i`` is
  at ``(-l, 0, 0)`` in ``S_i``; ``2 l`` is the joint pitch (one body plus one U-joint).
* The head frame ``H`` is ``S_0``. The world frame ``W`` has ``+z`` up and the ground at ``z = 0``.

Joint angles are *deflections*: ``0`` is straight. Arrays of joint angles have shape ``(..., n - 1, 2)`` with
column ``PITCH = 0`` and column ``YAW = 1``.

* Positive yaw turns the head-side segment to the **left** (counter-clockwise seen from above) relative to the
  tail-side segment; positive pitch raises the head-side segment. Equal positive yaw on every joint curls the body
  to the left, and the robot, driving forward in tunneling mode, turns left about a centre at ``+y`` of the head.
* The rotation of the head-side segment relative to the tail-side one is
  ``R_{i+1, i} = Rz(yaw) @ Ry(-pitch)``: the yaw axis is fixed in the tail-side segment, the pitch axis in the
  U-joint's cross. The joint is singular (gimbal lock) when the head-side axis is perpendicular to the tail-side
  axis, that is when ``cos(pitch) * cos(yaw) = 0``; the robot's range is the hemisphere ``|pitch|, |yaw| <= 90 deg``.

Screws: ``screw_speeds`` are the shell's angular velocity about the segment's own ``+x`` axis (right-hand rule),
in rad/s, shape ``(..., n)``. A screw of handedness ``h = +1`` (right-handed thread) spinning at ``w`` advances
like a nut along ``+x`` at ``h * w * lead / (2 pi)``. Rolling like a wheel with no slip it moves its centre at
``-w * r`` along its ``+y`` axis (a positive spin rolls it to its right).

The paper's planar angle ``theta`` is ``pi`` when straight and the paper's turning radius ``R = l tan(theta / 2)``
is positive for a left turn. We extend it to right turns by sign: ``theta in (0, pi]`` bends left (or is straight),
``theta in [-pi, 0)`` bends right. :func:`planar_from_deflection` and :func:`deflection_from_planar` are the only
conversions; every function says which convention it takes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

PITCH = 0
"""Column of the pitch deflection in a ``(..., n - 1, 2)`` joint-angle array."""
YAW = 1
"""Column of the yaw deflection in a ``(..., n - 1, 2)`` joint-angle array."""

ArrayLike = npt.ArrayLike


def deflection_from_planar(theta: ArrayLike) -> np.ndarray:
    """Paper planar angle ``theta`` (``pi`` = straight, signed by side) to a signed deflection (0 = straight).

    Args:
        theta: paper angle(s) in radians; ``(0, pi]`` bends left, ``[-pi, 0)`` bends right.

    Returns:
        The yaw deflection(s) in radians, in ``(-pi, pi)``: positive bends left. Same shape as ``theta``.
    """
    theta = np.asarray(theta, dtype=float)
    sign = np.where(theta < 0.0, -1.0, 1.0)
    return sign * (np.pi - np.abs(theta))


def planar_from_deflection(deflection: ArrayLike) -> np.ndarray:
    """Signed deflection (0 = straight, positive bends left) to the paper's planar angle ``theta``.

    Args:
        deflection: yaw deflection(s) in radians, ``|deflection| < pi``.

    Returns:
        ``theta`` in radians: ``pi`` for straight, ``(0, pi)`` for a left bend, ``(-pi, 0)`` for a right bend.
    """
    deflection = np.asarray(deflection, dtype=float)
    sign = np.where(deflection < 0.0, -1.0, 1.0)
    return sign * (np.pi - np.abs(deflection))


def rot_x(angle: ArrayLike) -> np.ndarray:
    """Rotation matrices about ``x``; ``angle`` of shape ``(...)`` gives ``(..., 3, 3)``."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(angle: ArrayLike) -> np.ndarray:
    """Rotation matrices about ``y``; ``angle`` of shape ``(...)`` gives ``(..., 3, 3)``."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(angle: ArrayLike) -> np.ndarray:
    """Rotation matrices about ``z``; ``angle`` of shape ``(...)`` gives ``(..., 3, 3)``."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def ujoint_rotation(joint_angles: ArrayLike) -> np.ndarray:
    """Rotation of the head-side segment relative to the tail-side one, ``Rz(yaw) @ Ry(-pitch)``.

    Args:
        joint_angles: ``(..., 2)`` array of ``[pitch, yaw]`` deflections in radians.

    Returns:
        ``(..., 3, 3)`` rotation matrices ``R_tail_head`` (maps head-side vectors into the tail-side frame).
    """
    q = np.asarray(joint_angles, dtype=float)
    pitch, yaw = q[..., PITCH], q[..., YAW]
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    # Rz(yaw) @ Ry(-pitch), written out element by element: far cheaper than stacking or two matmuls.
    out = np.empty((*q.shape[:-1], 3, 3))
    out[..., 0, 0] = cy * cp
    out[..., 0, 1] = -sy
    out[..., 0, 2] = -cy * sp
    out[..., 1, 0] = sy * cp
    out[..., 1, 1] = cy
    out[..., 1, 2] = -sy * sp
    out[..., 2, 0] = sp
    out[..., 2, 1] = 0.0
    out[..., 2, 2] = cp
    return out


def joint_direction(joint_angles: ArrayLike) -> np.ndarray:
    """Unit axis of the head-side segment in the tail-side frame, ``R_tail_head @ x``.

    This is the "joint direction" drawn as a ray inside the joint-limit cones.

    Args:
        joint_angles: ``(..., 2)`` ``[pitch, yaw]`` in radians.

    Returns:
        ``(..., 3)`` unit vectors ``(cos p cos y, sin y cos p, sin p)``.
    """
    q = np.asarray(joint_angles, dtype=float)
    pitch, yaw = q[..., PITCH], q[..., YAW]
    cp = np.cos(pitch)
    return np.stack([np.cos(yaw) * cp, np.sin(yaw) * cp, np.sin(pitch)], -1)


def joint_angles_from_direction(direction: ArrayLike) -> np.ndarray:
    """Inverse of :func:`joint_direction` on the front hemisphere.

    Args:
        direction: ``(..., 3)`` vectors (need not be unit) with a non-negative ``x`` component.

    Returns:
        ``(..., 2)`` ``[pitch, yaw]`` in radians with ``|pitch|, |yaw| <= pi / 2``.
    """
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    pitch = np.arcsin(np.clip(d[..., 2], -1.0, 1.0))
    yaw = np.arctan2(d[..., 1], d[..., 0])
    return np.stack([pitch, yaw], -1)


def wrap_angle(angle: ArrayLike) -> np.ndarray:
    """Wrap angles (radians) to ``(-pi, pi]``."""
    a = np.asarray(angle, dtype=float)
    wrapped = np.mod(a + np.pi, 2.0 * np.pi) - np.pi
    return np.where(wrapped == -np.pi, np.pi, wrapped)
