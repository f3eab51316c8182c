"""``arcsnake doll``: scan, calibrate, program an address, stream the physical Voodoo Doll.

Thin verbs over the loop functions of :mod:`voodoo` (each ``run_*`` takes its collaborators, so tests call it
directly):

* ``arcsnake doll scan [--bus 1] [--emulated]``
* ``arcsnake doll calibrate --out doll.toml [--config doll.toml | --joints 3 [--bus 1] [--mux 0x70|none]]``
* ``arcsnake doll program-address --new 0x44 [--bus 1] [--mux 0x70 --channel 0] [--emulated]``
* ``arcsnake doll stream --server ws://HOST:PORT [--rate 200] --config doll.toml [--bus emulated]``
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable
from typing import Any, TextIO

from voodoo.as5048b import TCA9548A, AS5048BError, OTPRefused, program_address, scan_tree
from voodoo.calibration import CalibrationError, calibrate
from voodoo.doll import Doll, DollError, default_sensor_map, load_doll_config
from voodoo.emulated_bus import EmulatedAS5048B, EmulatedDoll, EmulatedI2CBus
from voodoo.local import AnimatedDoll, open_doll, smbus_factory
from voodoo.stream import stream_doll


def _int_auto(text: str) -> int:
    try:
        return int(text, 0)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a number such as 1, 0x40 or 64, got {text!r}") from exc


def _mux_arg(text: str) -> int | None:
    return None if text.lower() in ("none", "no", "-") else _int_auto(text)


# ------------------------------------------------------------------------------------------------ loops
def run_scan(bus: Any, out: TextIO = sys.stdout, bus_label: str = "1") -> int:
    """Print every device on ``bus`` (and behind any TCA9548A); returns the exit code (1 when nothing answers)."""
    entries = scan_tree(bus)
    if not entries:
        print(f"bus {bus_label}: nothing answers (check power, SDA/SCL and pull-ups)", file=out)
        return 1
    print(f"bus {bus_label}: {len(entries)} device(s)", file=out)
    for e in entries:
        hint = ""
        if e.kind == "device" and 0x40 <= e.address <= 0x43:
            hint = "  AS5048B (unprogrammed address)"
        elif e.kind == "device" and 0x44 <= e.address <= 0x7F:
            hint = "  AS5048B? (programmed address)"
        print(f"  {e.describe()}{hint}", file=out)
    return 0


def run_program_address(
    bus: Any,
    new_address: int,
    *,
    ask: Callable[[str], str] | None,
    out: TextIO = sys.stdout,
    mux_address: int | None = None,
    mux_channel: int | None = None,
) -> int:
    """Burn ``new_address`` into the single unprogrammed sensor after the user types the confirmation.

    ``ask`` is ``None`` when there is no interactive terminal: then it refuses. Returns the exit code.
    """
    expected = f"BURN 0x{new_address:02x}"
    if ask is None:
        print("refusing: programming an address is irreversible and needs a person at a terminal (no stdin)", file=out)
        return 2
    channel = None
    if mux_address is not None:
        channel = TCA9548A(bus, mux_address).channel(0 if mux_channel is None else mux_channel)
    print("This burns one-time-programmable fuses in the AS5048B. It cannot be undone.", file=out)
    print("Exactly one unprogrammed sensor (at 0x40..0x43) may be connected.", file=out)
    try:
        answer = ask(f"Type '{expected}' to continue: ")
    except EOFError:
        answer = ""
    if answer.strip() != expected:
        print(f"refusing: the confirmation did not match {expected!r}; nothing was written", file=out)
        return 2
    try:
        result = program_address(bus, new_address, confirm=True, mux=channel)
    except OTPRefused as exc:
        print(f"refusing: {exc}", file=out)
        return 2
    except AS5048BError as exc:
        print(f"error: {exc}", file=out)
        return 1
    print(
        f"programmed: the sensor at 0x{result.old_address:02x} now answers at 0x{result.new_address:02x} "
        f"(register 0x15 = 0x{result.register_value:02x}). Power-cycle it and run `arcsnake doll scan`.",
        file=out,
    )
    return 0


def run_calibrate(
    doll: Doll, out_path: str, prompt: Callable[[str], str], *, sweep_s: float, out: TextIO = sys.stdout
) -> int:
    """Calibrate ``doll`` interactively and write ``out_path``; returns the exit code."""
    try:
        cfg = calibrate(doll, prompt, time.monotonic, out_path=out_path, sweep_s=sweep_s)
    except CalibrationError as exc:
        print(f"calibration failed: {exc}", file=out)
        return 1
    print(f"wrote {out_path} ({cfg.joints} joints)", file=out)
    return 0


def run_stream(
    source: Any,
    server: str,
    rate_hz: float,
    *,
    stop_event: threading.Event,
    name: str,
    out: TextIO = sys.stdout,
) -> int:
    """Stream until ``stop_event`` is set; returns the exit code."""
    stats = stream_doll(
        source, server, rate_hz, stop_event, name=name, on_status=lambda line: print(line, file=out, flush=True)
    )
    print(f"stopped: {stats.sent} frames sent over {stats.connects} connection(s)", file=out)
    return 0


# ------------------------------------------------------------------------------------------------ verbs
def _demo_bus() -> EmulatedI2CBus:
    emulated = EmulatedDoll(default_sensor_map(3, bus=1, mux_address=0x70))
    return emulated.bus_factory(1)


def _cmd_scan(args: argparse.Namespace) -> int:
    bus = _demo_bus() if args.emulated else smbus_factory(args.bus)
    try:
        return run_scan(bus, bus_label="emulated" if args.emulated else str(args.bus))
    finally:
        bus.close()


def _cmd_program(args: argparse.Namespace) -> int:
    if args.emulated:
        bus: Any = EmulatedI2CBus([EmulatedAS5048B(0, name="new sensor")])
    else:
        bus = smbus_factory(args.bus)
    ask = input if sys.stdin is not None and sys.stdin.isatty() else None
    try:
        return run_program_address(bus, args.new, ask=ask, mux_address=args.mux, mux_channel=args.channel)
    finally:
        bus.close()


def _cmd_calibrate(args: argparse.Namespace) -> int:
    try:
        cfg = (
            load_doll_config(args.config)
            if args.config
            else default_sensor_map(args.joints, bus=args.bus, mux_address=args.mux)
        )
        doll, _ = open_doll(cfg, emulated=False)
    except DollError as exc:
        print(f"error: {exc}")
        return 1
    if not sys.stdin.isatty():
        print("calibration needs a person at a terminal (no stdin)")
        doll.close()
        return 2
    with doll:
        return run_calibrate(doll, args.out, input, sweep_s=args.sweep_s)


def _cmd_stream(args: argparse.Namespace) -> int:
    emulated = str(args.bus).lower() == "emulated"
    try:
        cfg = load_doll_config(args.config) if args.config else default_sensor_map(3, mux_address=0x70)
        if not args.config and not emulated:
            print("error: --config doll.toml is required with a real bus (run `arcsnake doll calibrate`)")
            return 1
        doll, emu = open_doll(cfg, emulated)
    except DollError as exc:
        print(f"error: {exc}")
        return 1
    source: Any = AnimatedDoll(doll, emu) if emu else doll
    stop = threading.Event()
    try:
        with doll:
            return run_stream(source, args.server, args.rate, stop_event=stop, name=cfg.name)
    except KeyboardInterrupt:
        stop.set()
        return 0
    except ValueError as exc:
        print(f"error: {exc}")
        return 1


def add_parser(subparsers: Any) -> None:
    """Register ``arcsnake doll`` and its sub-verbs."""
    p = subparsers.add_parser("doll", help="the physical Voodoo Doll (AS5048B encoders over I2C)")
    sub = p.add_subparsers(dest="doll_verb", metavar="ACTION")
    p.set_defaults(func=lambda _args: (p.print_help(), 2)[1])

    s = sub.add_parser("scan", help="list the I2C devices that answer (and behind any TCA9548A mux)")
    s.add_argument("--bus", type=_int_auto, default=1, help="I2C bus number (/dev/i2c-N), default 1")
    s.add_argument("--emulated", action="store_true", help="scan an emulated 3-joint doll instead")
    s.set_defaults(func=_cmd_scan)

    c = sub.add_parser("calibrate", help="zero, signs and ranges; writes a doll file")
    c.add_argument("--out", required=True, help="doll file to write (TOML)")
    c.add_argument("--config", help="existing doll file whose sensor map to use")
    c.add_argument("--joints", type=int, default=3, help="joints when building a default map (default 3)")
    c.add_argument("--bus", type=_int_auto, default=1, help="bus of the default map (default 1)")
    c.add_argument("--mux", type=_mux_arg, default=0x70, help="mux of the default map, or 'none' (default 0x70)")
    c.add_argument("--sweep-s", type=float, default=10.0, help="seconds of sweeping per joint (default 10)")
    c.set_defaults(func=_cmd_calibrate)

    a = sub.add_parser("program-address", help="burn a new I2C address into ONE unprogrammed sensor (irreversible)")
    a.add_argument("--new", type=_int_auto, required=True, help="new 7-bit address, e.g. 0x44")
    a.add_argument("--bus", type=_int_auto, default=1, help="I2C bus number, default 1")
    a.add_argument("--mux", type=_mux_arg, default=None, help="TCA9548A address when the sensor is behind one")
    a.add_argument("--channel", type=int, default=None, help="mux channel 0..7")
    a.add_argument("--emulated", action="store_true", help="practise on an emulated sensor")
    a.set_defaults(func=_cmd_program)

    t = sub.add_parser("stream", help="stream doll frames to the operator station over a WebSocket")
    t.add_argument("--server", required=True, help="ws://HOST:PORT/api/v1/doll")
    t.add_argument("--rate", type=float, default=200.0, help="frames per second (default 200)")
    t.add_argument("--config", help="doll file (from `arcsnake doll calibrate`)")
    t.add_argument("--bus", default="i2c", help="'emulated' for a demo doll; otherwise the doll file's buses")
    t.set_defaults(func=_cmd_stream)
