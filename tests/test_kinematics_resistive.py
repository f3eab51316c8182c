"""The shared resistive solver: optimality, exactness on consistent wishes, batching and extra rates."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kinematics.resistive import instantaneous_centre, solve_planar_twist


def _random_problem(rng: np.random.Generator, n: int, k: int = 0):
    positions = rng.normal(scale=0.4, size=(n, 2))
    angles = rng.uniform(-np.pi, np.pi, size=n)
    axes = np.stack([np.cos(angles), np.sin(angles)], -1)
    desired_a = rng.normal(scale=0.2, size=n)
    desired_n = rng.normal(scale=0.2, size=n)
    w_a = rng.uniform(0.1, 2.0, size=n)
    w_n = rng.uniform(0.1, 50.0, size=n)
    jac = rng.normal(size=(n, 2, k)) if k else None
    return positions, axes, desired_a, desired_n, w_a, w_n, jac


def _cost(u, positions, axes, desired_a, desired_n, w_a, w_n, jac=None, damping=0.0):
    vx, vy, wz = u[:3]
    vel = np.stack([vx - wz * positions[:, 1], vy + wz * positions[:, 0]], -1)
    if jac is not None:
        vel = vel + jac @ u[3:]
    normals = np.stack([-axes[:, 1], axes[:, 0]], -1)
    ra = np.sum(axes * vel, -1) - desired_a
    rn = np.sum(normals * vel, -1) - desired_n
    return np.sum(w_a * ra**2 + w_n * rn**2) + damping * np.sum(u[3:] ** 2)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 20), k=st.integers(0, 3))
def test_solution_is_the_least_squares_minimum(seed: int, n: int, k: int) -> None:
    rng = np.random.default_rng(seed)
    positions, axes, da, dn, wa, wn, jac = _random_problem(rng, n, k)
    damping = 0.05 if k else 0.0
    sol = solve_planar_twist(positions, axes, da, dn, wa, wn, extra_jacobian=jac, extra_damping=damping)
    u = np.concatenate([sol.twist, sol.extra_rates])
    best = _cost(u, positions, axes, da, dn, wa, wn, jac, damping)
    assert sol.residual == pytest.approx(_cost(u, positions, axes, da, dn, wa, wn, jac), rel=1e-6, abs=1e-12)
    # No perturbation of the unknowns does better (up to the tiny regularisation).
    for _ in range(20):
        trial = u + rng.normal(scale=1e-3, size=u.shape)
        assert _cost(trial, positions, axes, da, dn, wa, wn, jac, damping) >= best - 1e-9


def test_consistent_wishes_are_met_exactly() -> None:
    rng = np.random.default_rng(7)
    positions, axes, _, _, wa, wn, _ = _random_problem(rng, 6)
    twist = np.array([0.12, -0.05, 0.3])
    vel = np.stack([twist[0] - twist[2] * positions[:, 1], twist[1] + twist[2] * positions[:, 0]], -1)
    da = np.sum(axes * vel, -1)
    dn = np.sum(np.stack([-axes[:, 1], axes[:, 0]], -1) * vel, -1)
    sol = solve_planar_twist(positions, axes, da, dn, wa, wn)
    np.testing.assert_allclose(sol.twist, twist, atol=1e-7)
    np.testing.assert_allclose(sol.segment_velocities, vel, atol=1e-7)
    assert sol.residual < 1e-12


def test_base_velocities_shift_the_wishes() -> None:
    rng = np.random.default_rng(3)
    positions, axes, da, dn, wa, wn, _ = _random_problem(rng, 5)
    base = rng.normal(scale=0.1, size=(5, 2))
    sol = solve_planar_twist(positions, axes, da, dn, wa, wn, base_velocities=base)
    # Brute force: the same problem with the base velocity folded into the wishes.
    normals = np.stack([-axes[:, 1], axes[:, 0]], -1)
    ref = solve_planar_twist(positions, axes, da - np.sum(axes * base, -1), dn - np.sum(normals * base, -1), wa, wn)
    np.testing.assert_allclose(sol.twist, ref.twist, atol=1e-9)
    np.testing.assert_allclose(sol.segment_velocities, ref.segment_velocities + base, atol=1e-9)


def test_batch_equals_loop() -> None:
    rng = np.random.default_rng(11)
    problems = [_random_problem(rng, 7, 2) for _ in range(5)]
    stacked = [np.stack([p[i] for p in problems]) for i in range(7)]
    sol = solve_planar_twist(*stacked[:6], extra_jacobian=stacked[6], extra_damping=0.1)
    for b, p in enumerate(problems):
        one = solve_planar_twist(*p[:6], extra_jacobian=p[6], extra_damping=0.1)
        np.testing.assert_allclose(sol.twist[b], one.twist, atol=1e-10)
        np.testing.assert_allclose(sol.extra_rates[b], one.extra_rates, atol=1e-10)


def test_unconstrained_direction_stays_still() -> None:
    # Parallel segments rolling sideways say nothing about sliding along their axes: the solve picks no sliding.
    positions = np.stack([np.zeros(4), np.linspace(-0.5, 0.5, 4)], -1)
    axes = np.tile([0.0, 1.0], (4, 1))
    sol = solve_planar_twist(positions, axes, np.zeros(4), np.full(4, -0.1), np.zeros(4), np.ones(4))
    np.testing.assert_allclose(sol.twist, [0.1, 0.0, 0.0], atol=1e-6)


@pytest.mark.parametrize(
    ("twist", "icr", "radius"),
    [
        ((0.2, 0.0, 0.4), (0.0, 0.5), 0.5),
        ((0.2, 0.0, -0.4), (0.0, -0.5), -0.5),
        ((0.0, 0.0, 1.0), (0.0, 0.0), 0.0),
        ((0.3, 0.0, 0.0), None, None),
        ((0.0, 0.0, 0.0), None, None),
    ],
)
def test_instantaneous_centre(twist, icr, radius) -> None:
    got_icr, got_radius = instantaneous_centre(twist)
    if icr is None:
        assert got_icr is None and got_radius is None
    else:
        np.testing.assert_allclose(got_icr, icr, atol=1e-12)
        assert got_radius == pytest.approx(radius)
