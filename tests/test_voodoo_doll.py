"""Doll files, opening a doll, angles (zero, sign, wrap, smoothing) and the range check."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kinematics import PAPER_ROBOT, JointRange
from voodoo.doll import (
    AngleFilter,
    Doll,
    DollError,
    check_doll_range,
    default_sensor_map,
    doll_config_to_toml,
    joint_range_from_config,
    load_doll_config,
    replace_sensor,
    save_doll_config,
)
from voodoo.emulated_bus import EmulatedDoll

GOOD = """
[doll]
joints = 1
[smoothing]
alpha = 1.0
[[joint]]
[joint.pitch]
bus = 1
address = 0x40
mux_address = 0x70
mux_channel = 3
zero_counts = 16000
sign = 1
min_deg = -60.0
max_deg = 60.0
[joint.yaw]
bus = 1
address = 0x41
mux_address = 0x70
mux_channel = 3
zero_counts = 100
sign = -1
min_deg = -70.0
max_deg = 65.0
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "doll.toml"
    p.write_text(text)
    return p


def test_load_and_round_trip(tmp_path: Path) -> None:
    cfg = load_doll_config(write(tmp_path, GOOD))
    assert cfg.joints == 1
    assert cfg.sensors[0][0].mux_channel == 3
    assert cfg.sensors[0][1].sign == -1
    out = tmp_path / "again.toml"
    save_doll_config(cfg, out)
    assert "address = 0x41" in out.read_text()
    assert load_doll_config(out) == cfg


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("address = 0x41", "address = 0x99", "joint[0].yaw.address: expected a 7-bit address"),
        ("sign = -1", "sign = 2", "joint[0].yaw.sign: expected 1 or -1"),
        ("zero_counts = 100", "zero_counts = 16384", "joint[0].yaw.zero_counts"),
        ("zero_counts = 100", 'zero_counts = "a"', "joint[0].yaw.zero_counts: expected a whole number"),
        ("max_deg = 65.0", "max_deg = 95.0", "joint[0].yaw.max_deg: expected degrees within -90..90"),
        ("min_deg = -70.0", "min_deg = 10.0", "must contain straight"),
        ("alpha = 1.0", "alpha = 0.0", "smoothing.alpha"),
        ("joints = 1", "joints = 2", "doll.joints: says 2"),
        ("mux_channel = 3\nzero_counts = 100", "zero_counts = 100", "mux_address and mux_channel go together"),
        ("sign = -1", "sign = -1\ncolour = 3", "unknown key(s) ['colour']"),
        ("mux_channel = 3\nzero_counts = 100", "mux_channel = 9\nzero_counts = 100", "mux_channel: expected 0..7"),
        ("address = 0x41", "address = 0x40", "same bus/mux/address as joint[0].pitch"),
    ],
)
def test_load_errors_name_the_key(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = GOOD[::-1].replace(old[::-1], new[::-1], 1)[::-1]  # replace the LAST occurrence (the yaw table)
    assert text != GOOD
    with pytest.raises(DollError) as info:
        load_doll_config(write(tmp_path, text))
    assert message in str(info.value)
    assert "doll.toml" in str(info.value)


def test_load_errors_file_level(tmp_path: Path) -> None:
    with pytest.raises(DollError, match="cannot read"):
        load_doll_config(tmp_path / "missing.toml")
    with pytest.raises(DollError, match="not valid TOML"):
        load_doll_config(write(tmp_path, "[doll"))
    with pytest.raises(DollError, match=r"joint: expected one \[\[joint\]\]"):
        load_doll_config(write(tmp_path, "[doll]\njoints = 1\n"))
    with pytest.raises(DollError, match=r"joint\[0\].yaw: missing"):
        load_doll_config(write(tmp_path, "[[joint]]\n[joint.pitch]\nbus = 1\naddress = 0x40\n"))


def test_open_names_the_missing_sensor() -> None:
    cfg = default_sensor_map(3, bus=1, mux_address=0x70)
    emu = EmulatedDoll(cfg)
    emu.sensor(2, 1).inject("dropout")
    with pytest.raises(DollError) as info:
        Doll.open(cfg, emu.bus_factory)
    assert str(info.value).startswith("joint 2 yaw: no AS5048B answers at bus 1 address 0x41 (mux 0x70 ch 2)")
    assert emu.buses[1].closed


def test_open_missing_bus() -> None:
    cfg = default_sensor_map(1, bus=1, mux_address=None)
    emu = EmulatedDoll(cfg)
    cfg2 = replace_sensor(cfg, 0, 1, bus=3)
    with pytest.raises(DollError, match="cannot open I2C bus 3"):
        Doll.open(cfg2, emu.bus_factory)


def pose_doll(joints: int = 3, alpha: float = 1.0, **sensor_changes):
    cfg = default_sensor_map(joints, bus=1, mux_address=0x70)
    for k in range(joints):
        cfg = replace_sensor(cfg, k, 0, zero_counts=16000, sign=1)
        cfg = replace_sensor(cfg, k, 1, zero_counts=300 + k, sign=-1)
    from dataclasses import replace

    cfg = replace(cfg, alpha=alpha)
    emu = EmulatedDoll(cfg)
    return cfg, emu, Doll.open(cfg, emu.bus_factory, clock=lambda: 12.5)


def test_read_follows_the_pose_with_signs_and_wrap() -> None:
    _cfg, emu, doll = pose_doll()
    pose = np.array([[0.3, -0.4], [-0.2, 0.5], [math.radians(80), math.radians(-80)]])
    emu.set_pose(pose)
    frame = doll.read()
    assert frame.stamp == 12.5
    assert frame.angles.shape == (3, 2)
    np.testing.assert_allclose(frame.angles, pose, atol=2 * 2 * math.pi / 16384)
    assert frame.healthy.tolist() == [True, True, True]
    assert frame.faults == (None, None, None)
    # Pitch zero at 16000 counts: +0.3 rad lands past 16383 on the raw counter and must come back as +0.3.
    assert emu.sensor(0, 0).angle_counts < 16000


def test_read_uses_one_combined_transfer_per_mux_channel() -> None:
    _cfg, emu, doll = pose_doll()
    bus = emu.buses[1]
    before = bus.transactions
    doll.read()
    assert bus.transactions - before <= 3 + 3  # 3 channel selects + 3 combined reads


def test_fault_marks_the_joint_unhealthy_and_holds_its_last_value() -> None:
    _cfg, emu, doll = pose_doll()
    emu.set_pose([[0.1, 0.2], [0.0, 0.0], [0.0, 0.0]])
    doll.read()
    emu.sensor(0, 1).inject("weak")
    emu.set_pose([[0.5, 0.5], [0.0, 0.0], [0.0, 0.0]])
    frame = doll.read()
    assert frame.healthy.tolist() == [False, True, True]
    assert frame.faults[0] == "yaw: magnet too weak (COMP high)"
    assert frame.angles[0, 1] == pytest.approx(0.2, abs=1e-3)
    assert np.isfinite(frame.angles).all()


def test_smoothing_survives_the_wrap() -> None:
    f = AngleFilter(0.5)
    f.update(math.pi - 0.05)
    out = f.update(-math.pi + 0.05)  # 0.1 rad further on, across the wrap
    assert abs(out) > math.pi - 0.01  # stays near +-pi, never jumps through 0
    f = AngleFilter(0.3)
    values = [f.update(0.0)] + [f.update(1.0) for _ in range(50)]
    assert values[1] < 1.0 and values[-1] == pytest.approx(1.0, abs=1e-6)
    with pytest.raises(ValueError, match="alpha"):
        AngleFilter(0.0)


def test_smoothing_in_the_doll() -> None:
    _cfg, emu, doll = pose_doll(joints=1, alpha=0.5)
    emu.set_pose([[0.0, 0.0]])
    doll.read()
    emu.set_pose([[0.4, 0.0]])
    first = doll.read().angles[0, 0]
    assert 0.0 < first < 0.4


def test_joint_range_and_check() -> None:
    cfg = default_sensor_map(2)
    cfg = replace_sensor(cfg, 0, 0, min_deg=-50.0, max_deg=60.0)
    cfg = replace_sensor(cfg, 1, 0, min_deg=-55.0, max_deg=58.0)
    rng = joint_range_from_config(cfg)
    assert math.degrees(rng.pitch_min_rad) == pytest.approx(-50.0)
    assert math.degrees(rng.pitch_max_rad) == pytest.approx(58.0)
    assert check_doll_range(rng, PAPER_ROBOT) is rng
    wide = JointRange.symmetric_deg(80.0, 80.0)
    assert check_doll_range(wide, PAPER_ROBOT) is wide
    with pytest.raises(DollError, match=r"not inside limits.doll"):
        check_doll_range(wide, PAPER_ROBOT, require_within_doll_limits=True)
    narrow_robot = PAPER_ROBOT.__class__(
        robot_limits=JointRange.symmetric_deg(60.0, 60.0), doll_limits=JointRange.symmetric_deg(50.0, 50.0)
    )
    with pytest.raises(DollError, match="leaves the robot's range"):
        check_doll_range(wide, narrow_robot)


def test_toml_text_is_readable() -> None:
    text = doll_config_to_toml(default_sensor_map(1))
    assert "mux_address = 0x70" in text and "[joint.yaw]" in text
