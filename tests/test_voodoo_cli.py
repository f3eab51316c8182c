"""The `arcsnake doll` verbs' loop functions and argument wiring."""

from __future__ import annotations

import io

from app.commands.doll import run_program_address, run_scan
from voodoo.doll import default_sensor_map
from voodoo.emulated_bus import EmulatedAS5048B, EmulatedDoll, EmulatedI2CBus


def test_scan_lists_sensors_behind_the_mux() -> None:
    bus = EmulatedDoll(default_sensor_map(2, bus=1, mux_address=0x70)).bus_factory(1)
    out = io.StringIO()
    assert run_scan(bus, out) == 0
    text = out.getvalue()
    assert "0x70 [TCA9548A mux]" in text and "0x41 (mux 0x70 ch 1)" in text


def test_scan_empty_bus() -> None:
    out = io.StringIO()
    assert run_scan(EmulatedI2CBus(), out) == 1
    assert "nothing answers" in out.getvalue()


def test_program_refuses_without_stdin() -> None:
    dev = EmulatedAS5048B(0)
    out = io.StringIO()
    assert run_program_address(EmulatedI2CBus([dev]), 0x44, ask=None, out=out) == 2
    assert "no stdin" in out.getvalue() and dev.burn_log == []


def test_program_refuses_a_wrong_confirmation() -> None:
    dev = EmulatedAS5048B(0)
    out = io.StringIO()
    assert run_program_address(EmulatedI2CBus([dev]), 0x44, ask=lambda _p: "yes", out=out) == 2
    assert "did not match 'BURN 0x44'" in out.getvalue() and dev.burn_log == []


def test_program_with_confirmation() -> None:
    dev = EmulatedAS5048B(0)
    out = io.StringIO()
    assert run_program_address(EmulatedI2CBus([dev]), 0x44, ask=lambda _p: "BURN 0x44", out=out) == 0
    assert dev.address == 0x44 and dev.otp_address_burned


def test_program_refusal_is_reported() -> None:
    bus = EmulatedI2CBus([EmulatedAS5048B(0), EmulatedAS5048B(1)])
    out = io.StringIO()
    assert run_program_address(bus, 0x44, ask=lambda _p: "BURN 0x44", out=out) == 2
    assert "2 unprogrammed sensors" in out.getvalue()


def test_verbs_are_registered() -> None:
    from app.cli import build_parser

    args = build_parser().parse_args(["doll", "stream", "--server", "ws://127.0.0.1:1", "--bus", "emulated"])
    assert args.rate == 200.0 and callable(args.func)
