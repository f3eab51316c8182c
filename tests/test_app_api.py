"""The real app served by uvicorn on 127.0.0.1, a real HTTP and WebSocket client, the simulator behind it.

The station runs the simulator in lock-step with the control tick, one and a half times faster than real time (see
:mod:`app.station`): controller and simulator share one simulated clock, so every assertion about time is on
snapshot stamps and tick counts, never on the wall clock.
"""

from __future__ import annotations

import json
import math
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect as ws_connect

from app.station import Station, StationOptions

TIME_SCALE = 1.5
RATE_HZ = 75.0


@pytest.fixture(scope="module")
def station() -> Iterator[Station]:
    st = Station(StationOptions(port=0, view_port=None, time_scale=TIME_SCALE, rate_hz=RATE_HZ))
    st.start()
    try:
        yield st
    finally:
        st.stop()
    assert not st.controller.running


@pytest.fixture
def http(station: Station) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=station.api_url + "/api/v1", timeout=10.0) as client:
        yield client


class Operator:
    """A client holding the lease, with a background heartbeat for driving."""

    def __init__(self, http: httpx.Client, name: str = "operator") -> None:
        self.http = http
        r = http.post("/control", json={"client_id": name})
        assert r.status_code == 200, r.text
        self.token = r.json()["token"]
        self.headers = {"Authorization": f"Bearer {self.token}"}
        self._drive: dict[str, Any] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.errors: list[str] = []

    def put(self, path: str, body: Any) -> httpx.Response:
        return self.http.put(path, json=body, headers=self.headers)

    def post(self, path: str, body: Any = None) -> httpx.Response:
        return self.http.post(path, json=body, headers=self.headers)

    def ok(self, response: httpx.Response) -> dict[str, Any]:
        assert response.status_code == 200, response.text
        return response.json()

    def drive(self, **body: Any) -> None:
        """Keep sending PUT /drive (the heartbeat) every 15 ms of wall time until ``silence``."""
        self._drive = body
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._beat, daemon=True)
            self._thread.start()

    def _beat(self) -> None:
        with httpx.Client(base_url=str(self.http.base_url), timeout=10.0) as client:
            while not self._stop.is_set():
                r = client.put("/drive", json=self._drive, headers=self.headers)
                if r.status_code != 200:
                    self.errors.append(r.text)
                self._stop.wait(0.015)

    def silence(self) -> None:
        """Stop the heartbeat thread (the client goes silent; no release is sent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None

    def close(self) -> None:
        self.silence()
        self.http.delete("/control", headers=self.headers)


@pytest.fixture
def operator(http: httpx.Client, station: Station) -> Iterator[Operator]:
    op = Operator(http)
    # Start every test from the same place: no e-stop, simulator reset, hold, concrete.
    op.ok(op.post("/estop/reset"))
    op.ok(op.post("/sim/reset"))
    op.ok(op.put("/sim/terrain", {"name": "concrete"}))
    wait_for(http, lambda s: s["mode"] == "hold" and s["terrain"] == "concrete" and not s["alarms"])
    try:
        yield op
    finally:
        op.close()


def state(http: httpx.Client) -> dict[str, Any]:
    r = http.get("/state")
    assert r.status_code == 200, r.text
    return r.json()


def wait_for(http: httpx.Client, predicate: Any, timeout_s: float = 30.0) -> dict[str, Any]:
    """Poll GET /state until ``predicate(state)``; the timeout only guards against a hang."""
    deadline = time.monotonic() + timeout_s
    while True:
        s = state(http)
        if predicate(s):
            return s
        assert time.monotonic() < deadline, f"condition not reached; last state: {json.dumps(s)[:2000]}"
        time.sleep(0.03)


def wait_sim_time(http: httpx.Client, seconds: float) -> dict[str, Any]:
    start = state(http)["stamp"]
    return wait_for(http, lambda s: s["stamp"] >= start + seconds, timeout_s=seconds / TIME_SCALE * 10 + 30)


def stream(station: Station) -> Any:
    return ws_connect(station.api_url.replace("http", "ws") + "/api/v1/stream", open_timeout=10)


# ----------------------------------------------------------------------------------------- reading
def test_robot_describes_the_geometry_and_the_station(http: httpx.Client, station: Station) -> None:
    r = http.get("/robot")
    assert r.status_code == 200
    robot = r.json()
    assert robot["segments"] == 4 and robot["joints"] == 3
    assert robot["half_pitch_m"] == pytest.approx(0.182)
    assert robot["backend"] == "sim"
    assert set(robot["modes"]) == {"hold", "puppet", "tunneling", "m_config", "compliant", "gait"}
    assert "gravel" in robot["terrains"] and robot["gaits"]
    assert robot["limits"]["robot"]["yaw_max_rad"] == pytest.approx(math.pi / 2)
    docs = httpx.get(station.api_url + "/docs")
    assert docs.status_code == 200
    schema = httpx.get(station.api_url + "/openapi.json").json()
    assert "/api/v1/drive" in schema["paths"]
    drive_schema = schema["components"]["schemas"]["DriveRequest"]["properties"]["speed"]
    assert drive_schema["maximum"] == 1 and drive_schema["minimum"] == -1


def test_state_has_the_documented_keys(http: httpx.Client) -> None:
    s = state(http)
    for key in ("mode", "estop", "joints", "targets", "screws", "pose", "prediction", "link", "alarms"):
        assert key in s
    assert len(s["joints"]["pitch"]) == 3 and len(s["joints"]["yaw"]) == 3
    assert len(s["screws"]["velocity"]) == 4
    assert {"x", "y", "heading", "segments"} <= set(s["pose"]) and len(s["pose"]["segments"]) == 4
    assert {"turning_radius_m", "icr"} <= set(s["prediction"])


def test_stream_sends_snapshots_in_order(station: Station) -> None:
    with stream(station) as ws:
        seqs = [json.loads(ws.recv(timeout=10))["seq"] for _ in range(10)]
    assert seqs == sorted(seqs) and len(set(seqs)) == 10


def test_a_slow_stream_client_skips_snapshots_and_does_not_slow_the_tick(station: Station, http: httpx.Client) -> None:
    # A small receive window and message queue on our side and no compression (a deflated snapshot is a tenth of its
    # size, so buffers would hold seconds of them), so that what piles up is the server's business.
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8192)  # before connecting: it sets the window scale
    sock.connect(("127.0.0.1", station.api_port))
    url = station.api_url.replace("http", "ws") + "/api/v1/stream"
    with ws_connect(url, sock=sock, open_timeout=10, max_queue=2, compression=None) as slow:
        first = json.loads(slow.recv(timeout=10))["seq"]
        before = state(http)["seq"]
        time.sleep(3.0)  # not reading at all: the tick goes on
        after = state(http)["seq"]
        assert after - before >= 20
        # Draining the socket quickly catches up to the present: old snapshots were dropped, not queued.
        latest, received = first, 0
        deadline = time.monotonic() + 5.0
        while latest < after and time.monotonic() < deadline:
            latest = json.loads(slow.recv(timeout=10))["seq"]
            received += 1
        assert latest >= after
        # Had the snapshots been queued, every one of them would have had to come through first.
        assert received < (after - first) / 2, f"{received} messages for {after - first} snapshots: queued"


# ----------------------------------------------------------------------------------------- driving
def test_tunneling_at_half_a_metre_drives_a_half_metre_circle(operator: Operator, http: httpx.Client) -> None:
    operator.ok(operator.put("/sim/terrain", {"name": "gravel"}))
    operator.ok(operator.put("/mode", {"mode": "tunneling", "turning_radius_m": 0.5}))
    operator.drive(speed=1.0, turning_radius_m=0.5)
    try:
        start = wait_for(http, lambda s: not s["transition"] and s["mode"] == "tunneling")
        s = wait_for(http, lambda s: s["stamp"] >= start["stamp"] + 20.0, timeout_s=120)
    finally:
        operator.silence()
    assert s["prediction"]["turning_radius_m"] == pytest.approx(0.5, rel=1e-3)  # from the command
    assert s["prediction"]["measured"]["turning_radius_m"] == pytest.approx(0.5, rel=0.03)  # from telemetry
    fitted = s["prediction"]["fitted_radius_m"]
    assert fitted is not None and abs(fitted - 0.5) <= 0.03 * 0.5
    assert np.allclose(s["targets"]["yaw"], s["targets"]["yaw"][0])  # equal planar angles
    screws = np.array(s["targets"]["screws"])
    assert np.allclose(np.abs(screws), abs(screws[0])) and np.all(screws[:-1] * screws[1:] < 0)  # alternating
    assert not operator.errors


def test_m_config_with_radius_zero_turns_in_place(operator: Operator, http: httpx.Client) -> None:
    operator.ok(operator.put("/mode", {"mode": "m_config", "theta_m_deg": 140.0, "turning_radius_m": 0.0}))
    operator.drive(speed=1.0)
    try:
        start = wait_for(http, lambda s: not s["transition"] and s["mode"] == "m_config")
        s = wait_for(http, lambda s: s["stamp"] >= start["stamp"] + 10.0, timeout_s=120)
    finally:
        operator.silence()
    c0 = np.mean(np.array(start["pose"]["segments"])[:, :2], axis=0)
    c1 = np.mean(np.array(s["pose"]["segments"])[:, :2], axis=0)
    turned = abs(math.remainder(s["pose"]["heading"] - start["pose"]["heading"], 2 * math.pi))
    assert turned > 0.3  # it turned...
    assert np.linalg.norm(c1 - c0) < 0.1 * turned  # ...about its own centre
    # The commanded prediction puts the centre of rotation on the centroid...
    icr = s["prediction"]["icr_world"]
    assert icr is not None and np.linalg.norm(np.array(icr) - c1) < 0.03
    # ...and so does the measured one while the screws run at their commanded speeds (on a loaded machine the
    # heartbeat may lapse for a moment; the simulator's screws then decelerate on their own limit).
    measured = s["prediction"]["measured"]["icr_world"]
    if np.allclose(s["screws"]["velocity"], s["targets"]["screws"], atol=0.1):
        assert measured is not None and np.linalg.norm(np.array(measured) - c1) < 0.08
    # Commanded ratios: the centroid's radius is 0, so the screw speeds are antisymmetric about the middle.
    screws = np.array(s["targets"]["screws"])
    assert np.allclose(screws, -screws[::-1], atol=1e-9)


def test_estop_stops_the_screws_within_one_tick_and_survives_mode_changes(
    operator: Operator, http: httpx.Client, station: Station
) -> None:
    operator.ok(operator.put("/mode", {"mode": "tunneling"}))
    operator.drive(speed=0.5)
    wait_for(http, lambda s: any(abs(w) > 1.0 for w in s["targets"]["screws"]))
    with stream(station) as ws:
        r = http.post("/estop")  # no lease needed
        assert r.status_code == 200
        prev = None
        while True:
            snap = json.loads(ws.recv(timeout=10))
            if snap["estop"]:
                break
            prev = snap
    assert prev is None or any(w != 0.0 for w in prev["targets"]["screws"])
    # The first snapshot that knows of the e-stop already carries stopped screws and held joints.
    assert all(w == 0.0 for w in snap["targets"]["screws"])
    if prev is not None:
        assert snap["seq"] == prev["seq"] + 1
        assert snap["targets"]["yaw"] == prev["targets"]["yaw"]
    # Driving still heartbeats, mode changes go through, the e-stop stays latched.
    operator.ok(operator.put("/mode", {"mode": "m_config"}))
    operator.ok(operator.put("/mode", {"mode": "tunneling", "turning_radius_m": 1.0}))
    s = wait_sim_time(http, 1.0)
    assert s["estop"] and s["mode"] == "tunneling"
    assert all(w == 0.0 for w in s["targets"]["screws"]) and any(a["code"] == "estop" for a in s["alarms"])
    operator.silence()
    # Only an explicit reset with the lease clears it.
    assert http.post("/estop/reset").status_code == 401
    assert state(http)["estop"]
    operator.ok(operator.post("/estop/reset"))
    assert not wait_for(http, lambda s: not s["estop"])["estop"]


def test_a_silent_client_has_its_screws_stopped_within_250_ms(
    operator: Operator, http: httpx.Client, station: Station
) -> None:
    operator.ok(operator.put("/sim/terrain", {"name": "gravel"}))
    operator.ok(operator.put("/mode", {"mode": "tunneling"}))
    operator.drive(speed=1.0)
    wait_for(http, lambda s: all(abs(w) > 8.0 for w in s["targets"]["screws"]))  # full speed
    with stream(station) as ws:
        operator.silence()  # no release, no goodbye: just silence
        last_beat = None
        stopped_at = None
        while stopped_at is None:
            snap = json.loads(ws.recv(timeout=10))
            last_beat = snap["heartbeat_stamp"]
            if all(w == 0.0 for w in snap["targets"]["screws"]):
                stopped_at = snap["stamp"]
    assert last_beat is not None
    assert stopped_at - last_beat <= 0.25 + 1e-9
    # And the simulated robot's screws do come to rest (their own acceleration limit, 30 rad/s^2, applies).
    s = wait_sim_time(http, 0.5)
    assert all(abs(w) < 0.2 for w in s["screws"]["velocity"])


# ----------------------------------------------------------------------------------------- leases
def test_a_second_client_cannot_command_without_the_lease(operator: Operator, http: httpx.Client) -> None:
    before = state(http)
    r = http.post("/control", json={"client_id": "intruder"})
    assert r.status_code == 409 and "operator" in r.json()["detail"]
    for method, path, body in (
        ("PUT", "/mode", {"mode": "tunneling"}),
        ("PUT", "/drive", {"speed": 1.0}),
        ("PUT", "/joints", {"pitch": [0, 0, 0], "yaw": [0, 0, 0]}),
        ("POST", "/estop/reset", None),
        ("POST", "/sim/reset", None),
        ("PUT", "/sim/terrain", {"name": "gravel"}),
        ("DELETE", "/control", None),
    ):
        for headers in ({}, {"Authorization": "Bearer not-the-token"}):
            r = http.request(method, path, json=body, headers=headers)
            assert r.status_code == 401, (method, path, r.text)
            assert "control" in r.json()["detail"]
    after = state(http)
    assert after["mode"] == before["mode"] and after["lease_holder"] == "operator"
    assert after["terrain"] == before["terrain"]
    # Reading is open to everyone.
    assert http.get("/state").status_code == 200 and http.get("/robot").status_code == 200


def test_the_lease_is_released_and_lapses(http: httpx.Client, station: Station) -> None:
    first = Operator(http, "first")
    assert http.delete("/control", headers=first.headers).status_code == 200
    second = Operator(http, "second")  # free again at once
    assert http.put("/mode", json={"mode": "hold"}, headers=first.headers).status_code == 401
    # Without commands the lease lapses after lease_timeout_s of controller time.
    timeout = station.controller.config.lease_timeout_s
    wait_for(http, lambda s: s["lease_holder"] is None, timeout_s=timeout / TIME_SCALE * 10 + 30)
    assert http.put("/mode", json={"mode": "hold"}, headers=second.headers).status_code == 401
    third = Operator(http, "third")
    third.close()


# ----------------------------------------------------------------------------------------- bad requests
BAD_REQUESTS = [
    # (method, path, raw body or json, expected status, words in the message)
    ("PUT", "/mode", {"mode": "warp_drive"}, 422, ["mode", "tunneling"]),
    ("PUT", "/mode", {"mode": "tunneling", "turning_radius_m": 0.05}, 422, ["turning_radius_m", "0.182"]),
    ("PUT", "/mode", {"mode": "m_config", "theta_m_deg": 200}, 422, ["theta_m_deg", "180"]),
    ("PUT", "/mode", {"mode": "gait", "gait": "moonwalk"}, 422, ["gait", "moonwalk"]),
    ("PUT", "/mode", {"mode": "hold", "colour": "red"}, 422, ["colour", "unknown"]),
    ("PUT", "/mode", {}, 422, ["mode", "missing"]),
    ("PUT", "/mode", b'{"mode": "tunneling"', 400, ["JSON"]),
    ("PUT", "/drive", {"speed": 3.0}, 422, ["speed", "1"]),
    ("PUT", "/drive", {"speed": "fast"}, 422, ["speed", "number"]),
    ("PUT", "/drive", {"speed": True}, 422, ["speed"]),
    ("PUT", "/drive", b'{"speed": NaN}', 422, ["speed", "finite"]),
    ("PUT", "/drive", {"turning_radius_m": 1.0}, 422, ["speed", "missing"]),
    ("PUT", "/drive", b"not json at all", 400, ["JSON"]),
    ("PUT", "/drive", {"speed": 0.5}, 409, ["hold", "mode"]),  # hold does not drive
    ("PUT", "/joints", {"pitch": [0, 0], "yaw": [0, 0]}, 422, ["3"]),
    ("PUT", "/joints", {"pitch": [0, 0, 0], "yaw": [0, 2.5, 0]}, 422, ["joint 1", "limits"]),
    ("PUT", "/joints", {"pitch": [0, 0, 0], "yaw": ["a", 0, 0]}, 422, ["yaw"]),
    ("PUT", "/sim/terrain", {"name": "lava"}, 422, ["lava", "gravel"]),
    ("PUT", "/sim/terrain", {"name": 7}, 422, ["name"]),
    ("GET", "/nowhere", None, 404, ["endpoint"]),
]


@pytest.mark.parametrize(("method", "path", "body", "status", "words"), BAD_REQUESTS)
def test_each_bad_request_gets_its_4xx_and_changes_nothing(
    operator: Operator, http: httpx.Client, method: str, path: str, body: Any, status: int, words: list[str]
) -> None:
    before = state(http)
    kwargs: dict[str, Any] = {"headers": {**operator.headers}}
    if isinstance(body, bytes):
        kwargs["content"] = body
        kwargs["headers"]["Content-Type"] = "application/json"
    elif body is not None:
        kwargs["json"] = body
    r = http.request(method, path, **kwargs)
    assert r.status_code == status, r.text
    detail = r.json()["detail"]
    for word in words:
        assert word.lower() in detail.lower(), detail
    after = state(http)
    for key in ("mode", "mode_params", "estop", "terrain", "lease_holder", "doll", "heartbeat_stamp"):
        assert after[key] == before[key], key
    assert after["targets"]["screws"] == [0.0] * 4


def test_a_json_body_without_its_content_type_is_told_so(operator: Operator, http: httpx.Client) -> None:
    before = state(http)
    r = http.put("/mode", content=b'{"mode": "tunneling"}', headers={**operator.headers, "Content-Type": "text/plain"})
    assert r.status_code == 400 and "Content-Type: application/json" in r.json()["detail"], r.text
    assert state(http)["mode"] == before["mode"]


def test_puppet_from_a_far_doll_is_refused_and_a_near_one_engages(
    operator: Operator, http: httpx.Client, station: Station
) -> None:
    far = {"pitch": [0.0, 0.0, 0.0], "yaw": [0.0, 0.9, 0.0]}
    operator.ok(operator.put("/joints", far))  # recorded while in hold
    r = operator.put("/mode", {"mode": "puppet"})
    assert r.status_code == 409
    assert "move the doll to match" in r.json()["detail"] and "joint 1 yaw" in r.json()["detail"]
    assert state(http)["mode"] == "hold"
    measured = state(http)["joints"]
    operator.ok(operator.put("/joints", {"pitch": measured["pitch"], "yaw": measured["yaw"]}))
    operator.ok(operator.put("/mode", {"mode": "puppet"}))
    operator.ok(operator.put("/joints", {"pitch": [0.0, 0.2, 0.0], "yaw": [0.3, 0.0, -0.3]}))
    s = wait_for(http, lambda s: abs(s["targets"]["yaw"][0] - 0.3) < 1e-6)
    assert s["targets"]["pitch"][1] == pytest.approx(0.2)


def test_the_doll_websocket_takes_frames_and_answers_bad_ones(
    operator: Operator, http: httpx.Client, station: Station
) -> None:
    url = station.api_url.replace("http", "ws") + "/api/v1/doll"
    frame = {
        "type": "doll_frame",
        "seq": 0,
        "stamp": 1.0,
        "angles": [[0.0, 0.1], [0.05, 0.0], [0.0, -0.1]],
        "healthy": [True, True, True],
        "faults": [None, None, None],
    }
    with ws_connect(url, open_timeout=10) as ws:
        ws.send(json.dumps({"type": "doll_hello", "version": 1, "joints": 3, "name": "test doll"}))
        ws.send("{not json")
        err = json.loads(ws.recv(timeout=10))
        assert "JSON" in err["error"]
        ws.send(json.dumps({**frame, "angles": [[0.0, 0.1]]}))
        err = json.loads(ws.recv(timeout=10))
        assert "angles" in err["error"] and "3" in err["error"]
        ws.send(json.dumps(frame))  # the connection stayed open: a good frame still lands
        s = wait_for(http, lambda s: s["doll"] is not None and abs(s["doll"]["yaw"][0] - 0.1) < 1e-9)
    assert s["doll_source"] == "doll"
    assert s["doll"]["pitch"][1] == pytest.approx(0.05)


def test_a_silent_doll_stream_is_closed_and_frees_the_doll_slot(station: Station) -> None:
    url = station.api_url.replace("http", "ws") + "/api/v1/doll"
    with ws_connect(url, open_timeout=10) as silent:
        silent.send(json.dumps({"type": "doll_hello", "version": 1, "joints": 3, "name": "silent doll"}))
        with pytest.raises(ConnectionClosed) as closed:
            silent.recv(timeout=30)  # nothing more is sent: the station gives up on it
        assert closed.value.rcvd is not None and closed.value.rcvd.code == 1001
    with ws_connect(url, open_timeout=10) as fresh:  # the slot is free again: this one is not turned away
        fresh.send(json.dumps({"type": "doll_hello", "version": 1, "joints": 3, "name": "fresh doll"}))
        fresh.send("{not json")
        assert "JSON" in json.loads(fresh.recv(timeout=10))["error"]
