"""Finite-difference helpers over forward kinematics, shared by the kinematics tests (not a test module).

They compute segment velocities by moving the head rigidly along a planar twist and the joints along their rates,
then differencing FK positions: an independent check on every closed-form or solved velocity.
"""

from __future__ import annotations

import numpy as np

from kinematics import forward_kinematics
from kinematics.conventions import rot_z


def fk_planar_velocities_fd(
    joint_angles: np.ndarray,
    half_pitch_m: float,
    twist: np.ndarray,
    joint_rates: np.ndarray | None = None,
    step: float = 1e-6,
) -> np.ndarray:
    """``(n, 3)`` segment-centre velocities (head frame at t = 0) by central differences of FK.

    The head moves with the planar twist ``(vx, vy, wz)`` (expressed in the head frame at t = 0) and the joints
    with ``joint_rates`` ``(n - 1, 2)`` rad/s.
    """
    q = np.asarray(joint_angles, dtype=float)
    rates = np.zeros_like(q) if joint_rates is None else np.asarray(joint_rates, dtype=float)
    vx, vy, wz = np.asarray(twist, dtype=float)

    def at(t: float) -> np.ndarray:
        # Exact rigid motion of the head frame for time t under a constant body twist (integrated in closed form
        # is not needed for a central difference: second-order terms cancel).
        rotation = rot_z(wz * t)
        position = np.array([vx * t, vy * t, 0.0])
        return forward_kinematics(q + rates * t, half_pitch_m, rotation, position).segment_positions

    return (at(step) - at(-step)) / (2.0 * step)


def fk_axial_radial_fd(
    joint_angles: np.ndarray,
    half_pitch_m: float,
    twist: np.ndarray,
    joint_rates: np.ndarray | None = None,
) -> np.ndarray:
    """``(n, 2)`` ``[axial, radial]`` velocities of the segments by finite differences of FK (planar configs)."""
    v = fk_planar_velocities_fd(joint_angles, half_pitch_m, twist, joint_rates)
    rots = forward_kinematics(np.asarray(joint_angles, dtype=float), half_pitch_m).segment_rotations
    axial = np.einsum("ni,ni->n", v, rots[:, :, 0])
    radial = np.einsum("ni,ni->n", v, rots[:, :, 1])
    return np.stack([axial, radial], -1)


def normals_intersection(positions: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Least-squares intersection of the lines through each planar ``position`` perpendicular to its ``axis``.

    Each normal line is ``{p : axis . (p - position) = 0}``; stacking them gives ``A p = b``.
    """
    a = np.asarray(axes, dtype=float)
    b = np.einsum("ni,ni->n", a, np.asarray(positions, dtype=float))
    point, *_ = np.linalg.lstsq(a, b, rcond=None)
    return point
