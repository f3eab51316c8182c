"""``arcsnake predict``: a quick check of the kinematic models from the command line, printed as JSON.

Examples::

    arcsnake predict --mode tunneling --radius 0.5
    arcsnake predict --mode m_config --theta-m 140 --radius 0
    arcsnake predict --joints "0,20;0,20;0,20" --screws=1,-1,1,-1 --regime screw

Angles are in degrees at the command line (radians inside). The work is done by :func:`predict_report`, which
returns a plain dict and is tested directly; the verb only parses arguments and prints.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

import numpy as np

import kinematics as K
from kinematics import planar

MODES = ("tunneling", "m_config")


class PredictError(ValueError):
    """Bad input to ``arcsnake predict``; the message is for the person at the terminal."""


def _round(x: float | None, digits: int = 6) -> float | None:
    return None if x is None else round(float(x), digits) + 0.0  # + 0.0 turns -0.0 into 0.0


def _list(a: np.ndarray, digits: int = 6) -> list[Any]:
    return (np.round(np.asarray(a, dtype=float), digits) + 0.0).tolist()


def parse_radius(text: str) -> float | None:
    """A turning radius in metres; ``inf``, ``straight`` or ``none`` mean straight (returned as ``None``)."""
    t = text.strip().lower()
    if t in ("inf", "+inf", "-inf", "infinity", "straight", "none"):
        return None
    try:
        value = float(t)
    except ValueError as exc:
        raise PredictError(f"--radius: expected metres or 'inf'/'straight', got {text!r}") from exc
    if math.isnan(value):
        raise PredictError("--radius: expected a number, got NaN")
    return None if math.isinf(value) else value


def parse_joints(text: str) -> np.ndarray:
    """``"p,y;p,y;..."`` in degrees to an ``(n - 1, 2)`` array of degrees."""
    rows = [r for r in text.replace(" ", "").split(";") if r]
    try:
        out = np.array([[float(v) for v in r.split(",")] for r in rows], dtype=float)
    except ValueError as exc:
        raise PredictError(f"--joints: expected 'pitch,yaw;pitch,yaw;...' in degrees, got {text!r}") from exc
    if out.ndim != 2 or out.shape[1] != 2 or out.shape[0] < 1:
        raise PredictError(f"--joints: every joint needs exactly 'pitch,yaw' (degrees), got {text!r}")
    if not np.all(np.isfinite(out)):
        raise PredictError("--joints: angles must be finite numbers of degrees")
    return out


def parse_screws(text: str) -> np.ndarray:
    """``"r0,r1,..."`` screw speed ratios (fractions of the maximum speed, in [-1, 1])."""
    try:
        out = np.array([float(v) for v in text.replace(" ", "").split(",") if v], dtype=float)
    except ValueError as exc:
        raise PredictError(f"--screws: expected comma-separated fractions in [-1, 1], got {text!r}") from exc
    if out.size == 0 or not np.all(np.isfinite(out)):
        raise PredictError(f"--screws: expected comma-separated fractions in [-1, 1], got {text!r}")
    return out


def predict_report(
    geometry: K.SnakeGeometry,
    *,
    mode: str | None = None,
    radius_m: float | None = None,
    theta_m_deg: float = 140.0,
    joints_deg: np.ndarray | None = None,
    screws: np.ndarray | None = None,
    regime: str | None = None,
    speed: float = 1.0,
    slip: float = 0.0,
) -> dict[str, Any]:
    """Joint angles, screw speeds and the predicted motion for one command, as a JSON-ready dict.

    Args:
        geometry: the robot (its segment count is used as given).
        mode: ``"tunneling"`` (equal yaw deflections for ``radius_m``, equal axial push), ``"m_config"`` (the
            alternating ``theta_m`` shape with the paper's screw ratios for ``radius_m``), or ``None`` with
            ``joints_deg`` for any configuration.
        radius_m: signed turning radius in metres (positive = left); ``None`` = straight. In ``m_config`` it is
            measured from the m-frame origin (the centroid of the segment centres); 0 turns in place.
        theta_m_deg: the paper's M-configuration angle in degrees, ``(90, 180]``.
        joints_deg: ``(n - 1, 2)`` ``[pitch, yaw]`` deflections in degrees (only without ``mode``).
        screws: ``(n,)`` screw speed ratios in ``[-1, 1]`` (fractions of the maximum speed); without ``mode`` they
            default to the tunneling pattern (screw regime) or equal speeds (wheel regime). Scaled by ``speed``.
        regime: ``"screw"`` or ``"wheel"``; defaults to screw for tunneling/joints and wheel for m_config.
        speed: overall speed fraction in ``[-1, 1]`` multiplying the ratios.
        slip: wheel slip ratio in ``[0, 1)`` (wheel regime).

    Returns:
        A dict with ``mode``, ``regime``, ``segments``, ``joint_angles_deg``, ``screw_speed_ratios``,
        ``screw_speeds_rad_s``, ``prediction`` (head frame: ``twist``, ``turning_radius_m``, ``icr_m``) and, for
        the paper's modes, ``closed_form`` (what the paper's model expects) and for m_config ``m_frame``.

    Raises:
        PredictError: inconsistent or out-of-range input (message for people).
    """
    if not (math.isfinite(speed) and -1.0 <= speed <= 1.0):
        raise PredictError(f"--speed: expected a fraction in [-1, 1], got {speed}")
    if not (math.isfinite(slip) and 0.0 <= slip < 1.0):
        raise PredictError(f"--slip: expected a ratio in [0, 1), got {slip}")
    if mode is not None and mode not in MODES:
        raise PredictError(f"--mode: expected one of {', '.join(MODES)}, got {mode!r}")
    if mode is not None and joints_deg is not None:
        raise PredictError("give either --mode or --joints, not both")
    if mode is None and joints_deg is None:
        raise PredictError("give --mode tunneling|m_config, or --joints 'pitch,yaw;...' (degrees)")
    if mode is not None and screws is not None:
        raise PredictError("--screws only goes with --joints; the modes compute their own screw speeds")
    if regime is not None and regime not in ("screw", "wheel"):
        raise PredictError(f"--regime: expected 'screw' or 'wheel', got {regime!r}")
    n = geometry.segments
    extra: dict[str, Any] = {}
    try:
        if mode == "tunneling":
            q = planar.tunneling_joint_angles(radius_m, geometry)
            ratios = geometry.handedness * speed
            regime = regime or "screw"
            icr = None if radius_m is None else [0.0, _round(radius_m)]
            extra["closed_form"] = {"turning_radius_m": _round(radius_m), "icr_m": icr}
        elif mode == "m_config":
            theta_m = math.radians(theta_m_deg)
            q = planar.m_config_joint_angles(theta_m, geometry)
            ratios = planar.m_config_screw_ratios(radius_m, theta_m, geometry) * speed
            regime = regime or "wheel"
            extra["closed_form"] = {"theta_m_deg": theta_m_deg, "turning_radius_m_frame": _round(radius_m)}
        else:
            assert joints_deg is not None
            q_deg = np.asarray(joints_deg, dtype=float)
            if q_deg.shape != (n - 1, 2):
                raise PredictError(f"--joints: {n} segments need {n - 1} joints of 'pitch,yaw', got {q_deg.shape[0]}")
            q = np.radians(q_deg)
            limits = K.robot_limit_set(geometry)
            outside = np.flatnonzero(~limits.contains(q))
            if outside.size:
                raise PredictError(
                    f"--joints: joint(s) {outside.tolist()} lie outside the robot's range "
                    f"(pitch {math.degrees(limits.lower[0]):.0f}..{math.degrees(limits.upper[0]):.0f} deg, "
                    f"yaw {math.degrees(limits.lower[1]):.0f}..{math.degrees(limits.upper[1]):.0f} deg)"
                )
            regime = regime or "screw"
            if screws is None:
                ratios = (geometry.handedness if regime == "screw" else np.ones(n)) * speed
            else:
                s = np.asarray(screws, dtype=float)
                if s.shape != (n,):
                    raise PredictError(f"--screws: {n} segments need {n} ratios, got {s.size}")
                if np.any(np.abs(s) > 1.0):
                    raise PredictError("--screws: ratios are fractions of the maximum speed, in [-1, 1]")
                ratios = s * speed
        speeds = ratios * geometry.max_screw_speed_rad_s
        pred = K.predict_motion(geometry, q, speeds, regime, slip=slip)  # type: ignore[arg-type]
    except PredictError:
        raise
    except ValueError as exc:
        raise PredictError(str(exc)) from exc
    report: dict[str, Any] = {
        "mode": mode or "joints",
        "segments": n,
        "regime": regime,
        "joint_angles_deg": _list(np.degrees(q), 4),
        "screw_speed_ratios": _list(ratios),
        "screw_speeds_rad_s": _list(speeds),
    }
    report["prediction"] = {
        "frame": "head (x forward, y left, origin at the head segment's centre)",
        "twist": {
            "forward_m_s": _round(pred.twist[0]),
            "left_m_s": _round(pred.twist[1]),
            "yaw_rate_rad_s": _round(pred.twist[2]),
        },
        "turning_radius_m": _round(pred.turning_radius_m),
        "icr_m": None if pred.icr is None else _list(pred.icr),
    }
    report.update(extra)
    if mode == "m_config":
        t_m_head = np.linalg.inv(planar.m_frame_from_head(q, geometry))
        twist_m = planar.transform_twist(pred.twist, t_m_head)
        icr_m, _ = K.instantaneous_centre(twist_m)
        straight = icr_m is None or pred.icr is None
        report["m_frame"] = {
            "frame": "m (origin at the centroid of the segment centres, x_m = travel, y_m towards the head)",
            "twist": {
                "forward_m_s": _round(twist_m[0]),
                "left_m_s": _round(twist_m[1]),
                "yaw_rate_rad_s": _round(twist_m[2]),
            },
            "turning_radius_m": None if straight else _round(icr_m[1]),
            "icr_m": None if straight else _list(icr_m),
        }
    return report


def _run(args: argparse.Namespace) -> int:
    try:
        geometry = K.load_geometry(args.config) if args.config else K.PAPER_ROBOT
        joints = parse_joints(args.joints) if args.joints is not None else None
        if args.segments is not None:
            if args.segments < 2:
                raise PredictError(f"--segments: expected a whole number >= 2, got {args.segments}")
            geometry = geometry.with_segments(args.segments)
        elif joints is not None and joints.shape[0] != geometry.joints:
            geometry = geometry.with_segments(joints.shape[0] + 1)  # the joint list says how long the snake is
        report = predict_report(
            geometry,
            mode=args.mode,
            radius_m=parse_radius(args.radius) if args.radius is not None else None,
            theta_m_deg=args.theta_m,
            joints_deg=joints,
            screws=parse_screws(args.screws) if args.screws is not None else None,
            regime=args.regime,
            speed=args.speed,
            slip=args.slip,
        )
    except (PredictError, K.GeometryError) as exc:
        print(f"arcsnake predict: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=2))
    return 0


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``arcsnake predict``."""
    p = subparsers.add_parser(
        "predict",
        help="print joint angles, screw speeds and the predicted turning radius as JSON",
        description=(
            "Quick check of the kinematic models. Angles at this command line are in DEGREES; lengths in metres. "
            "Use --mode for the paper's tunneling mode or M-configuration, or --joints for any shape. "
            "Negative lists need '=': --screws=-1,1,-1,1."
        ),
    )
    p.add_argument("--mode", choices=MODES, help="tunneling (screw propulsion) or m_config (wheel-like rolling)")
    p.add_argument(
        "--radius",
        help="signed turning radius in metres, positive = left; 'inf' or 'straight' = straight (default); "
        "m_config: measured from the body's centre, 0 = turn in place",
    )
    p.add_argument(
        "--theta-m", type=float, default=140.0, help="M-configuration angle in degrees, (90, 180]; default 140"
    )
    p.add_argument("--joints", help="'pitch,yaw;pitch,yaw;...' joint deflections in degrees, head joint first")
    p.add_argument("--screws", help="screw speed ratios r0,r1,... in [-1, 1] (fractions of max speed), with --joints")
    p.add_argument("--regime", choices=("screw", "wheel"), help="screw: propel axially; wheel: roll with slip")
    p.add_argument("--speed", type=float, default=1.0, help="overall speed fraction in [-1, 1]; default 1")
    p.add_argument("--slip", type=float, default=0.0, help="wheel slip ratio in [0, 1); default 0")
    p.add_argument("--segments", type=int, help="number of segments (default: the robot description's)")
    p.add_argument("--config", help="robot description TOML file (default: the paper's prototype)")
    p.set_defaults(func=_run)
    return p
