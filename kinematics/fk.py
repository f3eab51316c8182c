"""Forward kinematics of a pitch-yaw U-joint snake in 3D, vectorised over segments and batches.

Conventions are those of :mod:`kinematics.conventions`: segment 0 is the head, joint ``k`` joins segments ``k``
and ``k + 1``, and the head-side segment sits at ``R_{k+1,k} = Rz(yaw) Ry(-pitch)`` relative to the tail side.

The chain is rooted at the head: the base pose is ``T_world_head``, the pose of the head segment's centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class SnakePoses:
    """Poses of every segment and joint of one snake or a batch of snakes, in the base's frame.

    Attributes:
        segment_positions: ``(..., n, 3)`` centres of the screw bodies, metres.
        segment_rotations: ``(..., n, 3, 3)`` ``R_base_segment``; column 0 is the body's forward axis.
        joint_positions: ``(..., n - 1, 3)`` centres of the U-joints.
        joint_rotations: ``(..., n - 1, 3, 3)`` joint frames, oriented as the **tail-side** segment (the frame in
            which the joint's yaw axis is ``z``; the joint-limit cones are drawn in it).
    """

    segment_positions: np.ndarray
    segment_rotations: np.ndarray
    joint_positions: np.ndarray
    joint_rotations: np.ndarray

    @property
    def segment_axes(self) -> np.ndarray:
        """``(..., n, 3)`` unit forward axes of the segments."""
        return self.segment_rotations[..., :, 0]

    def segment_transforms(self) -> np.ndarray:
        """``(..., n, 4, 4)`` homogeneous ``T_base_segment``."""
        shape = self.segment_positions.shape[:-1]
        out = np.zeros((*shape, 4, 4))
        out[..., :3, :3] = self.segment_rotations
        out[..., :3, 3] = self.segment_positions
        out[..., 3, 3] = 1.0
        return out


_EYE3 = np.eye(3)
_EYE3.setflags(write=False)
# R_tail_head = Rz(yaw) Ry(-pitch) (conventions.ujoint_rotation); its transpose, flattened row-major, is
#   [cy cp, sy cp, sp, -sy, cy, 0, -cy sp, -sy sp, cp] = sign * trig[left] * trig[right]
# over trig = [cp, cy, sp, sy, 1, 0]
_RT_LEFT = np.array([1, 3, 2, 3, 1, 5, 1, 3, 0])
_RT_RIGHT = np.array([0, 0, 4, 4, 4, 4, 2, 2, 4])
_RT_SIGN = np.array([1.0, 1.0, 1.0, -1.0, 1.0, 1.0, -1.0, -1.0, 1.0])


def forward_kinematics(
    joint_angles: npt.ArrayLike,
    half_pitch_m: float,
    base_rotation: npt.ArrayLike | None = None,
    base_position: npt.ArrayLike | None = None,
) -> SnakePoses:
    """Poses of all segments and joints from the head's pose and the joint deflections.

    Args:
        joint_angles: ``(..., n - 1, 2)`` ``[pitch, yaw]`` deflections in radians (``n >= 2``).
        half_pitch_m: ``l``, body centre to joint centre, metres.
        base_rotation: ``(..., 3, 3)`` or ``(3, 3)`` ``R_world_head``; identity if omitted.
        base_position: ``(..., 3)`` or ``(3,)`` head centre in the world; the origin if omitted.

    Returns:
        :class:`SnakePoses` in the world frame (or the head frame when no base is given).
    """
    q = np.asarray(joint_angles, dtype=float)
    if q.ndim < 2 or q.shape[-1] != 2:
        raise ValueError(f"joint_angles must have shape (..., n - 1, 2), got {q.shape}")
    batch = q.shape[:-2]
    m = q.shape[-2]
    l = float(half_pitch_m)
    # Segment k's orientation is R_world_head @ r_0 @ r_1 ... @ r_{k-1} with r_j = R_head_tail of joint j
    # (the transpose of R_tail_head). The prefix products come from a Hillis-Steele scan: log2(n) batched
    # matmuls instead of n sequential ones.
    prefix = np.empty((*batch, m + 1, 3, 3))
    prefix[..., 0, :, :] = _EYE3
    # r_j = ujoint_rotation(q_j).T, written straight into place: products of gathered [cos, sin, 1, 0] columns
    # (element by element the same arithmetic as conventions.ujoint_rotation, far fewer numpy calls)
    trig = np.empty((*batch, m, 6))
    np.cos(q, out=trig[..., 0:2])  # cos pitch, cos yaw
    np.sin(q, out=trig[..., 2:4])  # sin pitch, sin yaw
    trig[..., 4] = 1.0
    trig[..., 5] = 0.0
    np.multiply(trig[..., _RT_LEFT] * _RT_SIGN, trig[..., _RT_RIGHT], out=prefix[..., 1:, :, :].reshape(*batch, m, 9))
    step = 1
    while step <= m:
        prefix[..., step:, :, :] = prefix[..., :-step, :, :] @ prefix[..., step:, :, :]
        step *= 2
    rots = prefix if base_rotation is None else np.asarray(base_rotation, dtype=float)[..., None, :, :] @ prefix
    axes = rots[..., :, 0]  # (..., n, 3) forward axes
    # Centre i+1 = centre i - l axis_i - l axis_{i+1}; joint k = centre k - l axis_k.
    steps = -l * (axes[..., :-1, :] + axes[..., 1:, :])
    positions = np.empty((*batch, m + 1, 3))
    positions[..., 0, :] = 0.0 if base_position is None else np.asarray(base_position, dtype=float)
    positions[..., 1:, :] = positions[..., :1, :] + np.cumsum(steps, axis=-2)
    joints = positions[..., :-1, :] - l * axes[..., :-1, :]
    return SnakePoses(
        segment_positions=positions,
        segment_rotations=rots,
        joint_positions=joints,
        joint_rotations=rots[..., 1:, :, :],
    )


def planar_pose_to_rotation(heading: npt.ArrayLike) -> np.ndarray:
    """``(..., 3, 3)`` rotation about world ``z`` for a planar heading in radians (0 = world ``+x``)."""
    h = np.asarray(heading, dtype=float)
    c, s = np.cos(h), np.sin(h)
    o, z = np.ones_like(h), np.zeros_like(h)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)
