"""Gizmo <-> joint-angle conversion: round trip, roll is ignored, clamp into the doll's limits."""

from __future__ import annotations

import numpy as np
import viser.transforms as vtf
from hypothesis import given, settings
from hypothesis import strategies as st

from app.view.gizmo import (
    clamp_gizmo,
    gizmo_rotation_to_joint_angles,
    gizmo_wxyz_to_joint_angles,
    joint_angles_to_gizmo_rotation,
    joint_angles_to_gizmo_wxyz,
)
from kinematics import PAPER_ROBOT, ujoint_rotation
from kinematics.limits import doll_limit_set

ANGLE = st.floats(min_value=-1.5, max_value=1.5, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(pitch=ANGLE, yaw=ANGLE)
def test_round_trip(pitch: float, yaw: float) -> None:
    q = np.array([pitch, yaw])
    back = gizmo_wxyz_to_joint_angles(joint_angles_to_gizmo_wxyz(q))
    np.testing.assert_allclose(back, q, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(pitch=ANGLE, yaw=ANGLE, roll=st.floats(min_value=-3.0, max_value=3.0))
def test_roll_about_the_tail_axis_is_dropped(pitch: float, yaw: float, roll: float) -> None:
    r = joint_angles_to_gizmo_rotation(np.array([pitch, yaw])) @ vtf.SO3.from_x_radians(roll).as_matrix()
    np.testing.assert_allclose(gizmo_rotation_to_joint_angles(r), [pitch, yaw], atol=1e-9)


def test_gizmo_is_the_inverse_ujoint_rotation() -> None:
    q = np.array([[0.3, -0.4], [-0.2, 0.9]])
    np.testing.assert_allclose(joint_angles_to_gizmo_rotation(q), np.swapaxes(ujoint_rotation(q), -1, -2))


@settings(max_examples=200, deadline=None)
@given(wxyz=st.lists(st.floats(min_value=-1, max_value=1), min_size=4, max_size=4))
def test_clamp_lands_inside_the_doll_limits_and_snaps_consistently(wxyz: list[float]) -> None:
    w = np.asarray(wxyz)
    if np.linalg.norm(w) < 1e-3:
        w = np.array([1.0, 0.0, 0.0, 0.0])
    limits = doll_limit_set(PAPER_ROBOT)
    q, snapped = clamp_gizmo(w, limits)
    assert bool(limits.contains(q))
    np.testing.assert_allclose(gizmo_wxyz_to_joint_angles(snapped), q, atol=1e-7)
