"""Joint-limit sets of one U-joint in ``(pitch, yaw)`` deflection space (radians).

A :class:`JointLimitSet` wraps a :class:`kinematics.geometry.JointRange` (a box, or the ellipse inscribed in that
box) and answers: is a point inside, the exact Euclidean nearest point of the set, the signed distance to its
boundary, the angle left before the U-joint's singularity, and a sampled boundary for the 3D view's cone mesh.
Every operation is vectorised over leading axes: ``q`` has shape ``(..., 2)`` with columns ``[pitch, yaw]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .conventions import PITCH, YAW, joint_direction
from .geometry import JointRange, SnakeGeometry

ArrayLike = npt.ArrayLike

_ELLIPSE_ITERATIONS = 96
"""At most this many bisection steps of the ellipse projection; each halves the bracket of the Lagrange
multiplier, and the loop stops as soon as every bracket is down to rounding."""


def _nearest_on_ellipse(p: np.ndarray, a: float, b: float) -> np.ndarray:
    """Nearest point on the ellipse ``(x/a)^2 + (y/b)^2 = 1`` to each point ``p (..., 2)`` (centred coordinates).

    The nearest point is ``x_i = a_i^2 p_i / (a_i^2 + t)`` where ``t`` solves
    ``F(t) = sum_i (a_i p_i / (a_i^2 + t))^2 - 1 = 0`` on ``t > -a_min^2``; ``F`` is strictly decreasing there, so
    a bracketed bisection converges for points inside and outside alike (Newton's method crawls away from the
    pole when a point lies almost on the major axis, so it is not used). Points on the major axis (minor-axis
    coordinate 0) have a closed form. Works in the first quadrant with the major axis first, then restores signs.
    """
    swap = b > a
    axes = np.array([b, a]) if swap else np.array([a, b])
    q = p[..., ::-1] if swap else p
    sign = np.where(q < 0.0, -1.0, 1.0)
    z = np.abs(q)
    e0, e1 = float(axes[0]), float(axes[1])
    z0, z1 = z[..., 0], z[..., 1]
    # Bracket: F(lo) >= 0 because its minor-axis term alone is 1 there; F(hi) <= 0 because both denominators
    # are at least |(e0 z0, e1 z1)| there.
    lo = -e1 * e1 + e1 * z1
    hi = np.maximum(np.hypot(e0 * z0, e1 * z1) - e1 * e1, lo)
    for step in range(_ELLIPSE_ITERATIONS):
        mid = 0.5 * (lo + hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = (e0 * z0 / (e0 * e0 + mid)) ** 2 + (e1 * z1 / (e1 * e1 + mid)) ** 2 - 1.0
        positive = f > 0.0
        lo = np.where(positive, mid, lo)
        hi = np.where(positive, hi, mid)
        # Stop once every bracket is down to rounding (about 55 halvings): the remaining steps change nothing.
        if step % 8 == 7 and np.all(hi - lo <= 4e-16 * (1.0 + np.abs(hi))):
            break
    t = 0.5 * (lo + hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = e0 * e0 * z0 / (e0 * e0 + t)
        x1 = e1 * e1 * z1 / (e1 * e1 + t)
    # On the major axis the multiplier sits at the pole -e1^2 and the nearest point leaves the axis.
    on_axis = z1 <= 0.0
    denom = e0 * e0 - e1 * e1
    with np.errstate(divide="ignore", invalid="ignore"):
        xa = np.where(denom > 0.0, e0 * e0 * z0 / denom, np.inf)
    off = on_axis & (xa < e0)
    ax0 = np.where(off, xa, e0)
    ax1 = np.where(off, e1 * np.sqrt(np.clip(1.0 - (ax0 / e0) ** 2, 0.0, None)), 0.0)
    x0 = np.where(on_axis, ax0, x0)
    x1 = np.where(on_axis, ax1, x1)
    out = np.stack([x0, x1], -1) * sign
    return out[..., ::-1] if swap else out


@dataclass(frozen=True)
class JointLimitSet:
    """A convex set of allowed ``[pitch, yaw]`` deflections for every U-joint, in radians.

    Attributes:
        joint_range: the box, or the ellipse inscribed in it, from :class:`kinematics.geometry.JointRange`.
        atol: tolerance in radians for :meth:`contains` (absorbs rounding of projected points).
    """

    joint_range: JointRange
    atol: float = 1e-9

    # ------------------------------------------------------------------------------------ derived values
    @property
    def shape(self) -> str:
        """``"box"`` or ``"ellipse"``."""
        return self.joint_range.shape

    @property
    def lower(self) -> np.ndarray:
        """``(2,)`` ``[pitch_min, yaw_min]`` in radians."""
        return np.array([self.joint_range.pitch_min_rad, self.joint_range.yaw_min_rad])

    @property
    def upper(self) -> np.ndarray:
        """``(2,)`` ``[pitch_max, yaw_max]`` in radians."""
        return np.array([self.joint_range.pitch_max_rad, self.joint_range.yaw_max_rad])

    @property
    def centre(self) -> np.ndarray:
        """``(2,)`` centre of the box/ellipse in radians."""
        return 0.5 * (self.lower + self.upper)

    @property
    def half_widths(self) -> np.ndarray:
        """``(2,)`` half-widths (ellipse semi-axes) in radians, ``[pitch, yaw]``."""
        return 0.5 * (self.upper - self.lower)

    # ------------------------------------------------------------------------------------------ queries
    def contains(self, q: ArrayLike) -> np.ndarray:
        """Whether each joint angle lies in the set (boundary included, within :attr:`atol`).

        Args:
            q: ``(..., 2)`` ``[pitch, yaw]`` deflections in radians.

        Returns:
            ``(...)`` bool array.
        """
        q = np.asarray(q, dtype=float)
        if self.shape == "box":
            return np.all((q >= self.lower - self.atol) & (q <= self.upper + self.atol), axis=-1)
        u = (q - self.centre) / self.half_widths
        return np.hypot(u[..., 0], u[..., 1]) <= 1.0 + self.atol / float(np.min(self.half_widths))

    def project(self, q: ArrayLike) -> np.ndarray:
        """The Euclidean nearest point of the set to each joint angle (points inside are returned unchanged).

        Args:
            q: ``(..., 2)`` ``[pitch, yaw]`` in radians; non-finite values raise.

        Returns:
            ``(..., 2)`` projected angles in radians.

        Raises:
            ValueError: ``q`` has a NaN or infinite entry, or its last axis is not 2.
        """
        q = self._check(q)
        if self.shape == "box":
            return np.clip(q, self.lower, self.upper)
        inside = self._ellipse_level(q) <= 1.0
        out = np.array(q, dtype=float, copy=True)
        if inside.all():  # the common case on the control tick: nothing to project
            return out
        outside = ~inside
        out[outside] = self.centre + _nearest_on_ellipse(q[outside] - self.centre, *self.half_widths)
        return out

    def distance_to_boundary(self, q: ArrayLike) -> np.ndarray:
        """Signed Euclidean distance to the set's boundary in radians: positive inside, negative outside.

        Args:
            q: ``(..., 2)`` ``[pitch, yaw]`` in radians.

        Returns:
            ``(...)`` distances in radians.
        """
        q = self._check(q)
        if self.shape == "box":
            margin = np.minimum(q - self.lower, self.upper - q)  # (..., 2)
            inside = np.all(margin >= 0.0, axis=-1)
            outside_dist = np.linalg.norm(q - np.clip(q, self.lower, self.upper), axis=-1)
            return np.where(inside, np.min(margin, axis=-1), -outside_dist)
        nearest = self.centre + _nearest_on_ellipse(q - self.centre, *self.half_widths)
        dist = np.linalg.norm(q - nearest, axis=-1)
        return np.where(self._ellipse_level(q) <= 1.0, dist, -dist)

    @staticmethod
    def distance_to_singularity(q: ArrayLike) -> np.ndarray:
        """Angle left before the head-side axis is perpendicular to the tail side, ``pi/2 - arccos(cos p cos y)``.

        Args:
            q: ``(..., 2)`` ``[pitch, yaw]`` in radians.

        Returns:
            ``(...)`` radians: ``pi/2`` when straight, 0 at the singularity, negative beyond it.
        """
        q = np.asarray(q, dtype=float)
        c = np.clip(np.cos(q[..., PITCH]) * np.cos(q[..., YAW]), -1.0, 1.0)
        return np.pi / 2 - np.arccos(c)

    def boundary(self, samples: int = 64) -> np.ndarray:
        """Points on the boundary, counter-clockwise in the ``(pitch, yaw)`` plane, not repeating the first.

        A box includes its four corners and spreads the rest along its sides by length; an ellipse is sampled
        uniformly in its parametric angle.

        Args:
            samples: number of points ``k >= 4``.

        Returns:
            ``(k, 2)`` ``[pitch, yaw]`` in radians.
        """
        k = int(samples)
        if k < 4:
            raise ValueError(f"samples must be at least 4, got {samples!r}")
        c, h = self.centre, self.half_widths
        if self.shape == "ellipse":
            t = 2.0 * np.pi * np.arange(k) / k
            return c + h * np.stack([np.cos(t), np.sin(t)], -1)
        lo, hi = self.lower, self.upper
        corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
        lengths = np.linalg.norm(np.roll(corners, -1, axis=0) - corners, axis=1)
        counts = 1 + np.floor((k - 4) * lengths / lengths.sum()).astype(int)
        counts[np.argmax(lengths)] += k - int(counts.sum())
        pieces = []
        for i in range(4):  # four sides, not a hot path
            f = np.arange(counts[i])[:, None] / counts[i]
            pieces.append(corners[i] + f * (corners[(i + 1) % 4] - corners[i]))
        return np.concatenate(pieces, axis=0)

    def boundary_directions(self, samples: int = 64) -> np.ndarray:
        """Unit head-side axes along the boundary, in the tail-side frame (rays of the 3D limit cone).

        Args:
            samples: number of points ``k >= 4``.

        Returns:
            ``(k, 3)`` unit vectors ``joint_direction(boundary(samples))``.
        """
        return joint_direction(self.boundary(samples))

    # ------------------------------------------------------------------------------------------ private
    def _ellipse_level(self, q: np.ndarray) -> np.ndarray:
        u = (q - self.centre) / self.half_widths
        return u[..., 0] ** 2 + u[..., 1] ** 2

    @staticmethod
    def _check(q: ArrayLike) -> np.ndarray:
        arr = np.asarray(q, dtype=float)
        if arr.ndim < 1 or arr.shape[-1] != 2:
            raise ValueError(f"joint angles must have shape (..., 2), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("joint angles must be finite numbers (radians)")
        return arr


def robot_limit_set(geometry: SnakeGeometry) -> JointLimitSet:
    """The robot's joint range (the hemisphere box of +-90 deg on the prototype)."""
    return JointLimitSet(geometry.robot_limits)


def doll_limit_set(geometry: SnakeGeometry) -> JointLimitSet:
    """The Voodoo Doll's joint range (the +-75 deg ellipse on the prototype), a subset of the robot's."""
    return JointLimitSet(geometry.doll_limits)


def project_joint_angles(joint_angles: ArrayLike, limit_set: JointLimitSet) -> np.ndarray:
    """Project every joint of one or many snakes onto a limit set (the same set for every joint).

    Args:
        joint_angles: ``(..., n - 1, 2)`` ``[pitch, yaw]`` deflections in radians.
        limit_set: the set to project onto.

    Returns:
        ``(..., n - 1, 2)`` projected deflections in radians.
    """
    return limit_set.project(joint_angles)


__all__ = [
    "JointLimitSet",
    "doll_limit_set",
    "project_joint_angles",
    "robot_limit_set",
]
