"""Doll frames over a real WebSocket (127.0.0.1): format, parser, and a client that reconnects by itself."""

from __future__ import annotations

import asyncio
import json
import math
import queue
import socket
import threading

import numpy as np
import pytest
from websockets.asyncio.server import serve

from voodoo.doll import Doll, DollFrame, default_sensor_map
from voodoo.emulated_bus import EmulatedDoll
from voodoo.stream import DollStreamError, frame_to_message, parse_doll_frame, stream_doll


def frame(joints: int = 2) -> DollFrame:
    return DollFrame(
        3.25,
        np.array([[0.1, -0.2], [0.3, 0.0]])[:joints],
        np.array([True, False])[:joints],
        (None, "yaw: magnet too weak (COMP high)")[:joints],
    )


def test_round_trip() -> None:
    msg = frame_to_message(frame(), 7)
    data = json.loads(msg)
    assert data["type"] == "doll_frame" and data["seq"] == 7
    back = parse_doll_frame(msg, 2)
    assert back.seq == 7 and back.stamp == 3.25
    np.testing.assert_allclose(back.angles, [[0.1, -0.2], [0.3, 0.0]])
    assert back.healthy.tolist() == [True, False]
    assert back.faults == (None, "yaw: magnet too weak (COMP high)")
    assert parse_doll_frame(msg.encode(), 2).seq == 7


def good() -> dict:
    return json.loads(frame_to_message(frame(), 1))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(type="hello"), "type: expected 'doll_frame'"),
        (lambda d: d.pop("stamp"), "stamp: missing"),
        (lambda d: d.update(seq=-1), "seq: expected a whole number"),
        (lambda d: d.update(seq=True), "seq: expected a whole number"),
        (lambda d: d["angles"].pop(), r"angles: expected 2 \[pitch, yaw\] pairs"),
        (lambda d: d["angles"][0].append(0.0), r"angles\[0\]: expected \[pitch, yaw\]"),
        (lambda d: d["angles"][1].__setitem__(0, "x"), r"angles\[1\]\[0\]: expected a number"),
        (lambda d: d["angles"][1].__setitem__(1, 4.0), r"angles\[1\]\[1\]: expected radians within"),
        (lambda d: d.update(healthy=[1, 0]), "healthy: expected 2 booleans"),
        (lambda d: d.update(faults=[None]), "faults: expected 2 entries"),
        (lambda d: d.update(faults=["x", None]), r"faults\[0\]: a healthy joint has no fault"),
        (lambda d: d.update(stamp="now"), "stamp: expected a number"),
    ],
)
def test_parser_rejects(change, message: str) -> None:
    d = good()
    change(d)
    with pytest.raises(DollStreamError, match=message):
        parse_doll_frame(json.dumps(d), 2)


def test_parser_rejects_nan_and_junk() -> None:
    text = frame_to_message(frame(), 1).replace("0.1", "NaN", 1)
    with pytest.raises(DollStreamError, match="NaN is not allowed"):
        parse_doll_frame(text, 2)
    with pytest.raises(DollStreamError, match="not JSON"):
        parse_doll_frame("{", 2)
    with pytest.raises(DollStreamError, match="JSON object"):
        parse_doll_frame("[1]", 2)
    with pytest.raises(DollStreamError, match="at most"):
        parse_doll_frame("x" * 70000, 2)
    with pytest.raises(ValueError):
        frame_to_message(DollFrame(math.nan, np.zeros((1, 2)), np.ones(1, bool), (None,)), 0)


class Server:
    """A websockets server on 127.0.0.1 in its own thread; collects (connection number, message)."""

    def __init__(self, port: int = 0) -> None:
        self.port = port
        self.messages: queue.Queue[tuple[int, str]] = queue.Queue()
        self.connections = 0
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._stop: asyncio.Future | None = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        assert self._ready.wait(10), "server did not start"

    async def _handler(self, ws) -> None:
        self.connections += 1
        n = self.connections
        async for msg in ws:
            self.messages.put((n, msg))

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)

        async def main() -> None:
            self._stop = self._loop.create_future()
            async with serve(self._handler, "127.0.0.1", self.port) as server:
                self.port = server.sockets[0].getsockname()[1]
                self._ready.set()
                await self._stop

        self._loop.run_until_complete(main())
        self._loop.close()

    def stop(self) -> None:
        self._loop.call_soon_threadsafe(lambda: self._stop.done() or self._stop.set_result(None))
        self._thread.join(10)
        assert not self._thread.is_alive()


def wait_for(q: queue.Queue, pred, timeout: float = 10.0):
    while True:
        item = q.get(timeout=timeout)  # raises queue.Empty: bounded
        if pred(item):
            return item


def test_client_streams_and_reconnects_after_server_restart() -> None:
    cfg = default_sensor_map(2, bus=1, mux_address=0x70)
    emu = EmulatedDoll(cfg)
    doll = Doll.open(cfg, emu.bus_factory)
    emu.set_pose([[0.1, 0.2], [-0.3, 0.0]])
    server = Server()
    port = server.port
    stop = threading.Event()
    statuses: list[str] = []
    result: dict = {}

    def client() -> None:
        result["stats"] = stream_doll(
            doll,
            f"ws://127.0.0.1:{port}",
            100.0,
            stop,
            backoff_initial_s=0.05,
            backoff_max_s=0.2,
            on_status=statuses.append,
        )

    t = threading.Thread(target=client, daemon=True)
    t.start()
    try:
        _, hello = wait_for(server.messages, lambda m: True)
        assert json.loads(hello) == {"type": "doll_hello", "version": 1, "joints": 2, "name": "Voodoo doll"}
        _, msg = wait_for(server.messages, lambda m: json.loads(m[1])["type"] == "doll_frame")
        f = parse_doll_frame(msg, 2)
        np.testing.assert_allclose(f.angles, [[0.1, 0.2], [-0.3, 0.0]], atol=1e-3)
        first_seq = f.seq
        server.stop()
        server = Server(port)  # same port: the client must find it again by itself
        n, msg = wait_for(server.messages, lambda m: json.loads(m[1])["type"] == "doll_frame")
        assert n == 1 and parse_doll_frame(msg, 2).seq > first_seq
    finally:
        stop.set()
        t.join(10)
        server.stop()
    assert not t.is_alive()
    stats = result["stats"]
    assert stats.connects >= 2 and stats.sent >= 2
    assert any("connected" in s for s in statuses)


def test_client_gives_up_cleanly_when_stopped_while_disconnected() -> None:
    with socket.socket() as s:  # a port with nobody listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    stop = threading.Event()
    cfg = default_sensor_map(1)
    emu = EmulatedDoll(cfg)
    doll = Doll.open(cfg, emu.bus_factory)
    result: dict = {}
    t = threading.Thread(
        target=lambda: result.setdefault("s", stream_doll(doll, f"ws://127.0.0.1:{port}", 50, stop)), daemon=True
    )
    t.start()
    threading.Event().wait(0.3)
    stop.set()
    t.join(10)
    assert not t.is_alive()
    assert result["s"].failures >= 1 and result["s"].sent == 0


def test_client_argument_errors() -> None:
    with pytest.raises(ValueError, match="ws://"):
        stream_doll(None, "http://x", 10, threading.Event())  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rate"):
        stream_doll(None, "ws://127.0.0.1:1", 0, threading.Event())  # type: ignore[arg-type]
