"""Conversion between a doll U-joint's transform gizmo and its ``[pitch, yaw]`` joint angles.

Where the gizmo sits: the gizmo of doll joint ``k`` is a child of the doll's **head-side** segment ``k`` frame,
placed at the joint centre ``(-l, 0, 0)``. Its local rotation is ``R_head_tail = ujoint_rotation(q)^T``
(:func:`kinematics.ujoint_rotation` gives ``R_tail_head``), so the gizmo's ``+x`` axis lies along the tail-side
segment and turning the gizmo swings the tail side of the doll. The parent frame depends only on the joints on the
head side of ``k``, so it does not move while joint ``k`` is dragged (the doll is rooted at its head, like
:func:`kinematics.forward_kinematics`).

Rotation to angles: a U-joint has two degrees of freedom, the gizmo three. The joint angles are those of the one
U-joint rotation that points the tail-side axis where the gizmo's ``+x`` axis points; any roll of the gizmo about
its own ``+x`` is dropped. From ``R_head_tail = Ry(pitch) Rz(-yaw)``, the tail axis in the head frame is
``c = (cos p cos y, -sin y, -sin p cos y)``, so ``yaw = asin(-c_y)`` and ``pitch = atan2(-c_z, c_x)``.

The server clamps the result into the doll's :class:`kinematics.limits.JointLimitSet` (viser enforces gizmo
limits only in the browser) and snaps the gizmo to the clamped rotation with :func:`joint_angles_to_gizmo_wxyz`.
Quaternions are ``wxyz`` (viser's order). All functions are vectorised over leading axes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import viser.transforms as vtf

from kinematics import PITCH, YAW, ujoint_rotation
from kinematics.limits import JointLimitSet


def joint_angles_to_gizmo_rotation(joint_angles: npt.ArrayLike) -> np.ndarray:
    """``(..., 3, 3)`` gizmo rotations ``R_head_tail`` for ``(..., 2)`` ``[pitch, yaw]`` in radians."""
    return np.swapaxes(ujoint_rotation(joint_angles), -1, -2)


def joint_angles_to_gizmo_wxyz(joint_angles: npt.ArrayLike) -> np.ndarray:
    """``(..., 4)`` gizmo quaternions (wxyz, relative to the head-side segment) for ``(..., 2)`` joint angles."""
    return vtf.SO3.from_matrix(joint_angles_to_gizmo_rotation(joint_angles)).wxyz


def gizmo_rotation_to_joint_angles(rotation: npt.ArrayLike) -> np.ndarray:
    """Joint angles of the U-joint rotation whose tail-side axis matches the gizmo's ``+x`` axis.

    Args:
        rotation: ``(..., 3, 3)`` gizmo rotations relative to the head-side segment (any roll is ignored).

    Returns:
        ``(..., 2)`` ``[pitch, yaw]`` in radians; ``|yaw| <= pi/2``, ``|pitch| <= pi`` (clamp before use).
    """
    r = np.asarray(rotation, dtype=float)
    c = r[..., :, 0]  # the gizmo's +x axis in the head-side frame = the tail-side segment's axis
    c = c / np.linalg.norm(c, axis=-1, keepdims=True)
    yaw = np.arcsin(np.clip(-c[..., 1], -1.0, 1.0))
    pitch = np.arctan2(-c[..., 2], c[..., 0])
    out = np.empty((*c.shape[:-1], 2))
    out[..., PITCH] = pitch
    out[..., YAW] = yaw
    return out


def gizmo_wxyz_to_joint_angles(wxyz: npt.ArrayLike) -> np.ndarray:
    """``(..., 2)`` joint angles (radians) from ``(..., 4)`` gizmo quaternions (wxyz; need not be normalised)."""
    q = np.asarray(wxyz, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return gizmo_rotation_to_joint_angles(vtf.SO3(q).as_matrix())


def clamp_gizmo(wxyz: npt.ArrayLike, limit_set: JointLimitSet) -> tuple[np.ndarray, np.ndarray]:
    """Server-side clamp of a dragged gizmo into a limit set.

    Args:
        wxyz: ``(4,)`` (or ``(..., 4)``) gizmo quaternion as the browser reported it.
        limit_set: the doll's joint-limit set.

    Returns:
        ``(joint_angles, snapped_wxyz)``: the clamped ``[pitch, yaw]`` in radians, inside ``limit_set``, and the
        quaternion that puts the gizmo exactly at that pose (send it back to snap the gizmo).
    """
    q = limit_set.project(gizmo_wxyz_to_joint_angles(wxyz))
    return q, joint_angles_to_gizmo_wxyz(q)
