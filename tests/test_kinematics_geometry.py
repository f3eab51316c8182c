"""Robot description: defaults from the paper, TOML round trip, and errors that name the bad key."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

import kinematics as K


def test_paper_defaults() -> None:
    g = K.PAPER_ROBOT
    assert g.segments == 4 and g.joints == 3
    assert g.half_pitch_m == pytest.approx(0.182)
    assert g.total_length_m == pytest.approx(1.288)  # 4 x 19.6 cm + 3 x 16.8 cm (Table I)
    assert g.lead_speed_m_s == pytest.approx(0.23)  # the paper's lead speed at full command
    assert g.screw_handedness == (1, -1, 1, -1)


def test_round_trip_default(tmp_path: Path) -> None:
    path = tmp_path / "robot.toml"
    K.save_geometry(K.PAPER_ROBOT, path)
    assert K.load_geometry(path) == K.PAPER_ROBOT


def test_round_trip_custom(tmp_path: Path) -> None:
    g = K.SnakeGeometry(
        segments=7,
        half_pitch_m=0.2,
        screw_handedness=(1, 1, -1, -1, 1, 1, -1),
        robot_limits=K.JointRange(-1.2, 1.0, -1.5, 1.4, "ellipse"),
        doll_limits=K.JointRange(-0.5, 0.5, -0.6, 0.6, "box"),
        name="seven",
    )
    path = tmp_path / "seven.toml"
    K.save_geometry(g, path)
    back = K.load_geometry(path)
    assert back.segments == 7 and back.name == "seven"
    assert back.screw_handedness == g.screw_handedness
    assert back.robot_limits.shape == "ellipse"
    for field in ("pitch_min_rad", "pitch_max_rad", "yaw_min_rad", "yaw_max_rad"):
        assert getattr(back.robot_limits, field) == pytest.approx(getattr(g.robot_limits, field))
        assert getattr(back.doll_limits, field) == pytest.approx(getattr(g.doll_limits, field))
    assert back.screw_pitch_angle_rad == pytest.approx(g.screw_pitch_angle_rad)


def test_partial_file_keeps_paper_values(tmp_path: Path) -> None:
    path = tmp_path / "r.toml"
    path.write_text("[robot]\nsegments = 6\n", encoding="utf-8")
    g = K.load_geometry(path)
    assert g.segments == 6 and g.screw_handedness == (1, -1, 1, -1, 1, -1)
    assert g.half_pitch_m == K.PAPER_ROBOT.half_pitch_m


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[robot]\nsegmentz = 4\n", "robot.segmentz"),
        ("[robot]\nsegments = 1\n", "robot.segments"),
        ("[robot]\nsegments = 2.5\n", "robot.segments"),
        ('[robot]\nhalf_pitch_m = "long"\n', "robot.half_pitch_m"),
        ("[robot]\nhalf_pitch_m = -0.1\n", "robot.half_pitch_m"),
        ("[robot]\nscrew_handedness = [1, -1]\n", "robot.screw_handedness"),
        ("[robot]\nblade_tip_radius_m = 0.01\n", "robot.blade_tip_radius_m"),
        ("[limits.robot]\npitch_min_deg = -90\npitch_max_deg = 90\nyaw_min_deg = -90\n", "limits.robot"),
        (
            "[limits.robot]\npitch_min_deg = 10\npitch_max_deg = -10\nyaw_min_deg = -90\nyaw_max_deg = 90\n",
            "limits.robot",
        ),
        (
            "[limits.robot]\npitch_min_deg = -100\npitch_max_deg = 100\nyaw_min_deg = -90\nyaw_max_deg = 90\n",
            "limits.robot",
        ),
        (
            "[limits.doll]\npitch_min_deg = -90\npitch_max_deg = 90\nyaw_min_deg = -90\nyaw_max_deg = 90\n"
            'shape = "circle"\n',
            "limits.doll.shape",
        ),
        (
            "[limits.robot]\npitch_min_deg = -30\npitch_max_deg = 30\nyaw_min_deg = -30\nyaw_max_deg = 30\n",
            "limits.doll",  # the default doll range (75 deg) no longer fits inside
        ),
        ("[wheels]\ncount = 4\n", "wheels"),
    ],
)
def test_bad_file_names_key(tmp_path: Path, text: str, key: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(K.GeometryError) as info:
        K.load_geometry(path)
    message = str(info.value)
    assert key in message
    assert str(path) in message


def test_not_toml_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[robot\nsegments = 4", encoding="utf-8")
    with pytest.raises(K.GeometryError, match="not valid TOML"):
        K.load_geometry(bad)
    with pytest.raises(K.GeometryError, match="cannot read"):
        K.load_geometry(tmp_path / "absent.toml")


def test_with_segments_keeps_alternating_handedness() -> None:
    g = K.PAPER_ROBOT.with_segments(5)
    assert g.segments == 5 and g.screw_handedness == (1, -1, 1, -1, 1)
    assert g.max_screw_speed_rad_s == pytest.approx(2 * math.pi * 0.23 / g.screw_lead_m)
