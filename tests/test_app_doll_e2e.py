"""End to end: a scripted emulated Voodoo Doll streams to a real ``arcsnake sim`` over a real WebSocket.

The doll side is the real driver stack (AS5048B driver over the emulated I2C bus, the doll file's zero offsets and
signs, the WebSocket stream client); the station is the real console script serving the real app with uvicorn on
loopback. The test reads the station's snapshots from ``WS /api/v1/stream``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from kinematics import PAPER_ROBOT
from kinematics.limits import doll_limit_set
from voodoo.doll import Doll, DollFrame, default_sensor_map
from voodoo.emulated_bus import EmulatedDoll
from voodoo.stream import stream_doll

JOINTS = PAPER_ROBOT.joints
TICK_S = 1.0 / 75.0
DOLL_TIMEOUT_S = 0.25  # the controller's default doll_timeout_s (issue 6)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture()
def station() -> Iterator[str]:
    """``arcsnake sim`` on a free loopback port, without the 3D view; yields the API base URL."""
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "sim", "--no-view", "--port", str(port), "--terrain", "gravel"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60.0
        while True:
            assert proc.poll() is None, f"arcsnake sim exited: {proc.stdout.read() if proc.stdout else ''}"
            try:
                if httpx.get(f"{base}/api/v1/state", timeout=1.0).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "arcsnake sim did not come up within 60 s"
            time.sleep(0.1)
        yield base
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


class ScriptedDoll:
    """The real doll reader over an emulated bus whose magnets the test places (thread-safe ``pose``)."""

    def __init__(self) -> None:
        config = default_sensor_map(JOINTS, bus=1, mux_address=0x70)
        config = type(config)(sensors=config.sensors, alpha=1.0, name="scripted doll")  # no smoothing: exact poses
        self.emulated = EmulatedDoll(config)
        self.doll = Doll.open(config, self.emulated.bus_factory)
        self._lock = threading.Lock()
        self._pose = np.zeros((JOINTS, 2))

    @property
    def joints(self) -> int:
        return JOINTS

    def set_pose(self, pose: np.ndarray) -> None:
        with self._lock:
            self._pose = np.array(pose, dtype=float)

    def read(self) -> DollFrame:
        with self._lock:
            self.emulated.set_pose(self._pose)
            return self.doll.read()


class SnapshotLog:
    """Collects every snapshot the station streams, on a thread."""

    def __init__(self, base: str) -> None:
        self.url = base.replace("http://", "ws://") + "/api/v1/stream"
        self.items: list[dict] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        with connect(self.url, open_timeout=10) as ws:
            while not self._stop.is_set():
                try:
                    self.items.append(json.loads(ws.recv(timeout=0.5)))
                except TimeoutError:
                    continue

    def mark(self) -> int:
        return len(self.items)

    def since(self, mark: int) -> list[dict]:
        return self.items[mark:]

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def _angles(joints: dict) -> np.ndarray:
    return np.stack([joints["pitch"], joints["yaw"]], -1)


def _wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


def test_streamed_doll_drives_the_simulated_robot(station: str) -> None:
    client = httpx.Client(base_url=station + "/api/v1", timeout=5.0)
    doll = ScriptedDoll()
    stop_stream = threading.Event()
    stream = threading.Thread(
        target=stream_doll,
        args=(doll, station.replace("http://", "ws://") + "/api/v1/doll", 200.0, stop_stream),
        daemon=True,
    )
    stream.start()
    log = SnapshotLog(station)
    stop_heartbeat = threading.Event()
    try:
        _wait_for(lambda: client.get("/state").json()["doll_source"] == "doll", 20, "the doll's first frames")
        # One doll at a time: a second stream is turned away with a reason.
        with connect(station.replace("http://", "ws://") + "/api/v1/doll", open_timeout=5) as second:
            with pytest.raises(ConnectionClosed) as closed:
                second.recv(timeout=5)
            assert closed.value.rcvd is not None and closed.value.rcvd.code == 1013
        token = client.post("/control", json={"client_id": "doll-e2e"}).json()["token"]
        auth = {"Authorization": f"Bearer {token}"}
        response = client.put("/mode", json={"mode": "puppet"}, headers=auth)
        assert response.status_code == 200, response.text

        # Hold-to-run in puppet mode: the screws may turn while the doll drives the joints (the ledge climb).
        def heartbeat() -> None:
            while not stop_heartbeat.is_set():
                client.put("/drive", json={"speed": 0.3}, headers=auth)
                stop_heartbeat.wait(0.05)

        beat = threading.Thread(target=heartbeat, daemon=True)
        beat.start()

        # 1. The doll moves smoothly (below the joint rate limit): every tick's command is the latest doll frame.
        mark = log.mark()
        t0 = time.monotonic()
        while (t := time.monotonic() - t0) < 1.5:
            pose = np.zeros((JOINTS, 2))
            # Slow next to the 1.5 rad/s joint rate limit, so that even a tick that starts 200 ms late on this
            # shared machine catches up at once (the limit allows two periods' worth of motion per tick).
            pose[0, 1] = 0.4 * math.sin(2 * math.pi * 0.08 * t)  # head yaw, at most 0.2 rad/s
            pose[2, 0] = -0.25 * math.sin(2 * math.pi * 0.08 * t)  # tail pitch, at most 0.13 rad/s
            doll.set_pose(pose)
            time.sleep(0.005)
        moving = [s for s in log.since(mark) if s["mode"] == "puppet" and s["doll_source"] == "doll"]
        assert len(moving) > 50, "too few snapshots while the doll moved"
        gaps = np.array([np.abs(_angles(s["targets"]) - _angles(s["doll"])).max() for s in moving])
        # The command of a tick is the newest doll frame itself; only a tick that starts very late may trail it.
        assert np.mean(gaps < 1e-9) > 0.9, f"only {np.mean(gaps < 1e-9):.0%} of ticks sent the newest doll frame"
        assert gaps.max() < 0.05, f"the command trailed the doll by {gaps.max():.3f} rad"
        assert any(s["targets"]["screws"][0] != 0.0 for s in moving), "the drive should turn the screws meanwhile"
        # While the doll streams it owns puppet input: an API client's joints are refused.
        refused = client.put("/joints", json={"pitch": [0.0] * JOINTS, "yaw": [0.0] * JOINTS}, headers=auth)
        assert refused.status_code == 409 and refused.json()["code"] == "doll_streaming", refused.text

        # 2. The measured joints settle on a held doll pose.
        held = np.array([[0.0, 0.3], [0.1, -0.2], [-0.15, 0.0]])
        doll.set_pose(held)
        time.sleep(1.5)
        state = client.get("/state").json()
        np.testing.assert_allclose(_angles(state["targets"]), held, atol=2 * 2 * math.pi / 16384)
        np.testing.assert_allclose(_angles(state["joints"]), held, atol=0.01)

        # 3. A doll pose beyond the doll's limits is clamped into them, never passed on.
        limits = doll_limit_set(PAPER_ROBOT)
        beyond = held.copy()
        beyond[0] = [0.0, 1.45]  # 83 deg of yaw: outside the doll's 75 deg ellipse
        for alpha in np.linspace(0.0, 1.0, 40):  # get there slowly so the rate limit is not what we see
            doll.set_pose(held + alpha * (beyond - held))
            time.sleep(0.03)
        time.sleep(0.5)
        state = client.get("/state").json()
        targets = _angles(state["targets"])
        assert bool(np.all(limits.contains(targets))), targets
        np.testing.assert_allclose(targets, limits.project(_angles(state["doll"])), atol=1e-6)
        assert targets[0, 1] < 1.45 - 0.1

        # 4. The stream stops: within the doll timeout (plus one tick) the robot holds with an alarm.
        mark = log.mark()
        stop_stream.set()
        stream.join(timeout=5)
        time.sleep(1.0)
        after = log.since(mark)
        stale = [s for s in after if s["doll_age_s"] is not None and s["doll_age_s"] > DOLL_TIMEOUT_S + TICK_S]
        assert stale, "no snapshot showed the silent doll"
        hold_targets = _angles(stale[0]["targets"])
        for snap in stale:
            assert "doll_stale" in {a["code"] for a in snap["alarms"]}, snap["alarms"]
            assert snap["drive_active"] is False
            assert all(w == 0.0 for w in snap["targets"]["screws"])
            np.testing.assert_allclose(_angles(snap["targets"]), hold_targets, atol=1e-12)
        first = next(s for s in after if "doll_stale" in {a["code"] for a in s["alarms"]})
        assert first["doll_age_s"] <= DOLL_TIMEOUT_S + 2 * TICK_S
    finally:
        stop_heartbeat.set()
        stop_stream.set()
        log.stop()
        client.close()
