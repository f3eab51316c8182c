"""Benchmark of the 3D view: CPU per snapshot and the update rate delivered to 1, 5 and 10 websocket clients.

Runs a real ViewServer fed by hand-built snapshots at the controller's 75 Hz for n = 4 and 14, with Python websocket
clients connected to viser's websocket (they count the binary message batches they receive). Prints figures and the
budget; never asserts. Usage: ``python bench/view.py``.
"""

from __future__ import annotations

import asyncio
import os
import socket
import sys
import threading
import time
from pathlib import Path

# bench/ holds other benchmarks named like our packages (bench/kinematics.py): import from the repository root.
sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np  # noqa: E402
import websockets  # noqa: E402

from app.view import ViewServer  # noqa: E402
from app.view.testing import SnapshotSource, make_snapshot  # noqa: E402
from kinematics import PAPER_ROBOT  # noqa: E402

BUDGET = "budget: 10 viewers at >= 30 Hz with n = 14 under 50 % of one core (on top of the simulator)"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _client(url: str, seconds: float, counts: list[int], index: int) -> None:
    async with websockets.connect(url, max_size=None, subprotocols=["viser-v1.1.1"]) as ws:  # type: ignore[list-item]
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                await asyncio.wait_for(ws.recv(), timeout=end - time.monotonic())
            except TimeoutError:
                break
            counts[index] += 1


def run(n: int, clients: int, seconds: float = 4.0) -> None:
    g = PAPER_ROBOT.with_segments(n)
    source = SnapshotSource(g)
    view = ViewServer(source, port=_free_port(), geometry=g)
    view.start()
    stop = threading.Event()

    def tick() -> None:  # a stand-in control tick at 75 Hz: a moving, bending robot with spinning screws
        k = 0
        while not stop.is_set():
            t = k / 75.0
            q = np.zeros((n - 1, 2))
            q[:, 1] = 0.4 * np.sin(t + np.arange(n - 1))
            source.publish(
                make_snapshot(
                    g, seq=k, stamp=t, joint_angles=q, joint_targets=q * 1.1, screw_speeds=np.full(n, 5.0),
                    head=(0.1 * t, 0.0, 0.05 * t), turning_radius_m=0.8, fitted_radius_m=0.85,
                )
            )
            k += 1
            time.sleep(1 / 75.0)

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    counts = [0] * clients

    async def main() -> None:
        await asyncio.gather(*(_client(f"ws://127.0.0.1:{view.port}", seconds, counts, i) for i in range(clients)))

    time.sleep(0.5)
    frames0, cpu0, wall0 = view.frames, time.process_time(), time.monotonic()
    asyncio.run(main())
    wall = time.monotonic() - wall0
    cpu = time.process_time() - cpu0
    frames = view.frames - frames0
    stop.set()
    ticker.join()
    per = np.asarray(view.frame_cpu_s[-max(frames, 1) :]) * 1000
    view.stop()
    rates = np.asarray(counts) / seconds
    print(
        f"n={n:2d} clients={clients:2d}: view frames {frames / wall:5.1f} Hz, view thread CPU/frame p50 "
        f"{np.percentile(per, 50):.2f} ms p99 {np.percentile(per, 99):.2f} ms; process CPU {100 * cpu / wall:5.1f} % "
        f"of one core (includes the websocket clients); messages/client min {rates.min():5.1f} Hz "
        f"mean {rates.mean():5.1f} Hz"
    )


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    for n in (4, 14):
        for clients in (1, 5, 10):
            run(n, clients)
    print(BUDGET)
