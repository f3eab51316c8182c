"""The operator station: geometry, robot bridge, controller, API and (when present) the 3D view, wired together.

:class:`Station` owns their lifecycle: :meth:`Station.start` connects the bridge, starts the control tick, the
view and uvicorn; :meth:`Station.stop` shuts them down in the reverse order (idempotent), leaving the robot with
a hold command (screws stopped).

Time in simulation:

* ``time_scale=None`` (default, what ``arcsnake sim`` does): the simulator runs in real time on its own and the
  controller ticks on the wall clock.
* ``time_scale=k`` (tests): **lock-step**. The controller's clock is a simulated clock; after every tick the
  station steps the simulator by exactly one tick period and advances that clock by the same amount, and the
  tick thread runs ``k`` times faster than real time. Nothing is skipped or approximated: the controller, its
  timeouts (heartbeat, telemetry, lease) and the simulator see the same simulated time, one tick apart, as in a
  real-time run on an idle machine; API clients simply live in faster time (a 150 ms heartbeat timeout is
  150 / k ms of wall time). Use it for tests that need many simulated seconds.

Binding: loopback by default. Any other host needs an operator secret (``secret`` or ``ARCSNAKE_TOKEN``), which
clients must give to obtain a lease.
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import os
import signal
import socket
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import uvicorn

from kinematics import PAPER_ROBOT, SnakeGeometry, load_geometry
from robot_bridge import RobotBridge, make_backend

from .controller import Controller, ControllerConfig

log = logging.getLogger(__name__)

SECRET_ENV = "ARCSNAKE_TOKEN"
"""Environment variable holding the operator secret (alternative to ``--token``)."""


STREAM_SEND_BUFFER_BYTES = 64 * 1024
"""Kernel send buffer of every API connection (the API's answers are a few kB; a snapshot is about 5 kB)."""


class StationError(RuntimeError):
    """The station cannot start as asked; the message says why and what to do."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` is a loopback address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def build_geometry(config: str | Path | None = None, segments: int | None = None) -> SnakeGeometry:
    """The robot's geometry: the TOML file ``config`` (or the paper's robot), with ``segments`` overriding n.

    Raises:
        kinematics.GeometryError: a bad file or segment count (the message names the key).
    """
    geometry = load_geometry(config) if config else PAPER_ROBOT
    if segments is not None and segments != geometry.segments:
        geometry = geometry.with_segments(int(segments))
    return geometry


class SimClock:
    """A simulated monotonic clock for lock-step runs: advanced by the station, read by everyone. Seconds."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)
        self._lock = threading.Lock()

    def __call__(self) -> float:
        return self._t

    def advance(self, dt: float) -> None:
        """Move time forward by ``dt`` seconds."""
        with self._lock:
            self._t += dt


@dataclass
class StationOptions:
    """How to start a station.

    Attributes:
        backend: robot backend name (``"sim"``).
        config: robot description TOML (``None``: the paper's robot).
        segments: override of the segment count.
        terrain: simulator terrain at start (``None``: the simulator's default).
        host: interface of the API (and view). Loopback unless an operator secret is given.
        port: API port (0 = any free port).
        view_port: viser port (``None``: no view; 0 = any free port).
        secret: operator secret (``None``: read ``ARCSNAKE_TOKEN``; required beyond loopback).
        time_scale: ``None`` real time; ``k`` lock-step simulation ``k`` times faster than real time (tests).
        rate_hz: control tick rate, Hz.
        controller: further controller settings.
        backend_options: extra keyword options for the backend factory.
        doll: a doll attached to this machine: ``"i2c"``, ``"i2c:N"`` or ``"emulated"`` (``None``: none; a
            remote doll streams to ``WS /api/v1/doll`` instead).
        doll_config: the doll file (TOML from ``arcsnake doll calibrate``).
        doll_rate_hz: how often the local doll is read, Hz.
    """

    backend: str = "sim"
    config: str | Path | None = None
    segments: int | None = None
    terrain: str | None = None
    host: str = "127.0.0.1"
    port: int = 8000
    view_port: int | None = 8080
    secret: str | None = None
    time_scale: float | None = None
    rate_hz: float = 75.0
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    backend_options: dict[str, Any] = field(default_factory=dict)
    doll: str | None = None
    doll_config: str | Path | None = None
    doll_rate_hz: float = 200.0


class Station:
    """Geometry + bridge + controller + API (+ view) with one lifecycle.

    Args:
        options: what to start.
    """

    def __init__(self, options: StationOptions) -> None:
        self.options = options
        secret = options.secret if options.secret is not None else os.environ.get(SECRET_ENV) or None
        if not is_loopback(options.host) and not secret:
            raise StationError(
                f"refusing to listen on {options.host!r} without an operator secret: give --token SECRET or set "
                f"{SECRET_ENV} (clients then need it to obtain control), or bind 127.0.0.1"
            )
        self.geometry = build_geometry(options.config, options.segments)
        self.lockstep = options.time_scale is not None
        if self.lockstep and options.backend != "sim":
            raise StationError("time_scale (lock-step simulation) needs the simulator backend")
        self.clock: Any = SimClock() if self.lockstep else None
        backend_options = dict(options.backend_options)
        if options.backend == "sim":
            backend_options.update(self._sim_options())
        self.bridge: RobotBridge = make_backend(options.backend, self.geometry, **backend_options)
        config = _replace_config(options.controller, rate_hz=options.rate_hz, operator_secret=secret)
        kwargs: dict[str, Any] = {"config": config}
        if self.lockstep:
            kwargs.update(clock=self.clock, after_tick=self._lockstep_step)
        self.controller = Controller(self.geometry, self.bridge, **kwargs)
        from .api import create_app  # late: the API imports fastapi, which the controller does not need

        self.app = create_app(self)
        self.view: Any = None
        self.doll_feeder: Any = None
        self._server: uvicorn.Server | None = None
        self._server_thread: threading.Thread | None = None
        self._socket: socket.socket | None = None
        self._started = False
        self._stopped = False
        self.api_port: int | None = None
        self.view_port: int | None = None

    # --------------------------------------------------------------------------------------- simulation
    def _sim_options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {}
        if self.options.terrain is not None:
            opts["terrain"] = self.options.terrain
        if self.lockstep:
            opts["realtime"] = False  # the station steps the simulator itself, one tick at a time
        return opts

    def _lockstep_step(self, dt: float) -> None:
        """After each tick in lock-step: advance the simulated clock and the simulator by one tick period."""
        period = self.controller.period_s
        self.clock.advance(period)
        self.bridge.step(period)  # type: ignore[attr-defined]

    # --------------------------------------------------------------------------------------- lifecycle
    @property
    def api_url(self) -> str:
        """Base URL of the API (after :meth:`start`)."""
        return f"http://{_url_host(self.options.host)}:{self.api_port}"

    @property
    def view_url(self) -> str | None:
        """URL of the 3D view, or ``None`` without one."""
        return None if self.view_port is None else f"http://{_url_host(self.options.host)}:{self.view_port}"

    def start(self) -> None:
        """Connect the bridge, start the tick, the view and (in a background thread) the API server."""
        if self._started:
            return
        self._started = True
        try:
            self.bridge.connect()
            self.controller.start(time_scale=self.options.time_scale or 1.0)
            self._start_doll()
            self._start_view()
            self._socket = socket.socket(socket.AF_INET6 if ":" in self.options.host else socket.AF_INET)
            self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            # Accepted sockets inherit this: a viewer that stops reading can only have about a dozen snapshots in
            # flight (kernel buffer plus the WebSocket write limit) before the stream starts dropping old ones.
            self._socket.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, STREAM_SEND_BUFFER_BYTES)
            self._socket.bind((self.options.host, self.options.port))
            self._socket.listen(128)
            self.api_port = int(self._socket.getsockname()[1])
            config = uvicorn.Config(self.app, log_level="warning", lifespan="on", ws_ping_interval=None)
            self._server = uvicorn.Server(config)
            # Off the main thread uvicorn installs no signal handlers; serve_forever handles Ctrl-C/SIGTERM.
            self._server_thread = threading.Thread(
                target=self._server.run, kwargs={"sockets": [self._socket]}, name="arcsnake-api", daemon=True
            )
            self._server_thread.start()
            self._wait_started()
        except BaseException:
            self.stop()
            raise

    def _wait_started(self, timeout: float = 20.0) -> None:
        deadline = time.monotonic() + timeout
        while not (self._server and self._server.started):
            if self._server_thread is not None and not self._server_thread.is_alive():
                raise StationError("the API server stopped during start-up (see the log above)")
            if time.monotonic() > deadline:
                raise StationError(f"the API server did not start within {timeout} s")
            time.sleep(0.01)

    def serve_forever(self) -> None:
        """Block (main thread) until Ctrl-C or SIGTERM or the API server ends, then stop everything."""
        done = threading.Event()

        def on_signal(_signum: int, _frame: object) -> None:
            done.set()

        previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            while not done.wait(0.5):
                if self._server_thread is None or not self._server_thread.is_alive():
                    break
        finally:
            self.stop()
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def _start_view(self) -> None:
        if self.options.view_port is None:
            return
        try:
            from app.view import ViewServer  # type: ignore[attr-defined]
        except ImportError:
            log.info("no 3D view in this build (app.view.ViewServer)")
            return
        port = self.options.view_port or _free_port(self.options.host)
        self.view = ViewServer(self.controller, host=self.options.host, port=port)
        self.view.start()
        self.view_port = port

    def _start_doll(self) -> None:
        if self.options.doll is None:
            return
        from voodoo.local import open_local_doll

        from .doll_input import DollFeeder

        config = None if self.options.doll_config is None else str(self.options.doll_config)
        doll = open_local_doll(self.options.doll, config, self.geometry)
        self.doll_feeder = DollFeeder(self.controller.submit_doll_frame, doll, self.options.doll_rate_hz)
        self.doll_feeder.start()

    def stop(self) -> None:
        """Stop the API, the view, the doll and the tick, send a final hold, close the bridge. Idempotent."""
        if self._stopped:
            return
        self._stopped = True
        if self._server is not None:
            self._server.should_exit = True
        if self._server_thread is not None:
            self._server_thread.join(timeout=10.0)
        if self.view is not None:
            with contextlib.suppress(Exception):
                self.view.stop()
        if self.doll_feeder is not None:
            with contextlib.suppress(Exception):
                self.doll_feeder.stop()
        self.controller.stop()
        if not self.controller.running:
            with contextlib.suppress(Exception):
                self.controller.shutdown_hold()
        with contextlib.suppress(Exception):
            self.bridge.close()
        if self._socket is not None:
            with contextlib.suppress(OSError):
                self._socket.close()

    def __enter__(self) -> Station:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _replace_config(config: ControllerConfig, **changes: Any) -> ControllerConfig:
    from dataclasses import replace

    return replace(config, **changes)


def _url_host(host: str) -> str:
    if host in ("0.0.0.0", "::"):
        return socket.gethostname()
    return f"[{host}]" if ":" in host else host


def _free_port(host: str) -> int:
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])
