"""Compound serpenoid gaits: presets load, the formula, speed/steering, and output always inside the limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import kinematics as K
from kinematics.gaits import GaitError, GaitParams, gaits_from_toml

G = K.PAPER_ROBOT
PRESETS = ("sidewinding", "lateral_undulation", "rolling", "turn_in_place")


def test_presets_load() -> None:
    assert set(K.gait_preset_names()) == set(PRESETS)
    for name in PRESETS:
        p = K.gait_preset(name)
        assert p.name == name and p.description
    side = K.gait_preset("sidewinding")
    assert side.phase_offset == pytest.approx(math.pi / 2)
    assert side.pitch_amplitude > 0 and side.yaw_amplitude > 0
    assert K.gait_preset("lateral_undulation").pitch_amplitude == 0.0
    assert K.gait_preset("rolling").yaw_spatial == 0.0
    np.testing.assert_array_equal(K.gait_screw_speeds(side, G), np.zeros(4))


def test_unknown_preset_is_a_clear_error() -> None:
    with pytest.raises(GaitError) as info:
        K.gait_preset("slithering")
    assert "slithering" in str(info.value)
    for name in PRESETS:
        assert name in str(info.value)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[wiggle]\nyaw_amplitude_deg = 10\nbogus = 1\n", "wiggle.bogus"),
        ('[wiggle]\nyaw_amplitude_deg = "ten"\n', "wiggle.yaw_amplitude_deg"),
        ("[wiggle]\nscrew_speed_fraction = 2.0\n", "wiggle.screw_speed_fraction"),
        ("wiggle = 3\n", "wiggle"),
        ("[wiggle\n", "not valid TOML"),
    ],
)
def test_bad_gait_toml_names_the_key(text: str, expected: str) -> None:
    with pytest.raises(GaitError, match=expected.replace(".", r"\.")):
        gaits_from_toml(text, source="test.toml")


def test_toml_units() -> None:
    presets = gaits_from_toml("[g]\nyaw_amplitude_deg = 30\nyaw_temporal_hz = 0.5\nyaw_spatial_deg = 90\n")
    g = presets["g"]
    assert g.yaw_amplitude == pytest.approx(math.radians(30))
    assert g.yaw_temporal == pytest.approx(math.pi)
    assert g.yaw_spatial == pytest.approx(math.pi / 2)


CUSTOM = GaitParams(
    pitch_offset=0.05,
    pitch_amplitude=0.2,
    pitch_spatial=0.9,
    pitch_temporal=2.0,
    yaw_offset=-0.1,
    yaw_amplitude=0.4,
    yaw_spatial=0.6,
    yaw_temporal=3.0,
    phase_offset=0.7,
    steering_offset=0.3,
)


def test_formula_when_inside_limits() -> None:
    g = G.with_segments(8)
    t = 1.3
    q = K.gait_joint_angles(CUSTOM, t, g, steering=-0.5)
    k = np.arange(7)
    np.testing.assert_allclose(q[:, 0], 0.05 + 0.2 * np.sin(0.9 * k + 2.0 * t))
    np.testing.assert_allclose(q[:, 1], -0.1 - 0.5 * 0.3 + 0.4 * np.sin(0.6 * k + 3.0 * t + 0.7))


def test_speed_scales_time_and_steering_offsets_yaw() -> None:
    t = np.linspace(0, 5, 11)
    np.testing.assert_allclose(K.gait_joint_angles(CUSTOM, t, G, speed=2.0), K.gait_joint_angles(CUSTOM, 2 * t, G))
    np.testing.assert_allclose(K.gait_joint_angles(CUSTOM, t, G, speed=-1.0), K.gait_joint_angles(CUSTOM, -t, G))
    left = K.gait_joint_angles(CUSTOM, t, G, steering=1.0)
    straight = K.gait_joint_angles(CUSTOM, t, G)
    np.testing.assert_allclose(left[..., 1] - straight[..., 1], 0.3)
    np.testing.assert_allclose(left[..., 0], straight[..., 0])
    assert K.gait_joint_angles(CUSTOM, t, G).shape == (11, 3, 2)
    with pytest.raises(ValueError, match="steering"):
        K.gait_joint_angles(CUSTOM, 0.0, G, steering=1.5)
    with pytest.raises(ValueError, match="speed"):
        K.gait_joint_angles(CUSTOM, 0.0, G, speed=math.inf)


def test_large_amplitudes_are_projected() -> None:
    wild = GaitParams(yaw_amplitude=3.0, pitch_amplitude=2.5, yaw_offset=1.0, yaw_temporal=1.0, pitch_temporal=1.0)
    q = K.gait_joint_angles(wild, np.linspace(0, 7, 50), G)
    assert np.all(K.robot_limit_set(G).contains(q))
    assert np.isclose(np.max(np.abs(q)), math.pi / 2)  # it really was clipped


@settings(max_examples=200, deadline=None)
@given(
    name=st.sampled_from(PRESETS),
    t=st.floats(-1e4, 1e4),
    speed=st.floats(-10, 10),
    steering=st.floats(-1, 1),
    n=st.integers(2, 20),
    narrow=st.booleans(),
)
def test_gait_output_stays_in_limits(name: str, t: float, speed: float, steering: float, n: int, narrow: bool) -> None:
    g = G.with_segments(n)
    if narrow:  # a robot with a tight elliptical range, so the projection does real work
        rng = K.JointRange.symmetric_deg(20.0, 25.0, "ellipse")
        g = K.SnakeGeometry(segments=n, screw_handedness=g.screw_handedness, robot_limits=rng,
                            doll_limits=K.JointRange.symmetric_deg(10.0, 10.0, "ellipse"))
    q = K.gait_joint_angles(K.gait_preset(name), t, g, speed=speed, steering=steering)
    assert q.shape == (n - 1, 2)
    assert np.all(np.isfinite(q))
    assert np.all(K.robot_limit_set(g).contains(q))
