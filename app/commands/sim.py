"""``arcsnake sim``: the simulator, the controller, the API and the 3D view on this machine.

Prints the URLs and serves until Ctrl-C or SIGTERM, then stops everything cleanly (the robot is left holding with
the screws stopped).
"""

from __future__ import annotations

import argparse
import sys

from kinematics import GeometryError
from robot_bridge import BridgeError

SUBCOMMAND_HELP = "run the simulator with the operator station (API + 3D view)"


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``sim`` verb."""
    p = subparsers.add_parser("sim", help=SUBCOMMAND_HELP, description=SUBCOMMAND_HELP)
    p.add_argument("--segments", type=int, default=None, help="segment count n >= 2 (default: from the config, 4)")
    p.add_argument("--config", default=None, help="robot description TOML (default: the paper's robot)")
    p.add_argument("--terrain", default=None, help="simulator terrain at start (default: the simulator's)")
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8000, help="API port (default 8000; 0 = any free port)")
    p.add_argument("--view-port", type=int, default=8080, help="3D view port (default 8080; 0 = any free port)")
    p.add_argument("--no-view", action="store_true", help="do not start the 3D view")
    p.add_argument("--rate-hz", type=float, default=75.0, help="control tick rate in Hz (default 75)")
    p.add_argument(
        "--token",
        default=None,
        help="operator secret needed to obtain control (or env ARCSNAKE_TOKEN); required beyond loopback",
    )
    p.add_argument(
        "--doll",
        default=None,
        metavar="SPEC",
        help="a Voodoo Doll attached to this machine: 'i2c' (buses from --doll-config), 'i2c:BUS', or 'emulated' "
        "(a moving demo doll); a doll on another computer streams with `arcsnake doll stream` instead",
    )
    p.add_argument("--doll-config", default=None, metavar="FILE", help="doll file from `arcsnake doll calibrate`")
    p.add_argument("--doll-rate", type=float, default=200.0, help="local doll read rate in Hz (default 200)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Build and serve the station from parsed arguments; returns the exit code."""
    from app.station import StationOptions

    options = StationOptions(
        backend="sim",
        config=args.config,
        segments=args.segments,
        terrain=args.terrain,
        host=args.host,
        port=args.port,
        view_port=None if args.no_view else args.view_port,
        secret=args.token,
        rate_hz=args.rate_hz,
        doll=args.doll,
        doll_config=args.doll_config,
        doll_rate_hz=args.doll_rate,
    )
    return serve(options)


def serve(options: object) -> int:
    """Start a station for ``options`` (:class:`app.station.StationOptions`), print its URLs, serve until stopped."""
    from app.station import Station, StationError
    from voodoo.doll import DollError

    try:
        station = Station(options)  # type: ignore[arg-type]
        station.start()
    except (StationError, GeometryError, BridgeError, DollError, ValueError, OSError) as exc:
        print(f"arcsnake sim: {exc}", file=sys.stderr)
        return 2
    print(f"ARCSnake operator station ({station.geometry.segments} segments, backend {station.bridge.name})")
    print(f"  API:      {station.api_url}/api/v1  (OpenAPI: {station.api_url}/docs)")
    if station.view_url:
        print(f"  3D view:  {station.view_url}")
    ws_base = station.api_url.replace("http", "ws", 1)
    if station.doll_feeder is not None:
        print(f"  Doll:     {options.doll} at {options.doll_rate_hz:g} Hz (attached here)")  # type: ignore[attr-defined]
    else:
        print(f"  Doll:     stream to {ws_base}/api/v1/doll  (arcsnake doll stream --server ...)")
    print("  Ctrl-C to stop.", flush=True)
    station.serve_forever()
    print("stopped.")
    return 0
