"""Opening a doll attached to the station: spec parsing, joint count, bus and calibrated-range checks."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from kinematics import PAPER_ROBOT, JointRange
from voodoo.doll import DollError, default_sensor_map, save_doll_config
from voodoo.local import open_local_doll, parse_doll_spec


@pytest.mark.parametrize(
    ("spec", "parsed"), [("emulated", ("emulated", None)), ("i2c", ("i2c", None)), ("I2C:3", ("i2c", 3))]
)
def test_specs(spec: str, parsed: tuple) -> None:
    assert parse_doll_spec(spec) == parsed


@pytest.mark.parametrize("spec", ["usb", "i2c:", "i2c:one", ""])
def test_bad_specs_say_what_is_accepted(spec: str) -> None:
    with pytest.raises(DollError, match="emulated"):
        parse_doll_spec(spec)


def test_the_emulated_demo_doll_reads_finite_angles() -> None:
    doll = open_local_doll("emulated", None, PAPER_ROBOT)
    try:
        frame = doll.read()
        assert frame.angles.shape == (PAPER_ROBOT.joints, 2) and np.all(np.isfinite(frame.angles))
        assert bool(np.all(frame.healthy))
    finally:
        doll.close()


def test_i2c_needs_a_doll_file() -> None:
    with pytest.raises(DollError, match="--doll-config"):
        open_local_doll("i2c", None, PAPER_ROBOT)


def test_joint_count_bus_and_range_are_checked(tmp_path: Path) -> None:
    five = tmp_path / "five.toml"
    save_doll_config(default_sensor_map(5, bus=1, mux_address=0x70), five)
    with pytest.raises(DollError, match="5 joints but the robot has 3"):
        open_local_doll("emulated", str(five), PAPER_ROBOT)
    three = tmp_path / "three.toml"
    save_doll_config(default_sensor_map(3, bus=1, mux_address=0x70), three)
    with pytest.raises(DollError, match="bus 1, but --doll says i2c:2"):
        open_local_doll("i2c:2", str(three), PAPER_ROBOT)
    # One joint calibrated beyond the robot's range (a wrong zero or sign) is refused, and named, even when
    # every other joint is well inside.
    narrow_robot = replace(
        PAPER_ROBOT,
        robot_limits=JointRange.symmetric_deg(80.0, 80.0, "box"),
        doll_limits=JointRange.symmetric_deg(70.0, 70.0, "ellipse"),
    )
    cfg = default_sensor_map(3, bus=1, mux_address=0x70)
    cfg = replace(
        cfg, sensors=tuple(tuple(replace(s, min_deg=-70.0, max_deg=70.0) for s in pair) for pair in cfg.sensors)
    )
    pitch, yaw = cfg.sensors[1]
    wide = replace(cfg, sensors=(cfg.sensors[0], (pitch, replace(yaw, min_deg=-20.0, max_deg=90.0)), cfg.sensors[2]))
    bad = tmp_path / "wide.toml"
    save_doll_config(wide, bad)
    with pytest.raises(DollError, match=r"joint 1: .*leaves the robot's range"):
        open_local_doll("emulated", str(bad), narrow_robot)
    good = tmp_path / "good.toml"
    save_doll_config(cfg, good)
    open_local_doll("emulated", str(good), narrow_robot).close()


def test_a_doll_calibrated_inside_the_robots_range_opens(tmp_path: Path) -> None:
    narrow_robot = replace(
        PAPER_ROBOT,
        robot_limits=JointRange.symmetric_deg(45.0, 45.0, "box"),
        doll_limits=JointRange.symmetric_deg(40.0, 40.0, "ellipse"),
    )
    cfg = default_sensor_map(3, bus=1, mux_address=0x70)
    inside = replace(
        cfg, sensors=tuple(tuple(replace(s, min_deg=-40.0, max_deg=40.0) for s in pair) for pair in cfg.sensors)
    )
    path = tmp_path / "inside.toml"
    save_doll_config(inside, path)
    doll = open_local_doll("emulated", str(path), narrow_robot)
    doll.close()
    # ...and the paper's default-range doll is refused by that narrow robot.
    default = tmp_path / "default.toml"
    save_doll_config(cfg, default)
    with pytest.raises(DollError, match="leaves the robot's range"):
        open_local_doll("emulated", str(default), narrow_robot)
