"""Open a doll attached to this machine: real I2C adapters through smbus2, or an emulated demo doll.

Both ``arcsnake doll stream`` (on the doll's computer) and ``arcsnake sim --doll ...`` (a doll plugged into the
operator station itself) open their doll here, so the two read it the same way.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from kinematics import SnakeGeometry

from .doll import (
    Doll,
    DollConfig,
    DollError,
    DollFrame,
    check_doll_range,
    default_sensor_map,
    joint_range_from_config,
    load_doll_config,
)
from .emulated_bus import EmulatedDoll, demo_pose

log = logging.getLogger(__name__)


def smbus_factory(number: int) -> Any:
    """Open ``/dev/i2c-<number>`` with ``smbus2``."""
    from smbus2 import SMBus

    return SMBus(number)


class AnimatedDoll:
    """An emulated doll moving along :func:`voodoo.emulated_bus.demo_pose` (for demos without hardware)."""

    def __init__(self, doll: Doll, emulated: EmulatedDoll, clock: Callable[[], float] = time.monotonic) -> None:
        self.doll, self.emulated, self.clock = doll, emulated, clock
        self.t0 = clock()

    @property
    def joints(self) -> int:
        """Number of joints."""
        return self.doll.joints

    def read(self) -> DollFrame:
        """Move the emulated magnets to the demo pose at the current time, then read the doll."""
        self.emulated.set_pose(demo_pose(self.clock() - self.t0, self.doll.joints))
        return self.doll.read()

    def close(self) -> None:
        """Close the doll's (emulated) buses."""
        self.doll.close()


def open_doll(cfg: DollConfig, emulated: bool) -> tuple[Doll, EmulatedDoll | None]:
    """Open the doll described by ``cfg`` on real buses, or on emulated ones holding exactly its sensors.

    Raises:
        DollError: a sensor or bus does not answer (the message names it).
    """
    if emulated:
        emu = EmulatedDoll(cfg)
        return Doll.open(cfg, emu.bus_factory), emu
    return Doll.open(cfg, smbus_factory), None


def parse_doll_spec(spec: str) -> tuple[str, int | None]:
    """Parse ``--doll``: ``"emulated"``, ``"i2c"`` (the doll file's buses) or ``"i2c:N"`` (every sensor on bus N).

    Returns:
        ``("emulated", None)``, ``("i2c", None)`` or ``("i2c", N)``.

    Raises:
        DollError: anything else, with the accepted forms.
    """
    text = spec.strip().lower()
    if text == "emulated":
        return "emulated", None
    if text == "i2c":
        return "i2c", None
    if text.startswith("i2c:"):
        tail = text[4:]
        if tail.isdigit():
            return "i2c", int(tail)
    raise DollError(f"--doll: expected 'emulated', 'i2c' or 'i2c:BUS' (e.g. i2c:1), got {spec!r}")


def open_local_doll(spec: str, config_path: str | None, geometry: SnakeGeometry) -> AnimatedDoll | Doll:
    """Open the doll a ``--doll SPEC [--doll-config FILE]`` pair names, checked against the robot.

    The doll must have the robot's joint count, and the range its calibration measured must lie inside the
    robot's joint range (a range beyond it means a wrong zero or sign). Doll input is projected into the robot
    description's ``limits.doll`` by the station's safety filter whatever the doll's own range.

    Args:
        spec: ``"emulated"``, ``"i2c"`` or ``"i2c:N"`` (see :func:`parse_doll_spec`).
        config_path: the doll file (required for ``i2c``; optional for ``emulated``, which otherwise emulates a
            default doll with a TCA9548A mux on bus 1).
        geometry: the robot.

    Returns:
        A frame source with ``joints``, ``read()`` and ``close()``.

    Raises:
        DollError: a bad spec, a missing or bad doll file, a joint-count, range or bus mismatch, a sensor that
            does not answer.
    """
    joints = geometry.joints
    kind, bus = parse_doll_spec(spec)
    if config_path:
        cfg = load_doll_config(config_path)
    elif kind == "emulated":
        cfg = default_sensor_map(joints, bus=1, mux_address=0x70)
    else:
        raise DollError("--doll i2c needs --doll-config doll.toml (make one with `arcsnake doll calibrate`)")
    if cfg.joints != joints:
        raise DollError(f"the doll file describes {cfg.joints} joints but the robot has {joints}")
    for k, pair in enumerate(cfg.sensors):  # joint by joint: one badly calibrated joint must not hide
        one = replace(cfg, sensors=(pair,))
        try:
            check_doll_range(joint_range_from_config(one), geometry)
        except DollError as exc:
            raise DollError(f"joint {k}: {exc}") from None
        try:
            check_doll_range(joint_range_from_config(one), geometry, require_within_doll_limits=True)
        except DollError as exc:  # safe (doll input is projected into limits.doll), but the operator should know
            log.warning("joint %d: %s; its input will be clamped to limits.doll", k, exc)
    if bus is not None:
        for label, sensor in cfg.sensor_list():
            if sensor.bus != bus:
                raise DollError(
                    f"{label}: the doll file puts this sensor on bus {sensor.bus}, but --doll says i2c:{bus}"
                )
    doll, emu = open_doll(cfg, emulated=kind == "emulated")
    return AnimatedDoll(doll, emu) if emu is not None else doll
