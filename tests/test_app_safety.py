"""The one safety filter: whatever comes in, what goes out is finite, inside the limits and rate-limited."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinematics as K
from app.fit import TrajectoryFitter, fit_circle
from app.safety import SafetyFilter, SafetyLimits
from kinematics.limits import doll_limit_set, robot_limit_set
from robot_bridge import RobotCommand

LIMITS = SafetyLimits(joint_rate_rad_s=1.5, screw_speed_max_rad_s=8.9, screw_accel_rad_s2=20.0,
                      screw_stop_decel_rad_s2=150.0)


def make_filter(geometry: K.SnakeGeometry) -> SafetyFilter:
    return SafetyFilter(robot_limit_set(geometry), doll_limit_set(geometry), LIMITS)


anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-4.0, max_value=4.0),
)


@st.composite
def cases(draw: st.DrawFn) -> dict:
    n = draw(st.integers(2, 14))
    shape = draw(st.sampled_from(["box", "ellipse"]))
    half = draw(st.floats(20.0, 90.0))
    geometry = K.PAPER_ROBOT.with_segments(n)
    from dataclasses import replace

    geometry = replace(
        geometry,
        robot_limits=K.JointRange.symmetric_deg(half, half, shape),
        doll_limits=K.JointRange.symmetric_deg(half * 0.5, half * 0.5, "ellipse"),
    )
    robot = robot_limit_set(geometry)
    prev_raw = np.array(draw(st.lists(st.floats(-2, 2), min_size=2 * (n - 1), max_size=2 * (n - 1)))).reshape(n - 1, 2)
    prev_q = robot.project(prev_raw)
    prev_w = np.array(draw(st.lists(st.floats(-8.9, 8.9), min_size=n, max_size=n)))
    q = np.array(draw(st.lists(anything, min_size=2 * (n - 1), max_size=2 * (n - 1)))).reshape(n - 1, 2)
    w = np.array(draw(st.lists(anything, min_size=n, max_size=n)))
    measured = np.array(draw(st.lists(anything, min_size=2 * (n - 1), max_size=2 * (n - 1)))).reshape(n - 1, 2)
    return {
        "geometry": geometry,
        "prev": RobotCommand(prev_q, np.zeros(n - 1, bool), prev_w, 0.0),
        "q": q,
        "w": w,
        "dt": draw(st.floats(1e-4, 0.05)),
        "compliant": np.array(draw(st.lists(st.booleans(), min_size=n - 1, max_size=n - 1))),
        "doll_rows": np.array(draw(st.lists(st.booleans(), min_size=n - 1, max_size=n - 1))),
        "measured": measured,
        "screws_enabled": draw(st.booleans()),
        "hold": draw(st.booleans()),
    }


@settings(max_examples=300, deadline=None)
@given(cases())
def test_whatever_the_input_the_command_is_finite_inside_the_limits_and_rate_limited(case: dict) -> None:
    geometry = case["geometry"]
    filt = make_filter(geometry)
    prev = case["prev"]
    res = filt.apply(
        case["q"], case["w"], prev, dt=case["dt"], stamp=1.0, compliant=case["compliant"],
        doll_rows=case["doll_rows"], measured_joints=case["measured"], screws_enabled=case["screws_enabled"],
        hold=case["hold"],
    )
    cmd = res.command
    assert np.isfinite(cmd.joint_targets).all() and np.isfinite(cmd.screw_speeds).all()
    assert cmd.joint_targets.shape == prev.joint_targets.shape and cmd.screw_speeds.shape == prev.screw_speeds.shape
    assert robot_limit_set(geometry).contains(cmd.joint_targets).all()
    assert np.all(np.abs(cmd.screw_speeds) <= LIMITS.screw_speed_max_rad_s + 1e-12)
    stiff = ~cmd.compliant
    step = np.abs(cmd.joint_targets - prev.joint_targets)[stiff]
    assert np.all(step <= LIMITS.joint_rate_rad_s * case["dt"] + 1e-9)
    dw = np.abs(cmd.screw_speeds - prev.screw_speeds)
    if case["hold"]:
        assert np.all(cmd.screw_speeds == 0.0)
        assert np.array_equal(cmd.joint_targets, prev.joint_targets)
        assert not cmd.compliant.any()
    else:
        assert np.all(dw <= max(LIMITS.screw_accel_rad_s2, LIMITS.screw_stop_decel_rad_s2) * case["dt"] + 1e-9)
        # Speeding up is limited by the (gentler) acceleration limit.
        rising = np.abs(cmd.screw_speeds) > np.abs(prev.screw_speeds) + 1e-12
        assert np.all(dw[rising] <= LIMITS.screw_accel_rad_s2 * case["dt"] + 1e-9)
        # All screws move along one line: the ratios of the change are those of the request.
        target = np.clip(np.nan_to_num(case["w"], nan=0.0, posinf=0.0, neginf=0.0), -8.9, 8.9)
        if not case["screws_enabled"]:
            target = np.zeros_like(target)
        want = target - prev.screw_speeds
        got = cmd.screw_speeds - prev.screw_speeds
        if np.abs(want).max() > 1e-9:
            scale = float(np.dot(got, want) / np.dot(want, want))
            assert np.allclose(got, scale * want, atol=1e-9)


def test_nan_joint_keeps_its_previous_command_and_nan_screw_stops() -> None:
    g = K.PAPER_ROBOT
    filt = make_filter(g)
    prev = RobotCommand(np.full((3, 2), 0.1), np.zeros(3, bool), np.full(4, 1.0), 0.0)
    q = np.zeros((3, 2))
    q[1, 0] = np.nan
    w = np.array([1.0, np.inf, 1.0, 1.0])
    res = filt.apply(q, w, prev, dt=1 / 75, stamp=0.1)
    assert res.rejected_non_finite
    assert np.allclose(res.command.joint_targets[1], 0.1)
    assert res.command.screw_speeds[1] < 1.0  # slowing towards 0


def test_doll_rows_are_projected_into_the_doll_limits_first() -> None:
    g = K.PAPER_ROBOT
    filt = SafetyFilter(robot_limit_set(g), doll_limit_set(g), SafetyLimits(joint_rate_rad_s=100.0))
    prev = RobotCommand.hold(np.zeros((3, 2)))
    q = np.full((3, 2), math.radians(85.0))
    res = filt.apply(q, np.zeros(4), prev, dt=1.0, stamp=1.0, doll_rows=np.array([True, False, False]))
    assert doll_limit_set(g).contains(res.command.joint_targets[0])
    assert not doll_limit_set(g).contains(res.command.joint_targets[1])
    assert robot_limit_set(g).contains(res.command.joint_targets).all()


def test_rate_limited_step_is_along_the_segment_to_the_target() -> None:
    g = K.PAPER_ROBOT
    filt = make_filter(g)
    prev = RobotCommand.hold(np.zeros((3, 2)))
    target = np.array([[0.4, 0.8]] * 3)
    res = filt.apply(target, np.zeros(4), prev, dt=0.1, stamp=0.1)
    step = res.command.joint_targets
    assert res.rate_limited
    assert np.allclose(step[:, 1], 0.15) and np.allclose(step[:, 0], 0.075)  # same direction, max component 0.15


def test_compliant_rows_follow_the_measured_angles() -> None:
    g = K.PAPER_ROBOT
    filt = make_filter(g)
    prev = RobotCommand.hold(np.zeros((3, 2)))
    measured = np.array([[0.0, 0.0], [0.3, -0.6], [0.0, 1.0]])
    res = filt.apply(np.zeros((3, 2)), np.zeros(4), prev, dt=1 / 75, stamp=0.0,
                     compliant=np.array([False, True, True]), measured_joints=measured)
    assert np.allclose(res.command.joint_targets[1:], measured[1:])
    assert res.command.compliant.tolist() == [False, True, True]


def test_screws_reach_rest_quickly_when_disabled() -> None:
    g = K.PAPER_ROBOT
    filt = make_filter(g)
    cmd = RobotCommand(np.zeros((3, 2)), np.zeros(3, bool), np.array([8.9, -8.9, 8.9, -8.9]), 0.0)
    ticks = 0
    while np.any(cmd.screw_speeds != 0.0):
        cmd = filt.apply(np.zeros((3, 2)), np.full(4, 8.9), cmd, dt=1 / 75, stamp=0.0, screws_enabled=False).command
        ticks += 1
    assert ticks <= math.ceil(LIMITS.stop_time_s() * 75)


def test_bad_limits_are_refused() -> None:
    with pytest.raises(ValueError, match="joint_rate_rad_s"):
        SafetyLimits(joint_rate_rad_s=-1.0).validate()


def test_circle_fit_recovers_a_circle_and_refuses_a_line() -> None:
    t = np.linspace(0.0, 1.5, 60)
    pts = np.column_stack([3.0 + 0.5 * np.cos(t), -2.0 + 0.5 * np.sin(t)])
    fit = fit_circle(pts)
    assert fit is not None and abs(fit.radius_m - 0.5) < 1e-9
    assert np.allclose(fit.center, (3.0, -2.0))
    assert fit_circle(np.column_stack([np.linspace(0, 5, 20), np.zeros(20)])) is None
    assert fit_circle(np.zeros((10, 2))) is None
    fitter = TrajectoryFitter(window_s=2.0, sample_period_s=0.05, refit_period_s=0.0)
    for tt in np.arange(0.0, 4.0, 0.01):
        fitter.add(tt, 0.5 * math.cos(tt), 0.5 * math.sin(tt))
    assert abs(fitter.fit(4.0).radius_m - 0.5) < 1e-9
