"""The calibration loop with scripted prompts against an emulated doll."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from voodoo.calibration import CalibrationAborted, CalibrationError, calibrate, circular_mean_counts
from voodoo.doll import Doll, default_sensor_map, load_doll_config
from voodoo.emulated_bus import EmulatedDoll

# The physical doll: raw zero counts and which way each magnet counts (unknown to the calibration).
TRUE_ZERO = {(0, 0): 16350, (0, 1): 5000, (1, 0): 12000, (1, 1): 40}
TRUE_SIGN = {(0, 0): -1, (0, 1): 1, (1, 0): 1, (1, 1): -1}
RANGE = {0: (-62.0, 70.0), 1: (-75.0, 68.0)}  # pitch, yaw stops in degrees (same for both joints)


class Person:
    """Moves the emulated magnets as the prompts ask, and sweeps during `sleep`."""

    def __init__(self, emu: EmulatedDoll, swap: bool = False, lazy: bool = False) -> None:
        self.emu, self.swap, self.lazy = emu, swap, lazy
        self.pose = {key: 0.0 for key in TRUE_ZERO}
        self.sweeping: int | None = None
        self.t = 0.0
        self.prompts: list[str] = []
        self.apply()

    def apply(self) -> None:
        for (k, axis), deg in self.pose.items():
            sensor_axis = 1 - axis if self.swap else axis
            counts = TRUE_ZERO[(k, sensor_axis)] + TRUE_SIGN[(k, sensor_axis)] * deg / 360.0 * 16384
            self.emu.sensor(k, sensor_axis).set_angle_counts(round(counts))

    def prompt(self, text: str) -> str:
        self.prompts.append(text)
        self.sweeping = None
        for key in self.pose:
            self.pose[key] = 0.0
        if "raise" in text or "left" in text:
            k = int(text.split()[1].rstrip(":"))
            self.pose[(k, 0 if "raise" in text else 1)] = 3.0 if self.lazy else 30.0
        elif "sweep" in text:
            self.sweeping = int(text.split()[1].rstrip(":"))
        self.apply()
        return ""

    def clock(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt
        if self.sweeping is not None:
            phase = self.t * 2.0
            for axis in (0, 1):
                lo, hi = RANGE[axis]
                s = math.sin(phase + axis)
                self.pose[(self.sweeping, axis)] = hi * s if s > 0 else -lo * s
            self.apply()


def setup(**person_kw):
    cfg = default_sensor_map(2, bus=1, mux_address=0x70)
    emu = EmulatedDoll(cfg)
    doll = Doll.open(cfg, emu.bus_factory)
    return doll, emu, Person(emu, **person_kw)


def test_calibration_records_zero_sign_and_range(tmp_path: Path) -> None:
    doll, _emu, person = setup()
    out = tmp_path / "doll.toml"
    cfg = calibrate(doll, person.prompt, person.clock, sleep=person.sleep, out_path=out, sweep_s=5.0)
    for (k, axis), zero in TRUE_ZERO.items():
        s = cfg.sensors[k][axis]
        assert s.zero_counts == zero
        assert s.sign == TRUE_SIGN[(k, axis)]
        lo, hi = RANGE[axis]
        assert s.min_deg == pytest.approx(lo, abs=0.5)
        assert s.max_deg == pytest.approx(hi, abs=0.5)
    assert load_doll_config(out) == cfg
    assert any("raise the head-side segment" in p for p in person.prompts)
    assert any("turn the head-side segment left" in p for p in person.prompts)


def test_calibrated_doll_reads_kinematic_angles() -> None:
    doll, _emu, person = setup()
    cfg = calibrate(doll, person.prompt, person.clock, sleep=person.sleep, sweep_s=3.0)
    calibrated = doll.with_config(cfg)
    person.pose[(1, 1)] = 20.0  # turn joint 1 left by 20 deg
    person.apply()
    frame = calibrated.read()
    assert math.degrees(frame.angles[1, 1]) == pytest.approx(20.0, abs=0.1)
    assert math.degrees(frame.angles[0, 0]) == pytest.approx(0.0, abs=0.1)


def test_calibration_detects_swapped_sensors() -> None:
    doll, _emu, person = setup(swap=True)
    with pytest.raises(CalibrationError, match="swapped"):
        calibrate(doll, person.prompt, person.clock, sleep=person.sleep, sweep_s=1.0)


def test_calibration_refuses_a_too_small_move() -> None:
    doll, _emu, person = setup(lazy=True)
    with pytest.raises(CalibrationError, match="moved only"):
        calibrate(doll, person.prompt, person.clock, sleep=person.sleep, sweep_s=1.0)


def test_calibration_refuses_a_faulty_sensor() -> None:
    doll, emu, person = setup()
    emu.sensor(1, 0).inject("strong")
    with pytest.raises(CalibrationError, match="joint 1 pitch: magnet too strong"):
        calibrate(doll, person.prompt, person.clock, sleep=person.sleep)


def test_calibration_abort(tmp_path: Path) -> None:
    doll, _emu, _person = setup()
    out = tmp_path / "doll.toml"
    with pytest.raises(CalibrationAborted):
        calibrate(doll, lambda _t: "q", lambda: 0.0, sleep=lambda _dt: None, out_path=out)
    assert not out.exists()


def test_circular_mean_across_the_wrap() -> None:
    assert circular_mean_counts([16383, 1]) == 0
    assert circular_mean_counts([16380, 16382]) == 16381
