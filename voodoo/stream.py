"""Doll frames over a WebSocket: the message format, a reconnecting client, and the station-side parser.

Messages are JSON text frames (see ``docs/voodoo_doll.md``)::

    {"type": "doll_hello", "version": 1, "joints": 3, "name": "ARCSnake doll"}          # once per connection
    {"type": "doll_frame", "seq": 17, "stamp": 1234.5678,
     "angles": [[0.01, -0.2], [0.0, 0.1], [0.05, 0.0]],                                # rad, [pitch, yaw]
     "healthy": [true, true, false],
     "faults": [null, null, "yaw: magnet too weak (COMP high)"]}

``seq`` counts frames from 0 for the life of the client (it does not restart on reconnect, so the station sees
gaps); ``stamp`` is the doll computer's monotonic clock in seconds (only differences between frames mean
anything); angles of an unhealthy joint are its last good value and must not be used.
"""

from __future__ import annotations

import asyncio
import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .doll import DollFrame

FRAME_TYPE = "doll_frame"
HELLO_TYPE = "doll_hello"
PROTOCOL_VERSION = 1
MAX_MESSAGE_BYTES = 65536
"""The parser refuses longer messages (a 64-joint frame is under 8 kB)."""


class DollStreamError(ValueError):
    """A doll stream message is malformed; the message says which field and what was expected."""


class FrameSource(Protocol):
    """What the client streams from: a :class:`voodoo.doll.Doll` or anything with ``joints`` and ``read()``."""

    @property
    def joints(self) -> int: ...

    def read(self) -> DollFrame: ...


# ------------------------------------------------------------------------------------------------ format
def frame_to_message(frame: DollFrame, seq: int) -> str:
    """The JSON text of one ``doll_frame`` message."""
    return json.dumps(
        {
            "type": FRAME_TYPE,
            "seq": int(seq),
            "stamp": float(frame.stamp),
            "angles": [[float(p), float(y)] for p, y in np.asarray(frame.angles, dtype=float)],
            "healthy": [bool(h) for h in frame.healthy],
            "faults": [None if f is None else str(f) for f in (frame.faults or (None,) * frame.joints)],
        },
        allow_nan=False,
        separators=(",", ":"),
    )


def hello_message(joints: int, name: str = "Voodoo doll") -> str:
    """The ``doll_hello`` message sent first on every connection."""
    return json.dumps({"type": HELLO_TYPE, "version": PROTOCOL_VERSION, "joints": int(joints), "name": name})


def _reject_constant(name: str) -> Any:
    raise DollStreamError(f"{name} is not allowed in a doll frame (numbers must be finite)")


def _finite(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise DollStreamError(f"{key}: expected a number, got {type(v).__name__} {v!r}")
    if not math.isfinite(v):
        raise DollStreamError(f"{key}: expected a finite number, got {v!r}")
    return float(v)


def parse_doll_frame(message: str | bytes | dict[str, Any], joints: int) -> DollFrame:
    """Validate one ``doll_frame`` message and return it as a :class:`DollFrame` (with ``seq`` set).

    Args:
        message: the JSON text (or bytes, or an already-decoded dict).
        joints: how many joints the station expects (``n - 1`` of its robot).

    Raises:
        DollStreamError: not JSON, not a ``doll_frame``, a field missing or of the wrong type or length, a NaN
            or infinity, an angle beyond +-pi; the message names the field.
    """
    if isinstance(message, bytes | bytearray):
        if len(message) > MAX_MESSAGE_BYTES:
            raise DollStreamError(f"message of {len(message)} bytes; at most {MAX_MESSAGE_BYTES} expected")
        try:
            message = message.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise DollStreamError(f"message is not UTF-8 text ({exc})") from exc
    if isinstance(message, str):
        if len(message) > MAX_MESSAGE_BYTES:
            raise DollStreamError(f"message of {len(message)} characters; at most {MAX_MESSAGE_BYTES} expected")
        try:
            data = json.loads(message, parse_constant=_reject_constant)
        except json.JSONDecodeError as exc:
            raise DollStreamError(f"message is not JSON ({exc})") from exc
    else:
        data = message
    if not isinstance(data, dict):
        raise DollStreamError(f"expected a JSON object, got {type(data).__name__}")
    if data.get("type") != FRAME_TYPE:
        raise DollStreamError(f"type: expected {FRAME_TYPE!r}, got {data.get('type')!r}")
    for key in ("seq", "stamp", "angles", "healthy", "faults"):
        if key not in data:
            raise DollStreamError(f"{key}: missing")
    seq = data["seq"]
    if isinstance(seq, bool) or not isinstance(seq, int) or seq < 0:
        raise DollStreamError(f"seq: expected a whole number >= 0, got {seq!r}")
    stamp = _finite("stamp", data["stamp"])
    angles = data["angles"]
    if not isinstance(angles, list) or len(angles) != joints:
        got = f"{len(angles)} entries" if isinstance(angles, list) else type(angles).__name__
        raise DollStreamError(f"angles: expected {joints} [pitch, yaw] pairs (one per joint), got {got}")
    arr = np.empty((joints, 2))
    for k, pair in enumerate(angles):
        if not isinstance(pair, list) or len(pair) != 2:
            raise DollStreamError(f"angles[{k}]: expected [pitch, yaw] in radians, got {pair!r}")
        for j, v in enumerate(pair):
            x = _finite(f"angles[{k}][{j}]", v)
            if abs(x) > math.pi + 1e-9:
                raise DollStreamError(f"angles[{k}][{j}]: expected radians within +-pi, got {x!r}")
            arr[k, j] = x
    healthy = data["healthy"]
    if not isinstance(healthy, list) or len(healthy) != joints or not all(isinstance(h, bool) for h in healthy):
        raise DollStreamError(f"healthy: expected {joints} booleans (one per joint), got {healthy!r}")
    faults = data["faults"]
    if (
        not isinstance(faults, list)
        or len(faults) != joints
        or not all(f is None or isinstance(f, str) for f in faults)
    ):
        raise DollStreamError(f"faults: expected {joints} entries of null or text (one per joint), got {faults!r}")
    for k, (h, f) in enumerate(zip(healthy, faults, strict=True)):
        if h and f is not None:
            raise DollStreamError(f"faults[{k}]: a healthy joint has no fault, got {f!r}")
    hv = np.array(healthy, dtype=bool)
    arr.setflags(write=False)
    hv.setflags(write=False)
    return DollFrame(stamp, arr, hv, tuple(faults), seq)


# ------------------------------------------------------------------------------------------------ client
@dataclass
class StreamStats:
    """What :func:`stream_doll` did: frames sent, successful connections, failed attempts, the last error."""

    sent: int = 0
    connects: int = 0
    failures: int = 0
    last_error: str | None = None


def stream_doll(
    doll: FrameSource,
    url: str,
    rate_hz: float = 200.0,
    stop_event: threading.Event | None = None,
    clock: Callable[[], float] = time.monotonic,
    *,
    name: str = "Voodoo doll",
    backoff_initial_s: float = 0.1,
    backoff_max_s: float = 2.0,
    open_timeout_s: float = 2.0,
    max_frames: int | None = None,
    on_status: Callable[[str], None] | None = None,
) -> StreamStats:
    """Read the doll at ``rate_hz`` and send every frame to ``url``; reconnect by itself until stopped.

    Blocks until ``stop_event`` is set (or ``max_frames`` were sent). A lost or refused connection is retried
    after a backoff that doubles from ``backoff_initial_s`` up to ``backoff_max_s`` and resets once connected.
    Frames read while disconnected are not queued (the station wants the newest pose, not a backlog).

    Args:
        doll: the frame source.
        url: ``ws://HOST:PORT/path`` or ``wss://...``.
        rate_hz: frames per second (0 < rate <= 2000).
        stop_event: set it (from another thread) to stop; ``None`` runs until ``max_frames``.
        clock: monotonic seconds, for pacing.
        name: sent in the hello message.
        backoff_initial_s, backoff_max_s: reconnect backoff bounds, seconds.
        open_timeout_s: connection (handshake) timeout, seconds.
        max_frames: stop after this many frames were sent (tests, demos).
        on_status: called with a line for people on connect/disconnect.

    Raises:
        ValueError: a bad URL or rate (before any connection).
    """
    if not isinstance(url, str) or not url.startswith(("ws://", "wss://")):
        raise ValueError(f"server URL must start with ws:// or wss://, got {url!r}")
    if not (isinstance(rate_hz, int | float) and 0 < rate_hz <= 2000):
        raise ValueError(f"rate must be a number of frames per second in (0, 2000], got {rate_hz!r}")
    if not 0 < backoff_initial_s <= backoff_max_s:
        raise ValueError(f"backoff must satisfy 0 < initial <= max seconds, got {backoff_initial_s}, {backoff_max_s}")
    if stop_event is None and max_frames is None:
        raise ValueError("give a stop_event or max_frames, or the stream can never stop")
    stop = stop_event or threading.Event()
    stats = StreamStats()
    asyncio.run(
        _run(
            doll,
            url,
            1.0 / rate_hz,
            stop,
            clock,
            name,
            backoff_initial_s,
            backoff_max_s,
            open_timeout_s,
            max_frames,
            on_status or (lambda _line: None),
            stats,
        )
    )
    return stats


async def _sleep_unless(stop: threading.Event, seconds: float) -> None:
    end = time.monotonic() + seconds
    while not stop.is_set():
        left = end - time.monotonic()
        if left <= 0:
            return
        await asyncio.sleep(min(left, 0.05))


async def _run(
    doll: FrameSource,
    url: str,
    period: float,
    stop: threading.Event,
    clock: Callable[[], float],
    name: str,
    backoff_initial: float,
    backoff_max: float,
    open_timeout: float,
    max_frames: int | None,
    status: Callable[[str], None],
    stats: StreamStats,
) -> None:
    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidURI, WebSocketException

    backoff = backoff_initial
    seq = 0

    def done() -> bool:
        return stop.is_set() or (max_frames is not None and stats.sent >= max_frames)

    while not done():
        try:
            async with connect(url, open_timeout=open_timeout, max_size=MAX_MESSAGE_BYTES, compression=None) as ws:
                stats.connects += 1
                backoff = backoff_initial
                status(f"connected to {url}")
                await ws.send(hello_message(doll.joints, name))
                next_t = clock()
                while not done():
                    frame = doll.read()
                    await ws.send(frame_to_message(frame, seq))
                    seq += 1
                    stats.sent += 1
                    next_t += period
                    delay = next_t - clock()
                    if delay < -period:  # fell behind (slow bus or link): do not burst to catch up
                        next_t = clock()
                        delay = 0.0
                    await asyncio.sleep(max(0.0, delay))
                await ws.close()
        except InvalidURI as exc:
            raise ValueError(f"server URL {url!r} is not valid ({exc})") from exc
        except (OSError, TimeoutError, WebSocketException) as exc:
            stats.failures += 1
            stats.last_error = f"{type(exc).__name__}: {exc}"
            if done():
                break
            status(f"connection to {url} lost or refused ({stats.last_error}); retrying in {backoff:.2f} s")
            await _sleep_unless(stop, backoff)
            backoff = min(backoff * 2.0, backoff_max)


__all__ = [
    "FRAME_TYPE",
    "HELLO_TYPE",
    "PROTOCOL_VERSION",
    "DollStreamError",
    "FrameSource",
    "StreamStats",
    "frame_to_message",
    "hello_message",
    "parse_doll_frame",
    "stream_doll",
]
