"""Forward kinematics: known shapes, batching, rigid change of base pose, and the finite-difference helpers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from kinematics_fd import fk_axial_radial_fd, fk_planar_velocities_fd

import kinematics as K
from kinematics.conventions import rot_x, rot_y, rot_z

L = 0.182


def test_straight_snake() -> None:
    poses = K.forward_kinematics(np.zeros((5, 2)), L)
    expected = np.stack([-2 * L * np.arange(6), np.zeros(6), np.zeros(6)], -1)
    np.testing.assert_allclose(poses.segment_positions, expected, atol=1e-15)
    np.testing.assert_allclose(poses.segment_rotations, np.broadcast_to(np.eye(3), (6, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(poses.joint_positions[:, 0], -L - 2 * L * np.arange(5), atol=1e-15)
    assert poses.segment_transforms().shape == (6, 4, 4)


def test_yaw_90_left() -> None:
    # Head side yawed 90 deg left of the tail side: the tail points to the head's right (-y) and lies behind-left.
    poses = K.forward_kinematics([[0.0, math.pi / 2]], L)
    np.testing.assert_allclose(poses.segment_positions[1], [-L, L, 0.0], atol=1e-15)
    np.testing.assert_allclose(poses.segment_axes[1], [0.0, -1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(poses.joint_positions[0], [-L, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(poses.joint_rotations[0], rot_z(-math.pi / 2), atol=1e-15)


def test_pitch_90_up() -> None:
    # Head side raised 90 deg: seen from the head, the tail's forward axis is the head's -z.
    poses = K.forward_kinematics([[math.pi / 2, 0.0]], L)
    np.testing.assert_allclose(poses.segment_axes[1], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(poses.segment_positions[1], [-L, 0.0, L], atol=1e-15)


def test_square_of_four_yaw_90() -> None:
    # Three 90 deg left bends fold four segments into a square of side 2 l (the joints are its corners).
    poses = K.forward_kinematics(np.tile([0.0, math.pi / 2], (3, 1)), L)
    expected = np.array([[0, 0], [-L, L], [0, 2 * L], [L, L]])
    np.testing.assert_allclose(poses.segment_positions[:, :2], expected, atol=1e-15)


def test_links_keep_their_length() -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(-1.5, 1.5, (20, 9, 2))
    poses = K.forward_kinematics(q, L)
    # Centre to joint to next centre is l each way.
    d1 = np.linalg.norm(poses.segment_positions[..., :-1, :] - poses.joint_positions, axis=-1)
    d2 = np.linalg.norm(poses.segment_positions[..., 1:, :] - poses.joint_positions, axis=-1)
    np.testing.assert_allclose(d1, L, rtol=1e-12)
    np.testing.assert_allclose(d2, L, rtol=1e-12)
    r = poses.segment_rotations
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-12)


def test_relative_rotation_is_the_ujoint() -> None:
    rng = np.random.default_rng(4)
    q = rng.uniform(-1.5, 1.5, (6, 2))
    r = K.forward_kinematics(q, L).segment_rotations
    for k in range(6):
        r_tail_head = r[k + 1].T @ r[k]
        expected = rot_z(q[k, 1]) @ rot_y(-q[k, 0])
        np.testing.assert_allclose(r_tail_head, expected, atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 14, 64])
def test_batch_equals_loop(n: int) -> None:
    rng = np.random.default_rng(n)
    q = rng.uniform(-1.5, 1.5, (4, 3, n - 1, 2))
    batch = K.forward_kinematics(q, L)
    for idx in np.ndindex(4, 3):
        one = K.forward_kinematics(q[idx], L)
        np.testing.assert_allclose(batch.segment_positions[idx], one.segment_positions, atol=1e-12)
        np.testing.assert_allclose(batch.segment_rotations[idx], one.segment_rotations, atol=1e-12)
        np.testing.assert_allclose(batch.joint_positions[idx], one.joint_positions, atol=1e-12)


def test_bad_shape() -> None:
    with pytest.raises(ValueError, match=r"\(\.\.\., n - 1, 2\)"):
        K.forward_kinematics(np.zeros((3, 3)), L)


angles = st.floats(-math.pi, math.pi, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 12),
    seed=st.integers(0, 2**32 - 1),
    roll=angles,
    pitch=angles,
    yaw=angles,
    position=st.tuples(*[st.floats(-5, 5, allow_nan=False)] * 3),
)
def test_rigid_change_of_base_commutes(n: int, seed: int, roll: float, pitch: float, yaw: float, position) -> None:
    q = np.random.default_rng(seed).uniform(-math.pi / 2, math.pi / 2, (n - 1, 2))
    base_r = rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)
    base_p = np.asarray(position)
    local = K.forward_kinematics(q, L)
    world = K.forward_kinematics(q, L, base_r, base_p)
    np.testing.assert_allclose(world.segment_positions, local.segment_positions @ base_r.T + base_p, atol=1e-9)
    np.testing.assert_allclose(world.joint_positions, local.joint_positions @ base_r.T + base_p, atol=1e-9)
    np.testing.assert_allclose(world.segment_rotations, base_r @ local.segment_rotations, atol=1e-12)
    np.testing.assert_allclose(world.joint_rotations, base_r @ local.joint_rotations, atol=1e-12)


def test_batched_base_pose() -> None:
    rng = np.random.default_rng(5)
    q = rng.uniform(-1, 1, (8, 4, 2))
    heading = rng.uniform(-3, 3, 8)
    base_r = K.planar_pose_to_rotation(heading)
    base_p = rng.normal(size=(8, 3))
    world = K.forward_kinematics(q, L, base_r, base_p)
    for b in range(8):
        one = K.forward_kinematics(q[b], L, base_r[b], base_p[b])
        np.testing.assert_allclose(world.segment_positions[b], one.segment_positions, atol=1e-12)


# ------------------------------------------------------------------------------------- the FD helpers
def test_fd_helper_rigid_motion() -> None:
    # With joints held, each centre moves as a rigid-body point: v = v0 + wz * z x p.
    rng = np.random.default_rng(6)
    q = np.zeros((5, 2))
    q[:, 1] = rng.uniform(-1, 1, 5)
    twist = np.array([0.3, -0.1, 0.7])
    v = fk_planar_velocities_fd(q, L, twist)
    p = K.forward_kinematics(q, L).segment_positions
    expected = np.stack([twist[0] - twist[2] * p[:, 1], twist[1] + twist[2] * p[:, 0], np.zeros(6)], -1)
    np.testing.assert_allclose(v, expected, atol=1e-8)


def test_fd_helper_straight_snake_axial() -> None:
    # A straight snake driven forward: every segment moves axially at the head's speed, nothing radially.
    ar = fk_axial_radial_fd(np.zeros((3, 2)), L, np.array([0.25, 0.0, 0.0]))
    np.testing.assert_allclose(ar, np.tile([0.25, 0.0], (4, 1)), atol=1e-9)
    # A joint rate alone swings the segments behind it sideways (radially), not axially, at first order.
    rates = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    ar = fk_axial_radial_fd(np.zeros((3, 2)), L, np.zeros(3), rates)
    np.testing.assert_allclose(ar[:, 0], 0.0, atol=1e-8)
    # Segment 1 rotates by -1 rad/s about joint 0 at distance l: radial velocity +l; segment 2 at 3 l: +3 l.
    np.testing.assert_allclose(ar[1:, 1], [L, 3 * L, 5 * L], rtol=1e-6)
