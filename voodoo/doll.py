"""The Voodoo Doll: its description (a TOML doll file), opening its sensors, and turning readings into joint angles.

Doll file (every key is checked; the error names it)::

    [doll]
    name = "ARCSnake doll"        # optional
    joints = 3                    # U-joints (n - 1)

    [smoothing]
    alpha = 0.5                   # weight of the newest sample, 0 < alpha <= 1 (1 = off)

    [magnitude]                   # optional: accepted CORDIC magnitude band, counts
    min = 500
    max = 16383

    [[joint]]                     # one table per joint, head side first (joint 0 = between segments 0 and 1)
    [joint.pitch]
    bus = 1                       # /dev/i2c-1
    address = 0x40
    mux_address = 0x70            # optional, with mux_channel
    mux_channel = 0
    zero_counts = 8123            # raw reading when the joint is straight
    sign = 1                      # +1 or -1: which way the sensor counts relative to kinematics conventions
    min_deg = -70.0               # the range recorded at calibration, degrees
    max_deg = 72.0
    [joint.yaw]
    ...

Angles follow :mod:`kinematics.conventions`: ``[pitch, yaw]`` deflections, 0 = straight, positive pitch raises the
head-side segment, positive yaw turns it left. ``angle = sign * wrap(raw - zero)`` in ``(-pi, pi]``, then an
exponential filter on ``(sin, cos)`` (so it survives the wrap at +-pi).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from kinematics import JointRange, SnakeGeometry
from kinematics.geometry import GeometryError
from kinematics.tomlfile import read_toml_file

from .as5048b import (
    AS5048B,
    COUNTS_PER_TURN,
    DEFAULT_MAGNITUDE_BAND,
    MUX_ADDRESSES,
    RAD_PER_COUNT,
    TCA9548A,
    AS5048BReading,
    SensorGroupReader,
)

AXES = ("pitch", "yaw")


class DollError(ValueError):
    """A doll file or a doll's hardware is not as expected; the message names the key or the sensor."""


# ------------------------------------------------------------------------------------------------ config
@dataclass(frozen=True)
class SensorConfig:
    """Where one AS5048B is and how its counts become a deflection.

    Attributes:
        bus: I2C bus number (``/dev/i2c-<bus>``).
        address: 7-bit address.
        mux_address: TCA9548A address (0x70..0x77) or ``None``.
        mux_channel: the mux channel 0..7 (``None`` without a mux).
        zero_counts: raw counts when the joint is straight, 0..16383.
        sign: +1 or -1.
        min_deg, max_deg: recorded range of the deflection, degrees (``min_deg < 0 < max_deg``).
    """

    bus: int
    address: int
    mux_address: int | None = None
    mux_channel: int | None = None
    zero_counts: int = 0
    sign: int = 1
    min_deg: float = -75.0
    max_deg: float = 75.0

    def where(self) -> str:
        """``"bus 1 address 0x41 (mux 0x70 ch 3)"``."""
        mux = f" (mux 0x{self.mux_address:02x} ch {self.mux_channel})" if self.mux_address is not None else ""
        return f"bus {self.bus} address 0x{self.address:02x}{mux}"


@dataclass(frozen=True)
class DollConfig:
    """A whole doll: one ``(pitch, yaw)`` sensor pair per joint, head side first."""

    sensors: tuple[tuple[SensorConfig, SensorConfig], ...]
    alpha: float = 0.5
    magnitude_band: tuple[int, int] = DEFAULT_MAGNITUDE_BAND
    name: str = "Voodoo doll"

    @property
    def joints(self) -> int:
        """Number of U-joints (``n - 1``)."""
        return len(self.sensors)

    def sensor_list(self) -> list[tuple[str, SensorConfig]]:
        """``[("joint 0 pitch", cfg), ("joint 0 yaw", cfg), ...]`` in frame order."""
        return [(f"joint {k} {axis}", pair[i]) for k, pair in enumerate(self.sensors) for i, axis in enumerate(AXES)]

    def validate(self) -> None:
        """Raise :class:`DollError` naming the first bad key."""
        if not self.sensors:
            raise DollError("doll.joints: a doll needs at least one joint")
        if isinstance(self.alpha, bool) or not isinstance(self.alpha, int | float) or not 0 < self.alpha <= 1:
            raise DollError(f"smoothing.alpha: expected a number in (0, 1] (1 = no smoothing), got {self.alpha!r}")
        lo, hi = self.magnitude_band
        if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo < hi <= 16383):
            raise DollError(f"magnitude: expected whole numbers 0 <= min < max <= 16383, got {self.magnitude_band!r}")
        seen: dict[tuple[int, int | None, int | None, int], str] = {}
        for k, pair in enumerate(self.sensors):
            for axis, s in zip(AXES, pair, strict=True):
                _validate_sensor(f"joint[{k}].{axis}", s)
                # Same address on the same bus is only allowed on different mux channels.
                key = (s.bus, s.mux_address, s.mux_channel, s.address)
                if key in seen:
                    raise DollError(f"joint[{k}].{axis}: same bus/mux/address as {seen[key]} ({s.where()})")
                seen[key] = f"joint[{k}].{axis}"


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _validate_sensor(key: str, s: SensorConfig) -> None:
    if not _is_int(s.bus) or s.bus < 0:
        raise DollError(f"{key}.bus: expected a bus number >= 0 (/dev/i2c-N), got {s.bus!r}")
    if not _is_int(s.address) or not 0x08 <= s.address <= 0x77:
        raise DollError(
            f"{key}.address: expected a 7-bit address 0x08..0x77 (AS5048B default 0x40..0x43), got {s.address!r}"
        )
    if (s.mux_address is None) != (s.mux_channel is None):
        raise DollError(f"{key}: mux_address and mux_channel go together (give both or neither)")
    if s.mux_address is not None:
        if not _is_int(s.mux_address) or s.mux_address not in MUX_ADDRESSES:
            raise DollError(f"{key}.mux_address: expected a TCA9548A address 0x70..0x77, got {s.mux_address!r}")
        if not _is_int(s.mux_channel) or not 0 <= s.mux_channel <= 7:  # type: ignore[operator]
            raise DollError(f"{key}.mux_channel: expected 0..7, got {s.mux_channel!r}")
        if s.address == s.mux_address:
            raise DollError(f"{key}.address: 0x{s.address:02x} is the mux's own address")
    if not _is_int(s.zero_counts) or not 0 <= s.zero_counts < COUNTS_PER_TURN:
        raise DollError(f"{key}.zero_counts: expected a whole number 0..16383, got {s.zero_counts!r}")
    if s.sign not in (1, -1) or isinstance(s.sign, bool):
        raise DollError(f"{key}.sign: expected 1 or -1, got {s.sign!r}")
    for name in ("min_deg", "max_deg"):
        v = getattr(s, name)
        if not _is_num(v) or abs(v) > 90.0:
            raise DollError(f"{key}.{name}: expected degrees within -90..90, got {v!r}")
    if not s.min_deg < 0.0 < s.max_deg:
        raise DollError(
            f"{key}: expected min_deg < 0 < max_deg (the range must contain straight), got {s.min_deg}, {s.max_deg}"
        )


_SENSOR_KEYS = ("bus", "address", "mux_address", "mux_channel", "zero_counts", "sign", "min_deg", "max_deg")
_REQUIRED_SENSOR_KEYS = ("bus", "address")


def _sensor_from_table(key: str, table: Any) -> SensorConfig:
    if not isinstance(table, dict):
        raise DollError(f"{key}: expected a table with {', '.join(_SENSOR_KEYS)}")
    unknown = sorted(set(table) - set(_SENSOR_KEYS))
    if unknown:
        raise DollError(f"{key}: unknown key(s) {unknown}; expected {list(_SENSOR_KEYS)}")
    missing = [k for k in _REQUIRED_SENSOR_KEYS if k not in table]
    if missing:
        raise DollError(f"{key}: missing key(s) {missing}")
    for k in ("bus", "address", "mux_address", "mux_channel", "zero_counts", "sign"):
        if k in table and not _is_int(table[k]):
            raise DollError(f"{key}.{k}: expected a whole number, got {table[k]!r}")
    for k in ("min_deg", "max_deg"):
        if k in table and not _is_num(table[k]):
            raise DollError(f"{key}.{k}: expected a number (degrees), got {table[k]!r}")
    values = {k: table[k] for k in _SENSOR_KEYS if k in table}
    for k in ("min_deg", "max_deg"):
        if k in values:
            values[k] = float(values[k])
    cfg = SensorConfig(**values)
    _validate_sensor(key, cfg)
    return cfg


def doll_config_from_dict(data: dict[str, Any]) -> DollConfig:
    """Build a :class:`DollConfig` from a parsed doll file (see the module docstring).

    Raises:
        DollError: naming the first unknown, missing or invalid key.
    """
    unknown = sorted(set(data) - {"doll", "smoothing", "magnitude", "joint"})
    if unknown:
        raise DollError(f"unknown table(s) {unknown}; expected [doll], [smoothing], [magnitude], [[joint]]")
    doll = data.get("doll", {})
    if not isinstance(doll, dict):
        raise DollError("doll: expected a table")
    bad = sorted(set(doll) - {"name", "joints"})
    if bad:
        raise DollError(f"doll: unknown key(s) {bad}; expected ['joints', 'name']")
    name = doll.get("name", "Voodoo doll")
    if not isinstance(name, str):
        raise DollError(f"doll.name: expected a string, got {name!r}")
    joints = data.get("joint")
    if not isinstance(joints, list) or not joints:
        raise DollError("joint: expected one [[joint]] table per U-joint (with [joint.pitch] and [joint.yaw])")
    if "joints" in doll:
        if not _is_int(doll["joints"]) or doll["joints"] < 1:
            raise DollError(f"doll.joints: expected a whole number >= 1, got {doll['joints']!r}")
        if doll["joints"] != len(joints):
            raise DollError(f"doll.joints: says {doll['joints']} but the file has {len(joints)} [[joint]] tables")
    pairs = []
    for k, jt in enumerate(joints):
        if not isinstance(jt, dict):
            raise DollError(f"joint[{k}]: expected a table with pitch and yaw")
        extra = sorted(set(jt) - set(AXES))
        if extra:
            raise DollError(f"joint[{k}]: unknown key(s) {extra}; expected ['pitch', 'yaw']")
        for axis in AXES:
            if axis not in jt:
                raise DollError(f"joint[{k}].{axis}: missing (every joint needs [joint.pitch] and [joint.yaw])")
        pairs.append(
            (_sensor_from_table(f"joint[{k}].pitch", jt["pitch"]), _sensor_from_table(f"joint[{k}].yaw", jt["yaw"]))
        )
    smoothing = data.get("smoothing", {})
    if not isinstance(smoothing, dict) or sorted(set(smoothing) - {"alpha"}):
        raise DollError("smoothing: expected a table with only 'alpha'")
    alpha = smoothing.get("alpha", 0.5)
    if not _is_num(alpha):
        raise DollError(f"smoothing.alpha: expected a number in (0, 1], got {alpha!r}")
    magnitude = data.get("magnitude", {})
    if not isinstance(magnitude, dict) or sorted(set(magnitude) - {"min", "max"}):
        raise DollError("magnitude: expected a table with 'min' and 'max' (counts)")
    band = (magnitude.get("min", DEFAULT_MAGNITUDE_BAND[0]), magnitude.get("max", DEFAULT_MAGNITUDE_BAND[1]))
    for k, v in zip(("min", "max"), band, strict=True):
        if not _is_int(v):
            raise DollError(f"magnitude.{k}: expected a whole number of counts, got {v!r}")
    cfg = DollConfig(tuple(pairs), float(alpha), band, name)
    cfg.validate()
    return cfg


def load_doll_config(path: str | Path) -> DollConfig:
    """Read and validate a doll file.

    Raises:
        DollError: the file is missing, not TOML, or has a bad key (the message names the file and the key).
    """
    path = Path(path)
    data = read_toml_file(path, "the doll file", DollError)
    try:
        return doll_config_from_dict(data)
    except DollError as exc:
        raise DollError(f"{path}: {exc}") from exc


def doll_config_to_toml(cfg: DollConfig) -> str:
    """The doll file text (addresses in hex), which :func:`load_doll_config` reads back to an equal config."""
    cfg.validate()
    lines = [
        "# Voodoo doll description (written by `arcsnake doll calibrate`). Angles in degrees, zero in counts.",
        "[doll]",
        f"name = {_toml_str(cfg.name)}",
        f"joints = {cfg.joints}",
        "",
        "[smoothing]",
        f"alpha = {cfg.alpha!r}",
        "",
        "[magnitude]",
        f"min = {cfg.magnitude_band[0]}",
        f"max = {cfg.magnitude_band[1]}",
    ]
    for pair in cfg.sensors:
        lines += ["", "[[joint]]"]
        for axis, s in zip(AXES, pair, strict=True):
            lines.append(f"[joint.{axis}]")
            lines.append(f"bus = {s.bus}")
            lines.append(f"address = 0x{s.address:02x}")
            if s.mux_address is not None:
                lines.append(f"mux_address = 0x{s.mux_address:02x}")
                lines.append(f"mux_channel = {s.mux_channel}")
            lines.append(f"zero_counts = {s.zero_counts}")
            lines.append(f"sign = {s.sign}")
            lines.append(f"min_deg = {float(s.min_deg)!r}")
            lines.append(f"max_deg = {float(s.max_deg)!r}")
    return "\n".join(lines) + "\n"


def _toml_str(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def save_doll_config(cfg: DollConfig, path: str | Path) -> None:
    """Write a doll file."""
    Path(path).write_text(doll_config_to_toml(cfg), encoding="utf-8")


def default_sensor_map(joints: int, *, bus: int = 1, mux_address: int | None = 0x70) -> DollConfig:
    """A starting sensor map before calibration.

    With a mux: joint ``k`` on channel ``k``, pitch at 0x40 and yaw at 0x41 (A1 high). Without one: consecutive
    addresses from 0x40 (pitch, yaw, pitch, ...), which needs programmed addresses beyond two joints.
    """
    if not _is_int(joints) or joints < 1:
        raise DollError(f"joints: expected a whole number >= 1, got {joints!r}")
    pairs = []
    for k in range(joints):
        if mux_address is not None:
            if joints > 8:
                raise DollError(f"joints: one TCA9548A has 8 channels; {joints} joints need a second mux or bus")
            p = SensorConfig(bus, 0x40, mux_address, k)
            y = SensorConfig(bus, 0x41, mux_address, k)
        else:
            p, y = SensorConfig(bus, 0x40 + 2 * k), SensorConfig(bus, 0x41 + 2 * k)
        pairs.append((p, y))
    cfg = DollConfig(tuple(pairs))
    cfg.validate()
    return cfg


# ------------------------------------------------------------------------------------------------ ranges
def joint_range_from_config(cfg: DollConfig) -> JointRange:
    """The doll's measured range as one :class:`kinematics.JointRange` (a box): the intersection of every
    joint's recorded range, so it is safe for all joints.

    Raises:
        DollError: the ranges do not form a valid range.
    """
    p_min = max(math.radians(pair[0].min_deg) for pair in cfg.sensors)
    p_max = min(math.radians(pair[0].max_deg) for pair in cfg.sensors)
    y_min = max(math.radians(pair[1].min_deg) for pair in cfg.sensors)
    y_max = min(math.radians(pair[1].max_deg) for pair in cfg.sensors)
    rng = JointRange(p_min, p_max, y_min, y_max, "box")
    try:
        rng.validate("doll measured range")
    except GeometryError as exc:
        raise DollError(str(exc)) from exc
    return rng


def check_doll_range(
    measured: JointRange, geometry: SnakeGeometry, *, require_within_doll_limits: bool = False
) -> JointRange:
    """Check the measured doll range against the robot description and return it.

    Raises:
        DollError: the range leaves the robot's range (``geometry.robot_limits``), or, with
            ``require_within_doll_limits``, the configured ``geometry.doll_limits`` (names the bound).
    """
    if not geometry.robot_limits.contains_range(measured):
        raise DollError(
            f"the doll's measured range {_range_deg(measured)} leaves the robot's range "
            f"{_range_deg(geometry.robot_limits)}; recalibrate (a sensor zero or sign is probably wrong)"
        )
    if require_within_doll_limits and not geometry.doll_limits.contains_range(measured):
        raise DollError(
            f"the doll's measured range {_range_deg(measured)} is not inside limits.doll "
            f"{_range_deg(geometry.doll_limits)} ({geometry.doll_limits.shape}); widen limits.doll in the robot "
            "description or limit the doll's travel"
        )
    return measured


def _range_deg(r: JointRange) -> str:
    return (
        f"pitch {math.degrees(r.pitch_min_rad):.1f}..{math.degrees(r.pitch_max_rad):.1f} deg, "
        f"yaw {math.degrees(r.yaw_min_rad):.1f}..{math.degrees(r.yaw_max_rad):.1f} deg"
    )


# ------------------------------------------------------------------------------------------------ runtime
@dataclass(frozen=True)
class DollFrame:
    """One doll sample.

    Attributes:
        stamp: monotonic time of the read, seconds (the doll computer's clock).
        angles: ``(n-1, 2)`` ``[pitch, yaw]`` deflections, radians, kinematics conventions. For an unhealthy
            joint this is its last good value (0 if none) and must not be used.
        healthy: ``(n-1,)`` bool, both sensors of the joint read without a fault.
        faults: per joint ``None`` or what is wrong (``"yaw: magnet too weak (COMP high)"``).
        seq: the stream sequence number when the frame came over the wire (:mod:`voodoo.stream`), else ``None``.
    """

    stamp: float
    angles: np.ndarray
    healthy: np.ndarray
    faults: tuple[str | None, ...] = field(default=())
    seq: int | None = None

    @property
    def joints(self) -> int:
        """Number of joints in the frame."""
        return int(self.angles.shape[0])


def wrap_counts(delta: int) -> int:
    """Wrap a count difference to ``(-8192, 8192]``."""
    d = delta % COUNTS_PER_TURN
    return d - COUNTS_PER_TURN if d > COUNTS_PER_TURN // 2 else d


class AngleFilter:
    """Exponential smoothing of an angle on ``(sin, cos)``: no jump where the angle wraps at +-pi.

    ``alpha`` is the weight of the newest sample (1 = no smoothing). :meth:`reset` restarts from the next sample.
    """

    def __init__(self, alpha: float) -> None:
        if not 0 < alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {alpha!r}")
        self.alpha = alpha
        self._s: float | None = None
        self._c = 1.0

    def reset(self) -> None:
        """Forget the history."""
        self._s = None

    def update(self, angle_rad: float) -> float:
        """Feed one angle (radians); returns the smoothed angle in ``(-pi, pi]``."""
        s, c = math.sin(angle_rad), math.cos(angle_rad)
        if self._s is None:
            self._s, self._c = s, c
        else:
            self._s += self.alpha * (s - self._s)
            self._c += self.alpha * (c - self._c)
        out = math.atan2(self._s, self._c)
        return math.pi if out == -math.pi else out


BusFactory = Callable[[int], Any]
"""``bus_factory(bus_number) -> bus`` (``smbus2.SMBus`` or :class:`voodoo.emulated_bus.EmulatedI2CBus`)."""


class Doll:
    """An opened doll: its sensors, their filters, and :meth:`read`. Build it with :meth:`open`."""

    def __init__(
        self,
        config: DollConfig,
        sensors: Sequence[AS5048B],
        buses: dict[int, Any],
        *,
        clock: Callable[[], float] = time.monotonic,
        combine: bool = True,
    ) -> None:
        self.config = config
        self.sensors = list(sensors)
        self.buses = buses
        self.clock = clock
        self.reader = SensorGroupReader(self.sensors, combine=combine)
        self._filters = [AngleFilter(config.alpha) for _ in self.sensors]
        self._last = np.zeros((config.joints, 2))

    @property
    def joints(self) -> int:
        """Number of U-joints."""
        return self.config.joints

    @classmethod
    def open(
        cls,
        config: DollConfig,
        bus_factory: BusFactory,
        *,
        clock: Callable[[], float] = time.monotonic,
        combine: bool = True,
    ) -> Doll:
        """Open every bus once, build the sensors (sharing one mux object per bus and mux address) and check that
        every configured sensor answers.

        Raises:
            DollError: ``"joint 2 yaw: no AS5048B answers at bus 1 address 0x41 (mux 0x70 ch 3)"`` for the
                first sensor (or mux) that does not answer; every opened bus is closed again.
        """
        config.validate()
        buses: dict[int, Any] = {}
        muxes: dict[tuple[int, int], TCA9548A] = {}
        sensors: list[AS5048B] = []
        try:
            for _label, s in config.sensor_list():
                if s.bus not in buses:
                    try:
                        buses[s.bus] = bus_factory(s.bus)
                    except OSError as exc:
                        raise DollError(f"cannot open I2C bus {s.bus} (/dev/i2c-{s.bus}): {exc}") from exc
                bus = buses[s.bus]
                channel = None
                if s.mux_address is not None:
                    mux = muxes.setdefault((s.bus, s.mux_address), TCA9548A(bus, s.mux_address))
                    channel = mux.channel(s.mux_channel)  # type: ignore[arg-type]
                sensors.append(AS5048B(bus, s.address, mux=channel, magnitude_band=config.magnitude_band))
            for (label, s), sensor in zip(config.sensor_list(), sensors, strict=True):
                if sensor.mux is not None:
                    try:
                        sensor.mux.select()
                    except OSError as exc:
                        raise DollError(
                            f"{label}: the mux at bus {s.bus} address 0x{s.mux_address:02x} does not answer ({exc})"
                        ) from exc
                reading = sensor.read()
                if reading.raw < 0:
                    raise DollError(f"{label}: no AS5048B answers at {s.where()} ({reading.fault})")
        except BaseException:
            for bus in buses.values():
                _close(bus)
            raise
        return cls(config, sensors, buses, clock=clock, combine=combine)

    def read_raw(self) -> list[AS5048BReading]:
        """One reading per sensor in frame order (joint 0 pitch, joint 0 yaw, ...), no zero/sign/smoothing."""
        return self.reader.read()

    def angles_from_readings(self, readings: Sequence[AS5048BReading], stamp: float) -> DollFrame:
        """Apply zero offsets, signs, wrapping and smoothing to readings in frame order."""
        n = self.joints
        angles = self._last.copy()
        healthy = np.ones(n, dtype=bool)
        faults: list[str | None] = [None] * n
        for i, ((_label, cfg), reading) in enumerate(zip(self.config.sensor_list(), readings, strict=True)):
            k, axis = divmod(i, 2)
            if not reading.ok:
                healthy[k] = False
                text = f"{AXES[axis]}: {reading.fault}"
                faults[k] = text if faults[k] is None else f"{faults[k]}; {text}"
                self._filters[i].reset()
                continue
            deflection = cfg.sign * wrap_counts(reading.raw - cfg.zero_counts) * RAD_PER_COUNT
            angles[k, axis] = self._filters[i].update(deflection)
        self._last = angles.copy()
        angles.setflags(write=False)
        healthy.setflags(write=False)
        return DollFrame(stamp, angles, healthy, tuple(faults))

    def read(self) -> DollFrame:
        """Read every sensor (as few ``i2c_rdwr`` calls as the adapter allows) and return a frame."""
        stamp = self.clock()
        return self.angles_from_readings(self.read_raw(), stamp)

    def with_config(self, config: DollConfig) -> Doll:
        """The same open sensors with another calibration (same sensor map); filters restart."""
        if _sensor_map(config) != _sensor_map(self.config):
            raise DollError("with_config: the sensor map differs from the opened doll's; open the doll again")
        return Doll(config, self.sensors, self.buses, clock=self.clock, combine=self.reader.combine)

    def close(self) -> None:
        """Close every bus this doll opened."""
        for bus in self.buses.values():
            _close(bus)

    def __enter__(self) -> Doll:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _sensor_map(cfg: DollConfig) -> list[tuple[int, int, int | None, int | None]]:
    return [(s.bus, s.address, s.mux_address, s.mux_channel) for _, s in cfg.sensor_list()]


def _close(bus: Any) -> None:
    close = getattr(bus, "close", None)
    if close:
        close()


def replace_sensor(cfg: DollConfig, joint: int, axis: int, **changes: Any) -> DollConfig:
    """A copy of ``cfg`` with one sensor's fields changed (used by calibration)."""
    pairs = [list(p) for p in cfg.sensors]
    pairs[joint][axis] = replace(pairs[joint][axis], **changes)
    return replace(cfg, sensors=tuple((p[0], p[1]) for p in pairs))


__all__ = [
    "AXES",
    "AngleFilter",
    "BusFactory",
    "Doll",
    "DollConfig",
    "DollError",
    "DollFrame",
    "SensorConfig",
    "check_doll_range",
    "default_sensor_map",
    "doll_config_from_dict",
    "doll_config_to_toml",
    "joint_range_from_config",
    "load_doll_config",
    "replace_sensor",
    "save_doll_config",
    "wrap_counts",
]
