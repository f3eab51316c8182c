"""``arcsnake predict``: the report function directly, and the real console script in a subprocess."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import kinematics as K
from app.commands.predict import PredictError, parse_joints, parse_radius, predict_report

G = K.PAPER_ROBOT


def _cli() -> list[str]:
    exe = shutil.which("arcsnake")
    return [exe] if exe else [sys.executable, "-m", "app.cli"]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*_cli(), "predict", *args], capture_output=True, text=True, timeout=60, check=False)


def test_report_tunneling() -> None:
    r = predict_report(G, mode="tunneling", radius_m=0.5)
    assert r["mode"] == "tunneling" and r["regime"] == "screw" and r["segments"] == 4
    yaw = math.degrees(K.deflection_from_planar(2 * math.atan(0.5 / G.half_pitch_m)))
    np.testing.assert_allclose(r["joint_angles_deg"], [[0.0, yaw]] * 3, atol=1e-3)
    assert r["screw_speed_ratios"] == [1.0, -1.0, 1.0, -1.0]
    assert r["prediction"]["turning_radius_m"] == pytest.approx(0.5, rel=1e-3)
    assert r["prediction"]["icr_m"] == pytest.approx([0.0, 0.5], abs=1e-3)
    assert r["prediction"]["twist"]["forward_m_s"] == pytest.approx(0.23, rel=1e-3)
    json.dumps(r)  # JSON-ready


def test_report_tunneling_straight_and_right() -> None:
    straight = predict_report(G, mode="tunneling", radius_m=None, speed=0.3)
    assert straight["prediction"]["turning_radius_m"] is None and straight["prediction"]["icr_m"] is None
    assert straight["prediction"]["twist"]["forward_m_s"] == pytest.approx(0.3 * 0.23, rel=1e-6)
    right = predict_report(G, mode="tunneling", radius_m=-0.3)
    assert right["prediction"]["turning_radius_m"] == pytest.approx(-0.3, rel=1e-3)


def test_report_m_config_turn_in_place() -> None:
    r = predict_report(G, mode="m_config", theta_m_deg=140.0, radius_m=0.0)
    assert r["regime"] == "wheel"
    np.testing.assert_allclose(np.array(r["joint_angles_deg"])[:, 1], [40.0, -40.0, 40.0])
    np.testing.assert_allclose(r["screw_speed_ratios"], [-1.0, -1 / 3, 1 / 3, 1.0], atol=1e-6)
    m = r["m_frame"]
    assert abs(m["twist"]["forward_m_s"]) < 1e-5 and abs(m["twist"]["left_m_s"]) < 1e-5
    assert m["twist"]["yaw_rate_rad_s"] > 0
    assert m["turning_radius_m"] == pytest.approx(0.0, abs=1e-5)


def test_report_m_config_radius() -> None:
    r = predict_report(G.with_segments(6), mode="m_config", theta_m_deg=120.0, radius_m=0.51)
    assert r["segments"] == 6
    assert r["m_frame"]["turning_radius_m"] == pytest.approx(0.51, rel=1e-3)
    straight = predict_report(G, mode="m_config", radius_m=None)
    assert straight["screw_speed_ratios"] == [1.0, 1.0, 1.0, 1.0]
    assert straight["m_frame"]["turning_radius_m"] is None


def test_report_joints() -> None:
    r = predict_report(G, joints_deg=np.array([[0, 20]] * 3), screws=np.array([1, -1, 1, -1]), regime="screw")
    expected = G.half_pitch_m * math.tan(math.radians(160) / 2)
    assert r["prediction"]["turning_radius_m"] == pytest.approx(expected, rel=1e-3)
    assert "closed_form" not in r


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({}, "--mode"),
        ({"mode": "tunneling", "joints_deg": np.zeros((3, 2))}, "not both"),
        ({"mode": "flying"}, "--mode"),
        ({"mode": "tunneling", "radius_m": 0.1}, "0.182"),
        ({"mode": "m_config", "theta_m_deg": 80.0}, "theta_m"),
        ({"mode": "tunneling", "speed": 2.0}, "--speed"),
        ({"joints_deg": np.zeros((2, 2))}, "3 joints"),
        ({"joints_deg": np.zeros((3, 2)), "screws": np.ones(3)}, "4 ratios"),
        ({"joints_deg": np.zeros((3, 2)), "screws": np.full(4, 2.0)}, "[-1, 1]"),
        ({"joints_deg": np.array([[0, 120], [0, 0], [0, 0]])}, "outside"),
        ({"mode": "m_config", "slip": 1.0}, "--slip"),
    ],
)
def test_report_bad_input(kwargs: dict, message: str) -> None:
    with pytest.raises(PredictError, match=message.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        predict_report(G, **kwargs)


def test_parsers() -> None:
    assert parse_radius("inf") is None and parse_radius("straight") is None
    assert parse_radius("-0.5") == -0.5
    with pytest.raises(PredictError, match="--radius"):
        parse_radius("far")
    np.testing.assert_array_equal(parse_joints("0,20; 5,-10"), [[0, 20], [5, -10]])
    with pytest.raises(PredictError, match="pitch,yaw"):
        parse_joints("0,20,3;1,2")


# ------------------------------------------------------------------------------------- the console script
def test_cli_tunneling() -> None:
    proc = _run("--mode", "tunneling", "--radius", "0.5")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["prediction"]["turning_radius_m"] == pytest.approx(0.5, rel=1e-3)


def test_cli_m_config_and_segments() -> None:
    proc = _run("--mode", "m_config", "--theta-m", "140", "--radius", "0", "--segments", "5")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["segments"] == 5 and len(out["screw_speed_ratios"]) == 5
    assert out["m_frame"]["turning_radius_m"] == pytest.approx(0.0, abs=1e-5)


def test_cli_joints_and_config(tmp_path: Path) -> None:
    config = tmp_path / "robot.toml"
    K.save_geometry(K.SnakeGeometry(half_pitch_m=0.25), config)
    proc = _run("--joints", "0,20;0,20;0,20", "--screws=1,-1,1,-1", "--regime", "screw", "--config", str(config))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["prediction"]["turning_radius_m"] == pytest.approx(0.25 * math.tan(math.radians(80)), rel=1e-3)


@pytest.mark.parametrize(
    "args",
    [
        ("--mode", "tunneling", "--radius", "0.05"),
        ("--joints", "0,20;0"),
        ("--mode", "m_config", "--theta-m", "45"),
        ("--mode", "tunneling", "--config", "/nonexistent/robot.toml"),
    ],
)
def test_cli_bad_input_exits_2(args: tuple[str, ...]) -> None:
    proc = _run(*args)
    assert proc.returncode == 2
    assert "error" in proc.stderr and proc.stdout == ""
