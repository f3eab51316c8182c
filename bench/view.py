"""Benchmark of the 3D view on top of the real simulator and controller.

Server process (this one): ``make_backend("sim", geometry)`` in real time + :class:`app.controller.Controller`
ticking at 75 Hz, driven in gait mode (every joint and the whole body move, the hold-to-run heartbeat comes from a
bench thread), and a :class:`app.view.ViewServer` drawing its snapshots.

Viewers: Python websocket clients run in a **separate process** (``multiprocessing``, spawn), so they do not count in
this process's CPU. Each decodes the binary message windows viser sends and counts, per second, the windows and the
*scene updates* (windows that carry the head segment's new pose, i.e. one drawn snapshot).

For each ``n`` the process is first measured without the view (simulator + controller alone), then with the view and
1, 5, 10 viewers; the view's share is the difference. Per frame: the view thread's CPU (``time.thread_time`` around
one atomic batch), p50/p99, and the messages in it (viser sends at most 128 per window: more splits the batch).
Prints figures and the budget beside; never asserts. Usage: ``python bench/view.py [--seconds 4]``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import multiprocessing as mp
import os
import socket
import sys
import threading
import time
from pathlib import Path

# bench/ holds other benchmarks named like our packages (bench/kinematics.py): import from the repository root.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np  # noqa: E402

BUDGET_PCT = 50.0
BUDGET = (
    "budget (README, not asserted): 10 viewers at >= 30 Hz scene updates with n = 14, view under 50 % of one core "
    "on top of the simulator + controller; one atomic batch (<= 128 messages) per snapshot"
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# ------------------------------------------------------------------------------------------------ viewer process
def _viewer_process(url: str, clients: int, warmup: float, seconds: float, out: mp.Queue) -> None:  # type: ignore[type-arg]
    """Run ``clients`` websocket viewers; report per-client (windows, scene updates) counted over ``seconds``."""
    import msgspec.msgpack
    import websockets
    import zstandard

    head = b"/robot/seg_0"

    async def viewer(index: int, counts: list[list[int]]) -> None:
        dec = zstandard.ZstdDecompressor()
        async with websockets.connect(url, max_size=None, subprotocols=["viser-v1.1.1"]) as ws:  # type: ignore[list-item]
            t_start = time.monotonic() + warmup
            t_end = t_start + seconds
            while True:
                left = t_end - time.monotonic()
                if left <= 0:
                    break
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=left)
                except TimeoutError:
                    break
                if time.monotonic() < t_start or not isinstance(raw, bytes):
                    continue
                size = int.from_bytes(raw[8:16], "little")
                inner = dec.decompress(raw[16 : 16 + size])
                counts[index][0] += 1
                if head in inner:  # cheap pre-filter, then decode to be sure it is the head's pose
                    msgs = msgspec.msgpack.decode(inner)["messages"]
                    if any(
                        m.get("name") == "/robot/seg_0" and m.get("type") != "FrameMessage" for m in msgs
                    ):
                        counts[index][1] += 1

    async def main() -> list[list[int]]:
        counts = [[0, 0] for _ in range(clients)]
        await asyncio.gather(*(viewer(i, counts) for i in range(clients)))
        return counts

    out.put(asyncio.run(main()))


# ------------------------------------------------------------------------------------------------ server side
def _cpu() -> float:
    return time.process_time()


class Rig:
    """Simulator + controller in this process, driven in gait mode by a heartbeat thread."""

    def __init__(self, n: int) -> None:
        from app.controller import Controller
        from app.modes import gait_names
        from kinematics import PAPER_ROBOT
        from robot_bridge import make_backend

        self.geometry = PAPER_ROBOT.with_segments(n)
        self.bridge = make_backend("sim", self.geometry)
        self.controller = Controller(self.geometry, self.bridge)
        self.bridge.connect()
        self.controller.start()
        self.token = self.controller.acquire_lease("bench")
        self.controller.set_mode("gait", {"gait": gait_names()[0]}, self.token)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._heartbeat, name="bench-heartbeat", daemon=True)
        self._thread.start()

    def _heartbeat(self) -> None:
        while not self._stop.is_set():
            with contextlib.suppress(Exception):  # a refused heartbeat just leaves the robot still
                self.controller.set_drive(0.5, None, 140.0, 0.0, token=self.token)
            self._stop.wait(0.1)

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.controller.stop()
        self.bridge.close()


def measure_base(rig: Rig, seconds: float) -> float:
    """Process CPU share (% of one core) of the simulator + controller alone."""
    time.sleep(0.5)
    c0, w0 = _cpu(), time.monotonic()
    time.sleep(seconds)
    return 100.0 * (_cpu() - c0) / (time.monotonic() - w0)


def measure_view(rig: Rig, clients: int, seconds: float, base_pct: float) -> str:
    from app.view import ViewServer

    view = ViewServer(rig.controller, port=_free_port(), geometry=rig.geometry)
    view.start()
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    warmup = 1.5
    proc = ctx.Process(target=_viewer_process, args=(f"ws://127.0.0.1:{view.port}", clients, warmup, seconds, out))
    proc.start()
    try:
        time.sleep(warmup + 1.0)  # the process spawn, the connection and the initial scene
        f0, c0, w0, msgs0 = view.frames, _cpu(), time.monotonic(), getattr(view, "frame_messages_total", 0)
        len0 = getattr(view, "frame_count_total", 0)
        time.sleep(seconds - 1.0)
        wall = time.monotonic() - w0
        cpu_pct = 100.0 * (_cpu() - c0) / wall
        frames = view.frames - f0
        per = np.asarray(view.frame_cpu_s[-max(frames, 1) :]) * 1000.0
        nmsg = np.asarray(getattr(view, "frame_messages", [])[-max(frames, 1) :])
        drawn = max(getattr(view, "frame_count_total", 0) - len0, 1)
        mean_msgs = (getattr(view, "frame_messages_total", 0) - msgs0) / drawn
        counts = out.get(timeout=seconds + 30)
    finally:
        proc.join(timeout=30)
        view.stop()
    windows = np.asarray([c[0] for c in counts]) / seconds
    updates = np.asarray([c[1] for c in counts]) / seconds
    view_pct = cpu_pct - base_pct
    verdict = "-" if clients != 10 or rig.geometry.segments != 14 else None
    ok = "OK" if (view_pct < BUDGET_PCT and updates.min() >= 30.0) else "over budget"
    verdict = verdict or ok
    return (
        f"n={rig.geometry.segments:2d} clients={clients:2d}: view frames {frames / wall:5.1f} Hz, "
        f"view-thread CPU/frame p50 {np.percentile(per, 50):5.2f} ms p99 {np.percentile(per, 99):5.2f} ms, "
        f"msgs/frame mean {mean_msgs:5.1f} "
        f"max {int(nmsg.max()) if nmsg.size else 0:3d}; process CPU {cpu_pct:5.1f} % = sim+controller "
        f"{base_pct:4.1f} % + view {view_pct:5.1f} % (budget < {BUDGET_PCT:.0f} %); scene updates/client min "
        f"{updates.min():5.1f} mean {updates.mean():5.1f} Hz (budget >= 30), windows/client mean {windows.mean():5.1f} "
        f"Hz, load avg {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs  [{verdict}]"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="measuring window per case")
    parser.add_argument("--segments", type=int, nargs="*", default=[4, 14])
    parser.add_argument("--clients", type=int, nargs="*", default=[1, 5, 10])
    args = parser.parse_args()
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    import logging

    logging.getLogger("viser").setLevel(logging.WARNING)
    for n in args.segments:
        rig = Rig(n)
        try:
            base = measure_base(rig, args.seconds)
            print(f"n={n:2d} simulator + controller alone: process CPU {base:5.1f} % of one core", flush=True)
            for clients in args.clients:
                print(measure_view(rig, clients, args.seconds, base), flush=True)
        finally:
            rig.close()
    print(BUDGET)


if __name__ == "__main__":
    main()
