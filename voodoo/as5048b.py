"""AS5048B 14-bit magnetic angle sensor over I2C (``smbus2``), with TCA9548A mux support and OTP address burning.

Register map (ams AS5048A/AS5048B datasheet v1-11, 2018-Jan-29, "Register Map" pp. 25-26 and
"I²C Slave address" p. 26; programming procedure p. 28; diagnostics p. 29):

=======  ============================  ==========================================================================
address  register                      content
=======  ============================  ==========================================================================
0x03     programming control           bit 0 programming enable, bit 3 burn, bit 6 verify
0x15     I2C slave address (OTP)       bits 4:0 = address bits 6:2; bit 4 is internally inverted (reads 0 by
                                       default, so the default address is ``0b10000_A2_A1`` = 0x40..0x43)
0x16     zero position hi (OTP)        zero <13:6>
0x17     zero position lo (OTP)        zero <5:0>
0xFA     AGC                           0 = strong field ... 255 = weak field
0xFB     diagnostics                   bit 0 OCF (1 = offset compensation finished), bit 1 COF (CORDIC overflow:
                                       angle and magnitude invalid), bit 2 COMP low (field too strong),
                                       bit 3 COMP high (field too weak)
0xFC/FD  magnitude                     <13:6> then <5:0>
0xFE/FF  angle                         <13:6> then <5:0> (includes the zero-position correction)
=======  ============================  ==========================================================================

Reads are ONE transaction per sensor: ``i2c_rdwr(write(addr, [0xFA]), read(addr, 6))`` (random read, then the
address pointer auto-increments through AGC, diagnostics, magnitude and angle). The 14-bit values are assembled
as ``(b0 << 6) | (b1 & 0x3F)``. ``SMBus.read_word_data`` must never be used: SMBus words are little-endian
(``b0 | b1 << 8``), which scrambles the two registers.

The I2C slave-address programming sequence (ams application note AS5048_AN000386, referenced by the datasheet
p. 28; the same sequence is used by public AS5048B drivers): write the new 5-bit value to 0x15 (the sensor answers
at the new address at once), then at the new address write 0xFD to 0x03 (special programming mode), 0x08 (burn),
0x00 (leave programming mode); read 0x15 back to verify. Fuses are irreversible.
"""

from __future__ import annotations

import errno
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from smbus2 import i2c_msg

# ------------------------------------------------------------------------------------------------ registers
REG_PROGRAMMING = 0x03
REG_SLAVE_ADDRESS = 0x15
REG_ZERO_HI = 0x16
REG_ZERO_LO = 0x17
REG_AGC = 0xFA
REG_DIAGNOSTICS = 0xFB
REG_MAGNITUDE_HI = 0xFC
REG_MAGNITUDE_LO = 0xFD
REG_ANGLE_HI = 0xFE
REG_ANGLE_LO = 0xFF

PROG_ENABLE = 0x01
PROG_BURN = 0x08
PROG_VERIFY = 0x40
PROG_SPECIAL_ADDRESS_MODE = 0xFD
"""Value written to 0x03 before burning the slave-address fuses (application note AS5048_AN000386)."""

DIAG_OCF = 0x01
DIAG_COF = 0x02
DIAG_COMP_LOW = 0x04
DIAG_COMP_HIGH = 0x08

COUNTS_PER_TURN = 16384
"""14 bits per revolution."""
RAD_PER_COUNT = 2.0 * math.pi / COUNTS_PER_TURN

DEFAULT_ADDRESSES = range(0x40, 0x44)
"""Addresses of unprogrammed sensors (A2/A1 pins select the last two bits)."""
BLOCK_START = REG_AGC
BLOCK_LENGTH = 6
DEFAULT_MAGNITUDE_BAND = (500, 16383)
"""Accepted CORDIC magnitude (counts). Not a datasheet figure: the datasheet only says to monitor the magnitude.
Tighten it per doll from the values seen at calibration."""
MUX_ADDRESSES = range(0x70, 0x78)
"""TCA9548A addresses (A2..A0 pins)."""
LINUX_MAX_RDWR_MSGS = 42
"""``I2C_RDWR_IOCTL_MAX_MSGS`` in the Linux kernel: messages per ``I2C_RDWR`` ioctl."""

_NACK_ERRNOS = {errno.EREMOTEIO, errno.ENXIO, errno.EIO}
_NO_COMBINE_ERRNOS = {errno.EOPNOTSUPP, errno.EINVAL}


class I2CBus(Protocol):
    """The part of ``smbus2.SMBus`` this package uses."""

    def i2c_rdwr(self, *i2c_msgs: Any) -> None: ...

    def read_byte_data(self, i2c_addr: int, register: int, force: bool | None = None) -> int: ...

    def write_byte_data(self, i2c_addr: int, register: int, value: int, force: bool | None = None) -> None: ...


class AS5048BError(RuntimeError):
    """A sensor operation that cannot go on (the message says what is wrong and what to do)."""


class OTPRefused(AS5048BError):
    """The OTP address programming was refused before anything was written."""


# ------------------------------------------------------------------------------------------------ decoding
def pack14(hi: int, lo: int) -> int:
    """Assemble a 14-bit register pair: ``hi`` holds bits 13:6, ``lo`` bits 5:0 (its top two bits are ignored)."""
    return ((hi & 0xFF) << 6) | (lo & 0x3F)


def split14(value: int) -> tuple[int, int]:
    """Inverse of :func:`pack14`: ``(bits 13:6, bits 5:0)`` of a 14-bit value."""
    if not 0 <= value < COUNTS_PER_TURN:
        raise ValueError(f"expected a 14-bit value 0..16383, got {value!r}")
    return value >> 6, value & 0x3F


def address_from_register(register_value: int, pins: int) -> int:
    """The 7-bit slave address for an 0x15 register value and the A2/A1 pin state (``pins = A2 << 1 | A1``).

    Address bits 6:2 are register bits 4:0 with bit 4 inverted; bits 1:0 are A2, A1 (datasheet Fig. 32).
    """
    return (((register_value & 0x1F) ^ 0x10) << 2) | (pins & 0x03)


def register_for_address(address: int) -> int:
    """The 0x15 register value that gives ``address`` (its two low bits come from the A2/A1 pins)."""
    if not 0 <= address <= 0x7F:
        raise ValueError(f"expected a 7-bit I2C address 0x00..0x7f, got {address!r}")
    return ((address >> 2) & 0x1F) ^ 0x10


def describe_fault(diagnostics: int, magnitude: int, band: tuple[int, int] = DEFAULT_MAGNITUDE_BAND) -> str | None:
    """What is wrong with a reading's diagnostics byte and magnitude, or ``None`` when it is usable."""
    if diagnostics & DIAG_COF:
        return "CORDIC overflow (COF): angle and magnitude invalid"
    if not diagnostics & DIAG_OCF:
        return "offset compensation not finished (OCF clear): sensor still starting up"
    if diagnostics & DIAG_COMP_LOW:
        return "magnet too strong (COMP low)"
    if diagnostics & DIAG_COMP_HIGH:
        return "magnet too weak (COMP high)"
    lo, hi = band
    if magnitude < lo:
        return f"magnitude {magnitude} below {lo}: magnet too weak or missing"
    if magnitude > hi:
        return f"magnitude {magnitude} above {hi}: magnet too strong"
    return None


@dataclass(frozen=True)
class AS5048BReading:
    """One read of one sensor.

    Attributes:
        raw: angle register, counts 0..16383 (-1 when nothing could be read).
        angle_rad: ``raw`` in radians in ``[0, 2 pi)``; ``nan`` whenever ``fault`` is set (a fault is never an angle).
        magnitude: CORDIC magnitude, counts 0..16383 (-1 when nothing was read).
        agc: automatic gain control, 0 (strong field) .. 255 (weak field) (-1 when nothing was read).
        diagnostics: the 0xFB byte (-1 when nothing was read).
        fault: ``None``, or what is wrong, for people.
    """

    raw: int
    angle_rad: float
    magnitude: int
    agc: int
    diagnostics: int
    fault: str | None

    @property
    def ok(self) -> bool:
        """Whether the reading carries a usable angle."""
        return self.fault is None


def decode_block(data: Sequence[int] | bytes, band: tuple[int, int] = DEFAULT_MAGNITUDE_BAND) -> AS5048BReading:
    """Decode the six bytes read from 0xFA: AGC, diagnostics, magnitude hi/lo, angle hi/lo."""
    if len(data) != BLOCK_LENGTH:
        raise ValueError(f"expected {BLOCK_LENGTH} bytes from 0xFA..0xFF, got {len(data)}")
    agc, diag, mag_hi, mag_lo, ang_hi, ang_lo = (int(b) for b in data)
    magnitude = pack14(mag_hi, mag_lo)
    raw = pack14(ang_hi, ang_lo)
    fault = describe_fault(diag, magnitude, band)
    angle = math.nan if fault else raw * RAD_PER_COUNT
    return AS5048BReading(raw, angle, magnitude, agc, diag, fault)


def _io_fault(address: int, exc: OSError, where: str = "") -> AS5048BReading:
    if exc.errno in _NACK_ERRNOS:
        text = f"no acknowledge at 0x{address:02x}{where}"
    else:
        text = f"I2C error at 0x{address:02x}{where}: {exc.strerror or exc}"
    return AS5048BReading(-1, math.nan, -1, -1, -1, text)


# ------------------------------------------------------------------------------------------------ mux
class TCA9548A:
    """A TCA9548A-style I2C switch: one control byte, bit ``n`` connects channel ``n``.

    The selected channel is cached, so consecutive reads on one channel cost no extra transaction. The channel is
    selected in a transaction of its own: the switch connects a channel only after a STOP (TI TCA9548A datasheet,
    "Control Register"), so it cannot share an ``i2c_rdwr`` (repeated starts) with the sensor read.
    """

    def __init__(self, bus: I2CBus, address: int = 0x70) -> None:
        if address not in MUX_ADDRESSES:
            raise ValueError(f"TCA9548A address must be 0x70..0x77, got {address!r}")
        self.bus = bus
        self.address = address
        self.selected: int | None = None

    def channel(self, channel: int) -> MuxChannel:
        """A handle on one channel (0..7) for :class:`AS5048B`."""
        if not isinstance(channel, int) or not 0 <= channel <= 7:
            raise ValueError(f"TCA9548A channel must be 0..7, got {channel!r}")
        return MuxChannel(self, channel)

    def select(self, channel: int | None) -> None:
        """Connect ``channel`` only (``None`` disconnects all); skipped when already selected.

        Raises:
            OSError: the switch did not acknowledge (the cache is cleared).
        """
        if channel == self.selected and channel is not None:
            return
        value = 0 if channel is None else 1 << channel
        try:
            self.bus.i2c_rdwr(i2c_msg.write(self.address, [value]))
        except OSError:
            self.selected = None
            raise
        self.selected = channel

    def invalidate(self) -> None:
        """Forget the cached channel (after a bus reset or someone else touched the switch)."""
        self.selected = None


@dataclass(frozen=True)
class MuxChannel:
    """One channel of a :class:`TCA9548A`."""

    mux: TCA9548A
    channel: int

    def select(self) -> None:
        """Connect this channel (cached)."""
        self.mux.select(self.channel)

    def describe(self) -> str:
        """``"mux 0x70 ch 3"``."""
        return f"mux 0x{self.mux.address:02x} ch {self.channel}"


# ------------------------------------------------------------------------------------------------ sensor
class AS5048B:
    """One AS5048B on a bus (optionally behind a mux channel).

    Args:
        bus: an ``smbus2.SMBus`` or anything with its ``i2c_rdwr``, ``read_byte_data`` and ``write_byte_data``.
        address: 7-bit I2C address (0x40..0x43 unprogrammed).
        mux: the :class:`MuxChannel` the sensor sits behind, or ``None``.
        magnitude_band: accepted ``(min, max)`` magnitude in counts; outside it the reading is a fault.
    """

    def __init__(
        self,
        bus: I2CBus,
        address: int,
        *,
        mux: MuxChannel | None = None,
        magnitude_band: tuple[int, int] = DEFAULT_MAGNITUDE_BAND,
    ) -> None:
        if isinstance(address, bool) or not isinstance(address, int) or not 0x08 <= address <= 0x77:
            raise ValueError(f"AS5048B address must be a 7-bit address 0x08..0x77, got {address!r}")
        lo, hi = magnitude_band
        if not 0 <= lo < hi <= 16383:
            raise ValueError(f"magnitude_band must be (min, max) with 0 <= min < max <= 16383, got {magnitude_band!r}")
        self.bus = bus
        self.address = address
        self.mux = mux
        self.magnitude_band = (int(lo), int(hi))

    def where(self) -> str:
        """``" (mux 0x70 ch 3)"`` or ``""``, for messages."""
        return f" ({self.mux.describe()})" if self.mux else ""

    def messages(self) -> tuple[Any, Any]:
        """The write/read pair of one reading (for combining several sensors in one ``i2c_rdwr``)."""
        return i2c_msg.write(self.address, [BLOCK_START]), i2c_msg.read(self.address, BLOCK_LENGTH)

    def read(self) -> AS5048BReading:
        """Read AGC, diagnostics, magnitude and angle in one transaction; I/O errors become a faulty reading."""
        try:
            if self.mux:
                self.mux.select()
            write, read = self.messages()
            self.bus.i2c_rdwr(write, read)
        except OSError as exc:
            return _io_fault(self.address, exc, self.where())
        return decode_block(bytes(read), self.magnitude_band)

    # Register helpers (one register each; used for programming and diagnostics, never for the angle).
    def read_register(self, register: int) -> int:
        """One register byte (random read in one ``i2c_rdwr``)."""
        if self.mux:
            self.mux.select()
        write, read = i2c_msg.write(self.address, [register]), i2c_msg.read(self.address, 1)
        self.bus.i2c_rdwr(write, read)
        return bytes(read)[0]

    def write_register(self, register: int, value: int) -> None:
        """Write one register byte."""
        if not 0 <= value <= 0xFF:
            raise ValueError(f"register value must be a byte 0..255, got {value!r}")
        if self.mux:
            self.mux.select()
        self.bus.i2c_rdwr(i2c_msg.write(self.address, [register, value]))

    def read_zero_position(self) -> int:
        """The (volatile or burned) zero-position registers, counts. Not used by the doll (software zero)."""
        if self.mux:
            self.mux.select()
        write, read = i2c_msg.write(self.address, [REG_ZERO_HI]), i2c_msg.read(self.address, 2)
        self.bus.i2c_rdwr(write, read)
        hi, lo = bytes(read)
        return pack14(hi, lo)


class SensorGroupReader:
    """Reads many sensors with as few ``i2c_rdwr`` calls as the adapter allows.

    Sensors are taken in order; consecutive sensors on the same bus and mux channel form a group that is read with
    one ioctl of write/read pairs (at most ``max_msgs`` messages). If the adapter refuses combined transfers
    (``EOPNOTSUPP``/``EINVAL``) the reader falls back to one transaction per sensor from then on. If a combined
    transfer fails otherwise (a NACK aborts the whole ioctl), that group is re-read sensor by sensor so the fault
    is attributed to the right sensor.
    """

    def __init__(self, sensors: Sequence[AS5048B], *, combine: bool = True, max_msgs: int = LINUX_MAX_RDWR_MSGS):
        if max_msgs < 2:
            raise ValueError(f"max_msgs must be at least 2 (one write/read pair), got {max_msgs}")
        self.sensors = list(sensors)
        self.combine = combine
        self.max_pairs = max_msgs // 2
        self._groups = self._make_groups()

    def _make_groups(self) -> list[list[int]]:
        groups: list[list[int]] = []
        key: object = object()
        for i, s in enumerate(self.sensors):
            k = (id(s.bus), id(s.mux.mux) if s.mux else None, s.mux.channel if s.mux else None)
            if k != key or len(groups[-1]) >= self.max_pairs:
                groups.append([])
                key = k
            groups[-1].append(i)
        return groups

    def transactions_per_read(self) -> int:
        """``i2c_rdwr`` calls of one full read when nothing fails (mux selects not counted)."""
        return len(self._groups) if self.combine else len(self.sensors)

    def read(self) -> list[AS5048BReading]:
        """One reading per sensor, in the order given."""
        out: list[AS5048BReading | None] = [None] * len(self.sensors)
        for group in self._groups:
            if not self.combine or len(group) == 1:
                for i in group:
                    out[i] = self.sensors[i].read()
                continue
            first = self.sensors[group[0]]
            msgs: list[Any] = []
            for i in group:
                msgs.extend(self.sensors[i].messages())
            try:
                if first.mux:
                    first.mux.select()
                first.bus.i2c_rdwr(*msgs)
            except OSError as exc:
                if exc.errno in _NO_COMBINE_ERRNOS:
                    self.combine = False
                for i in group:
                    out[i] = self.sensors[i].read()
                continue
            for j, i in enumerate(group):
                out[i] = decode_block(bytes(msgs[2 * j + 1]), self.sensors[i].magnitude_band)
        return [r for r in out if r is not None]


# ------------------------------------------------------------------------------------------------ scanning
def probe(bus: I2CBus, address: int) -> bool:
    """Whether something acknowledges ``address``. Uses a 1-byte read only, so a mux's control register and a
    sensor's address pointer are left unchanged."""
    try:
        bus.i2c_rdwr(i2c_msg.read(address, 1))
    except OSError:
        return False
    return True


def scan(bus: I2CBus, addresses: Iterable[int] = range(0x40, 0x80)) -> list[int]:
    """Addresses (sorted) that acknowledge. Read-only probes; see :func:`probe`."""
    return sorted(a for a in addresses if probe(bus, a))


@dataclass(frozen=True)
class ScanEntry:
    """One device found by :func:`scan_tree`."""

    address: int
    mux_address: int | None = None
    mux_channel: int | None = None
    kind: str = "device"  # "mux" or "device"

    def describe(self) -> str:
        """``"0x41 (mux 0x70 ch 3)"``."""
        where = f" (mux 0x{self.mux_address:02x} ch {self.mux_channel})" if self.mux_address is not None else ""
        return f"0x{self.address:02x}{where}" + (" [TCA9548A mux]" if self.kind == "mux" else "")


def scan_tree(bus: I2CBus, addresses: Iterable[int] = range(0x08, 0x78)) -> list[ScanEntry]:
    """Scan the bus and, behind every TCA9548A-looking address (0x70..0x77), each of its eight channels.

    Devices that answer on the root bus are listed once (they answer on every channel too). Every mux found is
    left with all channels disconnected.
    """
    addresses = list(addresses)
    root = scan(bus, addresses)
    entries = [ScanEntry(a, kind="mux" if a in MUX_ADDRESSES else "device") for a in root]
    for mux_addr in [a for a in root if a in MUX_ADDRESSES]:
        mux = TCA9548A(bus, mux_addr)
        for ch in range(8):
            mux.select(ch)
            for a in scan(bus, addresses):
                if a not in root:
                    entries.append(ScanEntry(a, mux_addr, ch))
        mux.select(None)
    return entries


# ------------------------------------------------------------------------------------------------ OTP address
@dataclass(frozen=True)
class ProgramResult:
    """What :func:`program_address` did."""

    old_address: int
    new_address: int
    register_value: int


def program_address(
    bus: I2CBus,
    new_address: int,
    *,
    confirm: bool = False,
    mux: MuxChannel | None = None,
    scan_addresses: Iterable[int] = range(0x08, 0x78),
) -> ProgramResult:
    """Burn a new I2C slave address into the only unprogrammed AS5048B on the bus (IRREVERSIBLE).

    Refuses (raising :class:`OTPRefused`, having written nothing to any sensor) unless ``confirm`` is true, the new
    address is valid for the sensor's A2/A1 pins and free, and exactly one sensor answers at 0x40..0x43 with an
    unprogrammed (zero) address register. Then it follows the application-note sequence (see the module
    docstring) and verifies by reading the address register back at the new address.

    Args:
        bus: the bus (an ``smbus2.SMBus`` or compatible).
        new_address: the wanted 7-bit address; its two low bits must equal the sensor's A2/A1 pins.
        confirm: must be ``True``; the burn cannot be undone.
        mux: when the sensor sits behind a mux channel, that channel (selected first).
        scan_addresses: where to look for other devices (for the conflict check).

    Raises:
        OTPRefused: a refusal (nothing written).
        AS5048BError: the sequence ran but the verification failed (power-cycle and scan before retrying).
    """
    if confirm is not True:
        raise OTPRefused(
            "refusing to program the I2C address: the OTP burn is irreversible; pass confirm=True "
            "(the command line asks you to type the confirmation)"
        )
    if isinstance(new_address, bool) or not isinstance(new_address, int) or not 0x08 <= new_address <= 0x77:
        raise OTPRefused(f"new address must be a 7-bit address 0x08..0x77, got {new_address!r}")
    if mux:
        try:
            mux.select()
        except OSError as exc:
            raise OTPRefused(f"the mux at 0x{mux.mux.address:02x} does not answer ({exc})") from exc
    found = scan(bus, scan_addresses)
    unprogrammed = [a for a in found if a in DEFAULT_ADDRESSES]
    others = [a for a in found if a not in DEFAULT_ADDRESSES and a not in MUX_ADDRESSES]
    if not unprogrammed:
        extra = (
            f"; sensors answer at {', '.join(f'0x{a:02x}' for a in others)} (already programmed: OTP cannot be changed)"
            if others
            else ""
        )
        raise OTPRefused(f"no unprogrammed AS5048B answers at 0x40..0x43{extra}; connect exactly one new sensor")
    if len(unprogrammed) > 1:
        raise OTPRefused(
            f"{len(unprogrammed)} unprogrammed sensors answer ({', '.join(f'0x{a:02x}' for a in unprogrammed)}); "
            "connect exactly one, or the burn would hit all of them that share an address"
        )
    old = unprogrammed[0]
    sensor = AS5048B(bus, old, mux=mux)
    try:
        current = sensor.read_register(REG_SLAVE_ADDRESS)
    except OSError as exc:
        raise OTPRefused(f"the sensor at 0x{old:02x} stopped answering ({exc})") from exc
    if current & 0x1F:
        raise OTPRefused(
            f"the sensor at 0x{old:02x} has address register 0x{current:02x}, not 0: already programmed "
            "(or written since power-up); power-cycle it and scan again"
        )
    pins = old & 0x03
    if new_address & 0x03 != pins:
        raise OTPRefused(
            f"0x{new_address:02x} is not reachable: its two low bits must match the A2/A1 pins of the sensor "
            f"(now at 0x{old:02x}, so ...{pins:02b}); try 0x{(new_address & ~0x03) | pins:02x}"
        )
    if new_address in DEFAULT_ADDRESSES:
        raise OTPRefused(f"0x{new_address:02x} is an unprogrammed address; choose one outside 0x40..0x43")
    if new_address in MUX_ADDRESSES:
        raise OTPRefused(f"0x{new_address:02x} is in the TCA9548A range 0x70..0x77; choose another address")
    if new_address in found:
        raise OTPRefused(f"something already answers at 0x{new_address:02x}; choose a free address")
    value = register_for_address(new_address)
    # 1. the new address bits; the sensor answers at the new address from now on (until power-off unless burned).
    sensor.write_register(REG_SLAVE_ADDRESS, value)
    target = AS5048B(bus, new_address, mux=mux)
    try:
        target.write_register(REG_PROGRAMMING, PROG_SPECIAL_ADDRESS_MODE)  # 2. special programming mode
        target.write_register(REG_PROGRAMMING, PROG_BURN)  # 3. burn the fuses
        target.write_register(REG_PROGRAMMING, 0x00)  # 4. leave programming mode
        readback = target.read_register(REG_SLAVE_ADDRESS)  # 5. verify
    except OSError as exc:
        raise AS5048BError(
            f"the sensor stopped answering at 0x{new_address:02x} during programming ({exc}); power-cycle it and "
            "run a scan to see where it answers"
        ) from exc
    if readback & 0x1F != value:
        raise AS5048BError(
            f"verification failed: the address register reads 0x{readback:02x}, expected 0x{value:02x}; "
            "power-cycle and scan before doing anything else"
        )
    return ProgramResult(old, new_address, value)


__all__ = [
    "AS5048B",
    "TCA9548A",
    "AS5048BError",
    "AS5048BReading",
    "MuxChannel",
    "OTPRefused",
    "ProgramResult",
    "ScanEntry",
    "SensorGroupReader",
    "address_from_register",
    "decode_block",
    "describe_fault",
    "pack14",
    "probe",
    "program_address",
    "register_for_address",
    "scan",
    "scan_tree",
    "split14",
]
