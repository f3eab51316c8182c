"""An emulated I2C bus of AS5048B sensors (and TCA9548A switches) behind the ``smbus2.SMBus`` interface.

:class:`EmulatedI2CBus` takes real ``smbus2.i2c_msg`` objects in :meth:`~EmulatedI2CBus.i2c_rdwr` and offers the
SMBus calls the project uses, so the real driver (:mod:`voodoo.as5048b`) runs against it unchanged. The models
follow the datasheets byte for byte where the datasheets say something:

* :class:`EmulatedAS5048B`: 256 register addresses with an auto-incrementing address pointer (random and
  sequential reads, page writes, wrapping 0xFF -> 0x00); AGC (0xFA), diagnostics (0xFB: OCF/COF/COMP low/COMP
  high), magnitude (0xFC/0xFD), angle (0xFE/0xFF, zero-corrected); volatile zero registers (0x16/0x17); the slave
  address register (0x15: bits 4:0 -> address bits 6:2 with bit 4 inverted, A2/A1 pins -> bits 1:0) and the
  programming control register (0x03) with the zero-position (0x01 then 0x08) and slave-address (0xFD then 0x08)
  burn sequences. Burned fuses survive :meth:`~EmulatedAS5048B.power_cycle`; fuses only ever go 0 -> 1.
  Unused addresses read 0 and ignore writes (not specified by the datasheet).
* :class:`EmulatedTCA9548A`: one control byte (bit n = channel n), the last byte written wins, and the new
  selection takes effect at the STOP that ends the transaction (TI datasheet, "Control Register").
* The bus: an address nobody acknowledges raises ``OSError(errno.EREMOTEIO)`` (121, what Linux adapters return
  for a NACK) and aborts the rest of the transfer, as the kernel does; several devices answering the same address
  drive the open-drain lines together (data is ANDed). More than ``max_msgs`` messages in one ``i2c_rdwr`` fail
  with ``EINVAL`` when above the Linux limit of 42, else ``EOPNOTSUPP`` (an adapter quirk).

Scripting hooks: :meth:`EmulatedAS5048B.set_angle_counts`, :meth:`~EmulatedAS5048B.set_angle_rad`,
:meth:`~EmulatedAS5048B.inject` (``"weak"``, ``"strong"``, ``"cof"``, ``"ocf"``, ``"dropout"``) and
:meth:`~EmulatedAS5048B.set_magnitude`.

:func:`transaction_bits` / :func:`bus_time_s` turn transaction sizes into bus time at 100/400 kHz.
"""

from __future__ import annotations

import ctypes
import errno
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from smbus2.smbus2 import I2C_M_RD

from .as5048b import (
    COUNTS_PER_TURN,
    DIAG_COF,
    DIAG_COMP_HIGH,
    DIAG_COMP_LOW,
    DIAG_OCF,
    LINUX_MAX_RDWR_MSGS,
    PROG_BURN,
    PROG_ENABLE,
    PROG_SPECIAL_ADDRESS_MODE,
    PROG_VERIFY,
    REG_AGC,
    REG_ANGLE_HI,
    REG_ANGLE_LO,
    REG_DIAGNOSTICS,
    REG_MAGNITUDE_HI,
    REG_MAGNITUDE_LO,
    REG_PROGRAMMING,
    REG_SLAVE_ADDRESS,
    REG_ZERO_HI,
    REG_ZERO_LO,
    address_from_register,
    pack14,
    split14,
)

FAULTS = ("weak", "strong", "cof", "ocf", "dropout")
"""Fault names accepted by :meth:`EmulatedAS5048B.inject`."""
SMBUS_BLOCK_MAX = 32
"""``I2C_SMBUS_BLOCK_MAX``: the longest SMBus block transfer."""


# ------------------------------------------------------------------------------------------------ devices
class EmulatedAS5048B:
    """One AS5048B: register file, address pointer, OTP fuses and a scripted magnet.

    Args:
        pins: the A2/A1 pin state, ``A2 << 1 | A1`` (0..3): the two low address bits.
        angle_counts: the magnet's mechanical angle, counts 0..16383 (before the zero correction).
        magnitude: CORDIC magnitude, counts.
        agc: AGC value 0..255 for a healthy magnet.
        otp_address: already-burned address fuses (bits 4:0), 0 for a new sensor.
        otp_zero: already-burned zero-position fuses, counts.
        name: a label for tests and messages.
    """

    def __init__(
        self,
        pins: int = 0,
        *,
        angle_counts: int = 0,
        magnitude: int = 4000,
        agc: int = 120,
        otp_address: int = 0,
        otp_zero: int = 0,
        name: str | None = None,
    ) -> None:
        if not 0 <= pins <= 3:
            raise ValueError(f"pins must be A2 << 1 | A1 in 0..3, got {pins!r}")
        self.pins = pins
        self.name = name or f"as5048b-pins{pins}"
        self.otp_address = otp_address & 0x1F
        self.otp_zero = otp_zero & 0x3FFF
        self.otp_address_burned = bool(otp_address)
        self.otp_zero_burned = bool(otp_zero)
        self.burn_log: list[tuple[str, int]] = []
        self.healthy_magnitude = magnitude
        self.healthy_agc = agc
        self.fault: str | None = None
        self._angle = 0
        self._last_valid_angle = 0
        self.set_angle_counts(angle_counts)
        self.power_cycle()

    # ---------------------------------------------------------------------------------- scripting
    def set_angle_counts(self, counts: int) -> None:
        """Place the magnet at ``counts`` (any integer; taken modulo 16384)."""
        self._angle = int(counts) % COUNTS_PER_TURN
        if self.fault != "cof":
            self._last_valid_angle = self._angle

    def set_angle_rad(self, angle_rad: float) -> None:
        """Place the magnet at ``angle_rad`` (radians, any value; rounded to the nearest count)."""
        self.set_angle_counts(round(angle_rad / (2.0 * math.pi) * COUNTS_PER_TURN))

    @property
    def angle_counts(self) -> int:
        """The magnet's mechanical angle, counts (before the zero correction)."""
        return self._angle

    def set_magnitude(self, magnitude: int) -> None:
        """Set the healthy CORDIC magnitude (counts), e.g. to test the driver's magnitude band."""
        self.healthy_magnitude = int(magnitude) & 0x3FFF

    def inject(self, fault: str | None) -> None:
        """Inject a fault: ``"weak"`` (COMP high, AGC 255, low magnitude), ``"strong"`` (COMP low, AGC 0),
        ``"cof"`` (CORDIC overflow; the angle freezes at the last valid value), ``"ocf"`` (offset compensation
        not finished), ``"dropout"`` (stops acknowledging) or ``None`` (healthy)."""
        if fault is not None and fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}; expected one of {FAULTS} or None")
        self.fault = fault

    def clear_faults(self) -> None:
        """Back to a healthy magnet."""
        self.inject(None)

    def power_cycle(self) -> None:
        """Power off and on: volatile registers reload from the fuses, the pointer and programming mode reset."""
        self.regs = bytearray(256)
        self.regs[REG_SLAVE_ADDRESS] = self.otp_address
        self.regs[REG_ZERO_HI], self.regs[REG_ZERO_LO] = split14(self.otp_zero)
        self.pointer = 0
        self._prog_mode: str | None = None
        self._address_reg_effective = self.otp_address

    # ---------------------------------------------------------------------------------- bus side
    @property
    def address(self) -> int:
        """The 7-bit address the sensor answers at now."""
        return address_from_register(self._address_reg_effective, self.pins)

    @property
    def acknowledges(self) -> bool:
        """Whether the sensor drives ACK (``False`` while a dropout is injected)."""
        return self.fault != "dropout"

    def _zero(self) -> int:
        return pack14(self.regs[REG_ZERO_HI], self.regs[REG_ZERO_LO])

    def _snapshot(self) -> bytearray:
        regs = bytearray(self.regs)
        diag = DIAG_OCF
        magnitude, agc = self.healthy_magnitude, self.healthy_agc
        angle = self._angle
        if self.fault == "weak":
            diag |= DIAG_COMP_HIGH
            magnitude, agc = min(magnitude, 200), 255
        elif self.fault == "strong":
            diag |= DIAG_COMP_LOW
            agc = 0
        elif self.fault == "cof":
            diag |= DIAG_COF
            angle = self._last_valid_angle
        elif self.fault == "ocf":
            diag &= ~DIAG_OCF
        out = (angle - self._zero()) % COUNTS_PER_TURN
        regs[REG_AGC] = agc & 0xFF
        regs[REG_DIAGNOSTICS] = diag
        regs[REG_MAGNITUDE_HI], regs[REG_MAGNITUDE_LO] = split14(magnitude & 0x3FFF)
        regs[REG_ANGLE_HI], regs[REG_ANGLE_LO] = split14(out)
        return regs

    def i2c_write(self, data: bytes) -> None:
        """A write message: the first byte loads the address pointer, the rest are written with auto-increment."""
        if not data:
            return
        self.pointer = data[0]
        for value in data[1:]:
            self._write_register(self.pointer, value)
            self.pointer = (self.pointer + 1) & 0xFF

    def i2c_read(self, length: int) -> bytes:
        """A read message: ``length`` bytes from the pointer on, auto-incrementing (one consistent snapshot)."""
        regs = self._snapshot()
        out = bytearray()
        for _ in range(length):
            out.append(regs[self.pointer])
            self.pointer = (self.pointer + 1) & 0xFF
        return bytes(out)

    def on_stop(self) -> None:
        """The STOP that ends a transaction: a new slave-address register value takes effect."""
        self._address_reg_effective = self.regs[REG_SLAVE_ADDRESS] & 0x1F

    def _write_register(self, register: int, value: int) -> None:
        if register == REG_PROGRAMMING:
            self._programming(value)
        elif register == REG_SLAVE_ADDRESS:
            self.regs[register] = value & 0x1F
        elif register == REG_ZERO_HI:
            self.regs[register] = value
        elif register == REG_ZERO_LO:
            self.regs[register] = value & 0x3F
        # Read-only and unused registers ignore writes.

    def _programming(self, value: int) -> None:
        self.regs[REG_PROGRAMMING] = value
        if value == PROG_SPECIAL_ADDRESS_MODE:
            self._prog_mode = "address"
        elif value & PROG_BURN:
            if self._prog_mode == "address":
                self.otp_address |= self.regs[REG_SLAVE_ADDRESS] & 0x1F  # fuses only go 0 -> 1
                self.otp_address_burned = True
                self.burn_log.append(("address", self.otp_address))
            elif self._prog_mode == "zero":
                self.otp_zero |= self._zero()
                self.otp_zero_burned = True
                self.burn_log.append(("zero", self.otp_zero))
            # A burn without programming enabled does nothing.
        elif value & PROG_VERIFY:
            self.regs[REG_ZERO_HI], self.regs[REG_ZERO_LO] = split14(self.otp_zero)
            if self.otp_address_burned:
                self.regs[REG_SLAVE_ADDRESS] = self.otp_address
        elif value & PROG_ENABLE:
            self._prog_mode = "zero"
        elif value == 0:
            self._prog_mode = None

    def __repr__(self) -> str:
        return f"EmulatedAS5048B({self.name!r}, address=0x{self.address:02x}, angle={self._angle}, fault={self.fault})"


class EmulatedTCA9548A:
    """A TCA9548A switch: ``channels[n]`` are the devices behind channel ``n`` (0..7)."""

    def __init__(self, address: int = 0x70) -> None:
        if not 0x70 <= address <= 0x77:
            raise ValueError(f"TCA9548A address must be 0x70..0x77, got {address!r}")
        self.address = address
        self.control = 0
        self._pending: int | None = None
        self.channels: dict[int, list[EmulatedAS5048B]] = {n: [] for n in range(8)}
        self.acknowledges = True
        self.writes = 0

    def add(self, device: EmulatedAS5048B, channel: int) -> EmulatedAS5048B:
        """Put ``device`` behind ``channel``."""
        if channel not in self.channels:
            raise ValueError(f"TCA9548A channel must be 0..7, got {channel!r}")
        self.channels[channel].append(device)
        return device

    def connected(self) -> list[EmulatedAS5048B]:
        """Devices on the channels enabled now."""
        return [d for n, devs in self.channels.items() if self.control >> n & 1 for d in devs]

    def i2c_write(self, data: bytes) -> None:
        """Latch the last byte written; it takes effect at the STOP."""
        if data:
            self._pending = data[-1]
            self.writes += 1

    def i2c_read(self, length: int) -> bytes:
        """Reads return the control register."""
        return bytes([self.control]) * length

    def on_stop(self) -> None:
        """Apply the latched selection."""
        if self._pending is not None:
            self.control, self._pending = self._pending, None

    def power_cycle(self) -> None:
        """Power-up default: no channel selected."""
        self.control, self._pending = 0, None


# ------------------------------------------------------------------------------------------------ bus
@dataclass(frozen=True)
class Message:
    """One message of a recorded transaction: address, direction and data length (bytes after the address)."""

    address: int
    is_read: bool
    length: int
    acked: bool = True


class EmulatedI2CBus:
    """An ``smbus2.SMBus`` stand-in over emulated devices.

    Args:
        devices: AS5048Bs directly on the bus.
        muxes: TCA9548A switches on the bus (their devices hang off their ``channels``).
        max_msgs: messages one ``i2c_rdwr`` accepts (42 on Linux; 2 models an adapter that only does
            write-then-read).
        record: keep the last ``record`` transactions in :attr:`log` (0 keeps none).
    """

    def __init__(
        self,
        devices: Iterable[EmulatedAS5048B] = (),
        *,
        muxes: Iterable[EmulatedTCA9548A] = (),
        max_msgs: int = LINUX_MAX_RDWR_MSGS,
        record: int = 10_000,
    ) -> None:
        self.devices: list[EmulatedAS5048B] = list(devices)
        self.muxes: list[EmulatedTCA9548A] = list(muxes)
        self.max_msgs = max_msgs
        self.log: deque[tuple[Message, ...]] = deque(maxlen=record or None)
        self._record = record > 0
        self.transactions = 0
        self.closed = False

    # ---------------------------------------------------------------------------------- topology
    def add(self, device: EmulatedAS5048B, *, mux: EmulatedTCA9548A | None = None, channel: int | None = None):
        """Attach ``device`` to the bus, or behind ``mux`` channel ``channel``; returns the device."""
        if mux is None:
            self.devices.append(device)
        else:
            if mux not in self.muxes:
                self.muxes.append(mux)
            if channel is None:
                raise ValueError("a device behind a mux needs a channel (0..7)")
            mux.add(device, channel)
        return device

    def all_sensors(self) -> list[EmulatedAS5048B]:
        """Every AS5048B, on the bus and behind every mux channel."""
        return self.devices + [d for m in self.muxes for devs in m.channels.values() for d in devs]

    def power_cycle(self) -> None:
        """Power-cycle every device."""
        for dev in self.all_sensors():
            dev.power_cycle()
        for mux in self.muxes:
            mux.power_cycle()

    def _responders(self, address: int) -> list[Any]:
        visible: list[Any] = [d for d in self.devices if d.acknowledges]
        for mux in self.muxes:
            if mux.acknowledges:
                visible.append(mux)
                visible.extend(d for d in mux.connected() if d.acknowledges)
        return [d for d in visible if d.address == address]

    def _check_open(self) -> None:
        if self.closed:
            raise OSError(errno.EBADF, "the emulated bus is closed")

    def _transfer(self, parts: Sequence[tuple[int, bool, bytes | int]]) -> list[bytes]:
        """Run one transaction (START, messages with repeated STARTs, STOP). Returns the data of read parts."""
        self._check_open()
        self.transactions += 1
        record: list[Message] = []
        touched: list[Any] = []
        results: list[bytes] = []
        try:
            for address, is_read, payload in parts:
                responders = self._responders(address)
                length = payload if isinstance(payload, int) else len(payload)
                record.append(Message(address, is_read, length, bool(responders)))
                if not responders:
                    raise OSError(errno.EREMOTEIO, f"Remote I/O error (no acknowledge at 0x{address:02x})")
                touched.extend(r for r in responders if r not in touched)
                if is_read:
                    data = [r.i2c_read(length) for r in responders]
                    results.append(bytes(_wired_and(data)))
                else:
                    for r in responders:
                        r.i2c_write(bytes(payload))  # type: ignore[arg-type]
        finally:
            for r in touched:
                r.on_stop()
            if self._record:
                self.log.append(tuple(record))
        return results

    # ---------------------------------------------------------------------------------- smbus2 API
    def i2c_rdwr(self, *i2c_msgs: Any) -> None:
        """Combined transfer of ``smbus2.i2c_msg`` messages (repeated STARTs, one STOP); read buffers are filled."""
        self._check_open()
        if not i2c_msgs:
            raise OSError(errno.EINVAL, "i2c_rdwr needs at least one message")
        if len(i2c_msgs) > self.max_msgs:
            code = errno.EINVAL if len(i2c_msgs) > LINUX_MAX_RDWR_MSGS else errno.EOPNOTSUPP
            raise OSError(code, f"{len(i2c_msgs)} messages in one transfer; this adapter takes {self.max_msgs}")
        parts: list[tuple[int, bool, bytes | int]] = []
        for m in i2c_msgs:
            if m.flags & I2C_M_RD:
                parts.append((m.addr, True, int(m.len)))
            else:
                parts.append((m.addr, False, bytes(m)))
        reads = [m for m in i2c_msgs if m.flags & I2C_M_RD]
        results = self._transfer(parts)
        for m, data in zip(reads, results, strict=False):
            ctypes.memmove(m.buf, data, len(data))

    def read_byte(self, i2c_addr: int, force: bool | None = None) -> int:
        """Receive one byte (from the device's current pointer)."""
        return self._transfer([(i2c_addr, True, 1)])[0][0]

    def write_byte(self, i2c_addr: int, value: int, force: bool | None = None) -> None:
        """Send one byte (for an AS5048B: loads the address pointer)."""
        self._transfer([(i2c_addr, False, bytes([value & 0xFF]))])

    def read_byte_data(self, i2c_addr: int, register: int, force: bool | None = None) -> int:
        """SMBus read byte: write the register, repeated START, read one byte."""
        return self._transfer([(i2c_addr, False, bytes([register])), (i2c_addr, True, 1)])[0][0]

    def write_byte_data(self, i2c_addr: int, register: int, value: int, force: bool | None = None) -> None:
        """SMBus write byte: register then value."""
        self._transfer([(i2c_addr, False, bytes([register, value & 0xFF]))])

    def read_word_data(self, i2c_addr: int, register: int, force: bool | None = None) -> int:
        """SMBus read word: two bytes, assembled LITTLE-endian (``b0 | b1 << 8``) like the real ioctl.

        For the AS5048B's big-endian 14-bit registers this is wrong; the driver never uses it.
        """
        data = self._transfer([(i2c_addr, False, bytes([register])), (i2c_addr, True, 2)])[0]
        return data[0] | data[1] << 8

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int, force: bool | None = None) -> list[int]:
        """I2C block read: write the register, repeated START, read ``length`` (<= 32) bytes."""
        if length > SMBUS_BLOCK_MAX:
            raise ValueError(f"Desired block length over {SMBUS_BLOCK_MAX} bytes")
        return list(self._transfer([(i2c_addr, False, bytes([register])), (i2c_addr, True, length)])[0])

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int], force: bool | None = None):
        """I2C block write: register then up to 32 bytes."""
        if len(data) > SMBUS_BLOCK_MAX:
            raise ValueError(f"Data length cannot exceed {SMBUS_BLOCK_MAX} bytes")
        self._transfer([(i2c_addr, False, bytes([register, *(b & 0xFF for b in data)]))])

    def close(self) -> None:
        """Close the bus; later calls raise ``OSError(EBADF)``."""
        self.closed = True

    def __enter__(self) -> EmulatedI2CBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _wired_and(chunks: Sequence[bytes]) -> bytearray:
    out = bytearray(chunks[0])
    for chunk in chunks[1:]:
        for i, b in enumerate(chunk):
            out[i] &= b
    return out


# ------------------------------------------------------------------------------------------------ bus time
STANDARD_MODE_HZ = 100_000
FAST_MODE_HZ = 400_000
T_BUF_S = {STANDARD_MODE_HZ: 4.7e-6, FAST_MODE_HZ: 1.3e-6}
"""Bus free time between a STOP and the next START (NXP UM10204, I2C-bus specification, Table 10)."""


def transaction_bits(messages: Sequence[tuple[bool, int]]) -> int:
    """SCL periods of one transaction made of ``(is_read, data_bytes)`` messages.

    Counts START, a repeated START before each further message and STOP as one period each, then per message the
    address byte (7 address bits + R/W + ACK = 9 clocks) and 9 clocks per data byte (8 bits + ACK/NACK).
    """
    if not messages:
        raise ValueError("a transaction has at least one message")
    clocks = 1 + (len(messages) - 1) + 1  # START, repeated STARTs, STOP
    for _is_read, n in messages:
        if n < 0:
            raise ValueError(f"data length must be >= 0 bytes, got {n}")
        clocks += 9 + 9 * n
    return clocks


def bus_time_s(transactions: Iterable[Sequence[tuple[bool, int]]], clock_hz: float) -> float:
    """Seconds the bus is busy for ``transactions`` at ``clock_hz``, including the bus-free time between them.

    Ignores clock stretching, rise times and host/driver gaps between transactions (so it is a lower bound).
    """
    if clock_hz <= 0:
        raise ValueError(f"clock must be positive (Hz), got {clock_hz}")
    t_buf = T_BUF_S.get(int(clock_hz), 1.3e-6)
    total = 0.0
    count = 0
    for tr in transactions:
        total += transaction_bits(tr) / clock_hz
        count += 1
    return total + max(0, count - 1) * t_buf


def recorded_transactions(log: Iterable[tuple[Message, ...]]) -> list[list[tuple[bool, int]]]:
    """The ``(is_read, length)`` form of an :class:`EmulatedI2CBus` log, for :func:`bus_time_s`."""
    return [[(m.is_read, m.length) for m in tr] for tr in log]


# ------------------------------------------------------------------------------------------------ whole doll
class EmulatedDoll:
    """Emulated buses holding every sensor of a doll description, and a way to pose the doll.

    Sensors at addresses outside 0x40..0x43 are created with those addresses already burned into their fuses;
    muxes are created at the configured addresses. :meth:`bus_factory` is what :meth:`voodoo.doll.Doll.open`
    takes. :meth:`set_pose` places every magnet so that the doll reads the given deflections (the inverse of the
    zero offset and sign in the description).
    """

    def __init__(self, config: Any) -> None:
        from .as5048b import register_for_address

        self.config = config
        self.buses: dict[int, EmulatedI2CBus] = {}
        self._muxes: dict[tuple[int, int], EmulatedTCA9548A] = {}
        self.sensors: list[EmulatedAS5048B] = []
        for label, s in config.sensor_list():
            bus = self.buses.setdefault(s.bus, EmulatedI2CBus())
            programmed = s.address not in range(0x40, 0x44)
            dev = EmulatedAS5048B(
                s.address & 0x03,
                angle_counts=s.zero_counts,
                otp_address=register_for_address(s.address) if programmed else 0,
                name=label,
            )
            if s.mux_address is None:
                bus.add(dev)
            else:
                key = (s.bus, s.mux_address)
                if key not in self._muxes:
                    self._muxes[key] = EmulatedTCA9548A(s.mux_address)
                bus.add(dev, mux=self._muxes[key], channel=s.mux_channel)
            self.sensors.append(dev)

    def bus_factory(self, number: int) -> EmulatedI2CBus:
        """The emulated bus ``number`` (reopened if it was closed); ``OSError(ENOENT)`` if the doll has none."""
        if number not in self.buses:
            raise OSError(errno.ENOENT, f"No such file or directory: '/dev/i2c-{number}' (emulated)")
        bus = self.buses[number]
        bus.closed = False
        return bus

    def sensor(self, joint: int, axis: int) -> EmulatedAS5048B:
        """The emulated sensor of ``joint`` (0 = head side), ``axis`` 0 = pitch, 1 = yaw."""
        return self.sensors[2 * joint + axis]

    def set_pose(self, angles: Any) -> None:
        """Place the magnets for ``(n-1, 2)`` ``[pitch, yaw]`` deflections in radians."""
        for i, (_label, s) in enumerate(self.config.sensor_list()):
            k, axis = divmod(i, 2)
            a = float(angles[k][axis])
            self.sensors[i].set_angle_counts(s.zero_counts + round(s.sign * a / (2 * math.pi) * COUNTS_PER_TURN))


def demo_pose(t: float, joints: int, amplitude_rad: float = 0.5) -> list[list[float]]:
    """A slow travelling wave for demos: ``(joints, 2)`` deflections in radians at time ``t`` (seconds)."""
    return [
        [amplitude_rad * 0.4 * math.sin(0.7 * t + k), amplitude_rad * math.sin(1.1 * t - 0.8 * k)]
        for k in range(joints)
    ]


__all__ = [
    "FAST_MODE_HZ",
    "FAULTS",
    "STANDARD_MODE_HZ",
    "EmulatedAS5048B",
    "EmulatedDoll",
    "EmulatedI2CBus",
    "EmulatedTCA9548A",
    "Message",
    "bus_time_s",
    "demo_pose",
    "recorded_transactions",
    "transaction_bits",
]
