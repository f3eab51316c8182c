"""Joint-limit sets: exact projection (property tests), signed distances, singularity margin, sampled boundary."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinematics as K
from kinematics.limits import JointLimitSet

HALF_PI = math.pi / 2


@st.composite
def limit_sets(draw) -> JointLimitSet:
    lo_p = draw(st.floats(-HALF_PI, HALF_PI - 0.05))
    hi_p = draw(st.floats(lo_p + 0.05, HALF_PI))
    lo_y = draw(st.floats(-HALF_PI, HALF_PI - 0.05))
    hi_y = draw(st.floats(lo_y + 0.05, HALF_PI))
    shape = draw(st.sampled_from(["box", "ellipse"]))
    return JointLimitSet(K.JointRange(lo_p, hi_p, lo_y, hi_y, shape))


points = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))


def _samples_of(limit_set: JointLimitSet, rng: np.random.Generator) -> np.ndarray:
    """Points of the set: a dense boundary plus random interior points (rejection from the bounding box)."""
    inner = rng.uniform(limit_set.lower, limit_set.upper, (4000, 2))
    inner = inner[limit_set.contains(inner)]
    return np.concatenate([limit_set.boundary(2048), inner], axis=0)


@settings(max_examples=150, deadline=None)
@given(limit_set=limit_sets(), p=points)
def test_projection_is_idempotent_inside_and_nearest(limit_set: JointLimitSet, p: tuple[float, float]) -> None:
    q = np.asarray(p)
    proj = limit_set.project(q)
    assert limit_set.contains(proj)
    np.testing.assert_allclose(limit_set.project(proj), proj, atol=1e-12)
    if limit_set.contains(q):  # inside (up to the set's rounding tolerance): unchanged up to that tolerance
        np.testing.assert_allclose(proj, q, atol=limit_set.atol + 1e-12)
    nearest = np.linalg.norm(q - proj)
    sampled = np.linalg.norm(_samples_of(limit_set, np.random.default_rng(0)) - q, axis=1)
    assert sampled.min() >= nearest - 1e-9


@settings(max_examples=150, deadline=None)
@given(limit_set=limit_sets(), p=points)
def test_distance_signs(limit_set: JointLimitSet, p: tuple[float, float]) -> None:
    q = np.asarray(p)
    d = float(limit_set.distance_to_boundary(q))
    inside = bool(limit_set.contains(q))
    if inside:
        assert d >= -1e-9
    else:
        assert d < 0
        assert -d == pytest.approx(np.linalg.norm(q - limit_set.project(q)), abs=1e-9)
    # The boundary is at |d| from q, and no sampled boundary point is nearer.
    boundary = limit_set.boundary(2048)
    gaps = np.linalg.norm(boundary - q, axis=1)
    assert gaps.min() >= abs(d) - 1e-9
    assert gaps.min() <= abs(d) + 5e-3  # and a sampled boundary point is (nearly) that close


def test_inside_distance_is_nearest_boundary() -> None:
    box = JointLimitSet(K.JointRange(-1.0, 1.0, -0.5, 0.8, "box"))
    assert box.distance_to_boundary([0.2, 0.0]) == pytest.approx(0.5)
    assert box.distance_to_boundary([0.9, 0.0]) == pytest.approx(0.1)
    assert box.distance_to_boundary([2.0, 1.8]) == pytest.approx(-math.hypot(1.0, 1.0))
    ellipse = JointLimitSet(K.JointRange(-1.0, 1.0, -0.5, 0.5, "ellipse"))
    # At the centre the nearest boundary points are the minor-axis ends.
    assert ellipse.distance_to_boundary([0.0, 0.0]) == pytest.approx(0.5)
    assert ellipse.distance_to_boundary([2.0, 0.0]) == pytest.approx(-1.0)
    # On the major axis, inside: the nearest point leaves the axis (x = a^2 p / (a^2 - b^2)).
    nearest = ellipse.project([1.5, 0.0])
    np.testing.assert_allclose(nearest, [1.0, 0.0])
    d = float(ellipse.distance_to_boundary([0.6, 0.0]))
    x = 0.6 / (1 - 0.25)
    assert d == pytest.approx(math.hypot(0.6 - x, 0.5 * math.sqrt(1 - x * x)), rel=1e-9)


def test_vectorised_shapes() -> None:
    s = K.doll_limit_set(K.PAPER_ROBOT)
    q = np.random.default_rng(1).uniform(-2, 2, (5, 3, 2))
    assert s.contains(q).shape == (5, 3)
    assert s.project(q).shape == (5, 3, 2)
    assert s.distance_to_boundary(q).shape == (5, 3)
    assert s.distance_to_singularity(q).shape == (5, 3)
    one_by_one = np.array([s.project(p) for p in q.reshape(-1, 2)]).reshape(q.shape)
    np.testing.assert_allclose(s.project(q), one_by_one, atol=1e-15)
    np.testing.assert_allclose(K.project_joint_angles(q, s), s.project(q))
    with pytest.raises(ValueError, match="finite"):
        s.project([np.nan, 0.0])
    with pytest.raises(ValueError, match="shape"):
        s.project([0.0, 0.0, 0.0])


def test_robot_and_doll_sets() -> None:
    robot = K.robot_limit_set(K.PAPER_ROBOT)
    doll = K.doll_limit_set(K.PAPER_ROBOT)
    assert robot.shape == "box" and doll.shape == "ellipse"
    assert robot.contains([HALF_PI, -HALF_PI]) and not robot.contains([HALF_PI + 0.01, 0.0])
    a = math.radians(75)
    assert doll.contains([a, 0.0]) and doll.contains([0.0, -a]) and not doll.contains([0.7 * a, 0.75 * a])
    # The doll's boundary lies inside the robot's set.
    assert np.all(robot.contains(doll.boundary(256)))


def test_distance_to_singularity() -> None:
    f = JointLimitSet.distance_to_singularity
    assert f([0.0, 0.0]) == pytest.approx(HALF_PI)
    assert f([HALF_PI, 0.0]) == pytest.approx(0.0, abs=1e-12)
    assert f([0.0, -HALF_PI]) == pytest.approx(0.0, abs=1e-12)
    assert f([math.pi / 3, 0.0]) == pytest.approx(math.pi / 6)
    # The margin is the angle between the head-side axis and the tail-side normal plane.
    q = np.array([0.4, -0.7])
    axis = K.joint_direction(q)
    assert f(q) == pytest.approx(HALF_PI - math.acos(axis[0]))
    assert f([2.0, 0.0]) < 0


@pytest.mark.parametrize("shape", ["box", "ellipse"])
def test_boundary_samples(shape: str) -> None:
    s = JointLimitSet(K.JointRange(-1.2, 1.0, -0.6, 1.5, shape))
    b = s.boundary(64)
    assert b.shape == (64, 2)
    np.testing.assert_allclose(s.distance_to_boundary(b), 0.0, atol=1e-9)
    assert len(np.unique(np.round(b, 12), axis=0)) == 64
    # Counter-clockwise: positive signed area.
    x, y = b[:, 0], b[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    if shape == "box":
        for corner in ([-1.2, -0.6], [1.0, -0.6], [1.0, 1.5], [-1.2, 1.5]):
            assert np.min(np.linalg.norm(b - corner, axis=1)) < 1e-12
    d = s.boundary_directions(64)
    assert d.shape == (64, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    np.testing.assert_allclose(d, K.joint_direction(b))
    with pytest.raises(ValueError, match="at least 4"):
        s.boundary(3)


def test_projection_of_far_points_onto_a_circle() -> None:
    circle = JointLimitSet(K.JointRange(-1.0, 1.0, -1.0, 1.0, "ellipse"))
    rng = np.random.default_rng(2)
    q = rng.normal(size=(200, 2)) * 3
    expected = np.where(
        (np.linalg.norm(q, axis=1) > 1)[:, None], q / np.linalg.norm(q, axis=1, keepdims=True), q
    )
    np.testing.assert_allclose(circle.project(q), expected, atol=1e-12)
