"""The real AS5048B driver through smbus2's interface against the emulated register map."""

from __future__ import annotations

import errno
import math

import pytest
from smbus2 import i2c_msg

from voodoo.as5048b import (
    AS5048B,
    DIAG_OCF,
    REG_ANGLE_HI,
    REG_SLAVE_ADDRESS,
    TCA9548A,
    OTPRefused,
    SensorGroupReader,
    address_from_register,
    decode_block,
    pack14,
    program_address,
    register_for_address,
    scan,
    scan_tree,
)
from voodoo.emulated_bus import EmulatedAS5048B, EmulatedI2CBus, EmulatedTCA9548A


def one(counts: int = 0, pins: int = 0, **kw) -> tuple[EmulatedI2CBus, EmulatedAS5048B]:
    dev = EmulatedAS5048B(pins, angle_counts=counts, **kw)
    return EmulatedI2CBus([dev]), dev


@pytest.mark.parametrize("counts", [0, 1, 8191, 8192, 16383])
def test_angle_packing(counts: int) -> None:
    bus, _ = one(counts)
    r = AS5048B(bus, 0x40).read()
    assert r.fault is None
    assert r.raw == counts
    assert r.angle_rad == pytest.approx(counts * 2 * math.pi / 16384)
    # The bytes on the wire are <13:6> then <5:0>.
    hi, lo = bus.read_i2c_block_data(0x40, REG_ANGLE_HI, 2)
    assert (hi, lo) == (counts >> 6, counts & 0x3F)
    assert pack14(hi, lo) == counts


def test_one_transaction_per_sensor_with_sequential_read() -> None:
    bus, _ = one(1234)
    AS5048B(bus, 0x40).read()
    assert bus.transactions == 1
    (tr,) = bus.log
    assert [(m.address, m.is_read, m.length) for m in tr] == [(0x40, False, 1), (0x40, True, 6)]


def test_read_word_data_would_give_the_wrong_angle() -> None:
    bus, _ = one(8191)  # hi = 0x7F, lo = 0x3F
    word = bus.read_word_data(0x40, REG_ANGLE_HI)
    assert word == 0x7F | 0x3F << 8  # little-endian SMBus word
    assert word & 0x3FFF != 8191
    assert AS5048B(bus, 0x40).read().raw == 8191


def test_magnitude_and_agc_are_decoded() -> None:
    bus, _ = one(5, magnitude=3210, agc=77)
    r = AS5048B(bus, 0x40).read()
    assert (r.magnitude, r.agc, r.diagnostics) == (3210, 77, DIAG_OCF)


@pytest.mark.parametrize(
    ("fault", "text"),
    [
        ("weak", "magnet too weak (COMP high)"),
        ("strong", "magnet too strong (COMP low)"),
        ("cof", "CORDIC overflow"),
        ("ocf", "offset compensation not finished"),
        ("dropout", "no acknowledge at 0x40"),
    ],
)
def test_each_fault_is_a_fault_never_an_angle(fault: str, text: str) -> None:
    bus, dev = one(100)
    dev.inject(fault)
    r = AS5048B(bus, 0x40).read()
    assert r.fault is not None and text in r.fault
    assert math.isnan(r.angle_rad)
    assert not r.ok
    dev.clear_faults()
    assert AS5048B(bus, 0x40).read().ok


def test_magnitude_band_is_configurable() -> None:
    bus, dev = one(100, magnitude=900)
    assert AS5048B(bus, 0x40).read().ok
    r = AS5048B(bus, 0x40, magnitude_band=(1000, 9000)).read()
    assert r.fault is not None and "below 1000" in r.fault
    dev.set_magnitude(9500)
    r = AS5048B(bus, 0x40, magnitude_band=(1000, 9000)).read()
    assert r.fault is not None and "above 9000" in r.fault
    with pytest.raises(ValueError, match="magnitude_band"):
        AS5048B(bus, 0x40, magnitude_band=(10, 5))


def test_cof_keeps_last_valid_angle_in_the_register() -> None:
    bus, dev = one(100)
    dev.inject("cof")
    dev.set_angle_counts(5000)
    raw = bus.read_i2c_block_data(0x40, 0xFA, 6)
    assert decode_block(raw).fault is not None
    assert pack14(raw[4], raw[5]) == 100


def test_nack_on_absent_address() -> None:
    bus, _ = one()
    with pytest.raises(OSError) as info:
        bus.read_byte_data(0x41, 0xFA)
    assert info.value.errno == errno.EREMOTEIO == 121
    r = AS5048B(bus, 0x41).read()
    assert r.fault == "no acknowledge at 0x41"
    assert r.raw == -1


def test_address_pins_and_register_bits() -> None:
    devs = [EmulatedAS5048B(p) for p in range(4)]
    bus = EmulatedI2CBus(devs)
    assert scan(bus) == [0x40, 0x41, 0x42, 0x43]
    assert address_from_register(0x01, 0) == 0x44
    assert address_from_register(0x02, 0) == 0x48
    for a in range(0x08, 0x78):
        assert address_from_register(register_for_address(a), a & 3) == a


def test_volatile_zero_registers() -> None:
    bus, dev = one(1000)
    bus.write_i2c_block_data(0x40, 0x16, [1000 >> 6, 1000 & 0x3F])
    assert AS5048B(bus, 0x40).read().raw == 0
    dev.set_angle_counts(999)
    assert AS5048B(bus, 0x40).read().raw == 16383  # wraps below the zero
    dev.power_cycle()
    assert AS5048B(bus, 0x40).read().raw == 999  # zero was volatile


def test_combined_read_of_several_sensors_in_one_ioctl() -> None:
    devs = [EmulatedAS5048B(p, angle_counts=100 * (p + 1)) for p in range(4)]
    bus = EmulatedI2CBus(devs)
    reader = SensorGroupReader([AS5048B(bus, 0x40 + p) for p in range(4)])
    readings = reader.read()
    assert [r.raw for r in readings] == [100, 200, 300, 400]
    assert bus.transactions == 1
    assert len(bus.log[-1]) == 8


def test_combined_read_falls_back_when_the_adapter_refuses() -> None:
    devs = [EmulatedAS5048B(p, angle_counts=p) for p in range(3)]
    bus = EmulatedI2CBus(devs, max_msgs=2)
    reader = SensorGroupReader([AS5048B(bus, 0x40 + p) for p in range(3)])
    assert [r.raw for r in reader.read()] == [0, 1, 2]
    assert reader.combine is False
    before = bus.transactions
    reader.read()
    assert bus.transactions - before == 3


def test_combined_read_attributes_a_nack_to_the_right_sensor() -> None:
    devs = [EmulatedAS5048B(p, angle_counts=p + 10) for p in range(3)]
    bus = EmulatedI2CBus(devs)
    devs[1].inject("dropout")
    readings = SensorGroupReader([AS5048B(bus, 0x40 + p) for p in range(3)]).read()
    assert [r.ok for r in readings] == [True, False, True]
    assert readings[1].fault == "no acknowledge at 0x41"
    assert readings[2].raw == 12


def test_mux_routing_and_cached_channel() -> None:
    mux_model = EmulatedTCA9548A(0x70)
    bus = EmulatedI2CBus(muxes=[mux_model])
    a = mux_model.add(EmulatedAS5048B(0, angle_counts=111), 2)
    b = mux_model.add(EmulatedAS5048B(0, angle_counts=222), 5)
    mux = TCA9548A(bus, 0x70)
    sa = AS5048B(bus, 0x40, mux=mux.channel(2))
    sb = AS5048B(bus, 0x40, mux=mux.channel(5))
    assert sa.read().raw == 111
    assert sb.read().raw == 222
    assert mux_model.control == 1 << 5
    writes = mux_model.writes
    sb.read()
    assert mux_model.writes == writes  # cached: no second select
    assert sa.read().raw == 111
    assert a.address == b.address == 0x40
    assert "mux 0x70 ch 2" in AS5048B(bus, 0x43, mux=mux.channel(2)).read().fault


def test_mux_selection_applies_only_after_stop() -> None:
    mux_model = EmulatedTCA9548A(0x70)
    bus = EmulatedI2CBus(muxes=[mux_model])
    mux_model.add(EmulatedAS5048B(0), 1)
    with pytest.raises(OSError):  # select and read in one transfer: the channel is not connected yet
        bus.i2c_rdwr(i2c_msg.write(0x70, [0x02]), i2c_msg.write(0x40, [0xFA]), i2c_msg.read(0x40, 6))
    assert mux_model.control == 0x02  # applied at the STOP
    assert AS5048B(bus, 0x40).read().ok


def test_scan_tree_lists_devices_behind_the_mux() -> None:
    mux_model = EmulatedTCA9548A(0x71)
    bus = EmulatedI2CBus([EmulatedAS5048B(3)], muxes=[mux_model])
    mux_model.add(EmulatedAS5048B(1), 4)
    entries = scan_tree(bus)
    described = [e.describe() for e in entries]
    assert "0x43" in described
    assert "0x41 (mux 0x71 ch 4)" in described
    assert mux_model.control == 0


# ------------------------------------------------------------------------------------------------ OTP
def test_otp_address_change_is_permanent() -> None:
    bus, dev = one(42, pins=1)
    result = program_address(bus, 0x45, confirm=True)
    assert (result.old_address, result.new_address) == (0x41, 0x45)
    assert dev.address == 0x45
    assert dev.burn_log == [("address", register_for_address(0x45))]
    dev.power_cycle()
    assert scan(bus) == [0x45]
    assert AS5048B(bus, 0x45).read().raw == 42
    assert bus.read_byte_data(0x45, REG_SLAVE_ADDRESS) == register_for_address(0x45)


def test_volatile_address_write_is_lost_at_power_cycle() -> None:
    bus, dev = one()
    bus.write_byte_data(0x40, REG_SLAVE_ADDRESS, 0x01)
    assert scan(bus) == [0x44]
    dev.power_cycle()
    assert scan(bus) == [0x40]


def test_otp_refuses_without_confirm() -> None:
    bus, dev = one()
    with pytest.raises(OTPRefused, match="confirm=True"):
        program_address(bus, 0x44)
    assert dev.burn_log == [] and bus.transactions == 0


def test_otp_refuses_with_no_sensor() -> None:
    bus = EmulatedI2CBus()
    with pytest.raises(OTPRefused, match="no unprogrammed AS5048B"):
        program_address(bus, 0x44, confirm=True)


def test_otp_refuses_with_two_sensors() -> None:
    devs = [EmulatedAS5048B(0), EmulatedAS5048B(1)]
    bus = EmulatedI2CBus(devs)
    with pytest.raises(OTPRefused, match="2 unprogrammed sensors"):
        program_address(bus, 0x44, confirm=True)
    assert all(d.burn_log == [] for d in devs)
    assert all(d.address in (0x40, 0x41) for d in devs)


def test_otp_refuses_an_already_programmed_sensor() -> None:
    dev = EmulatedAS5048B(0, otp_address=register_for_address(0x48))
    bus = EmulatedI2CBus([dev])
    with pytest.raises(OTPRefused, match="already programmed"):
        program_address(bus, 0x44, confirm=True)
    assert dev.burn_log == []


def test_otp_refuses_bad_targets() -> None:
    bus, dev = one(pins=0)
    with pytest.raises(OTPRefused, match="A2/A1 pins"):
        program_address(bus, 0x45, confirm=True)
    with pytest.raises(OTPRefused, match="unprogrammed address"):
        program_address(bus, 0x40, confirm=True)
    with pytest.raises(OTPRefused, match="TCA9548A"):
        program_address(bus, 0x70, confirm=True)
    bus.add(EmulatedAS5048B(0, otp_address=register_for_address(0x44)))
    with pytest.raises(OTPRefused, match="already answers at 0x44"):
        program_address(bus, 0x44, confirm=True)
    assert dev.burn_log == []


def test_otp_behind_a_mux_channel() -> None:
    mux_model = EmulatedTCA9548A(0x70)
    bus = EmulatedI2CBus(muxes=[mux_model])
    dev = mux_model.add(EmulatedAS5048B(2), 6)
    mux = TCA9548A(bus, 0x70)
    program_address(bus, 0x4A, confirm=True, mux=mux.channel(6))
    assert dev.address == 0x4A and dev.otp_address_burned
