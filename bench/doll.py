"""Cost of reading the Voodoo Doll: host-side time per full read, I2C bus time, and frame -> command latency.

Run: ``python bench/doll.py`` (``--repeats N``). Never asserts; prints p50/p99 beside the budget.

* Host-side cost of one full doll read (6 and 16 sensors; 3 and 8 joints) through the real driver against the
  emulated bus: Python, ctypes message building and decoding. On a real adapter add the kernel/ioctl time.
* I2C bus time per read at 100 and 400 kHz, computed from the transaction sizes of that read (START, address +
  R/W, ACK bits, repeated STARTs, STOP, bus-free time): the physical floor of the bus, before any host overhead.
* Latency from a doll frame arriving at the station (``Controller.submit_doll_frame``) to the command leaving for
  the bridge (``bridge.send``), when the tick runs right after the frame (add up to one control period of
  waiting for the next tick; 75 Hz -> 13.3 ms).

Budget context: the doll streams at 200 Hz (5 ms per frame); the issue asks the robot to follow within one tick
plus the link, and stale frames (> 250 ms) hold the robot.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import numpy as np  # noqa: E402

from voodoo.doll import Doll, default_sensor_map  # noqa: E402
from voodoo.emulated_bus import (  # noqa: E402
    FAST_MODE_HZ,
    STANDARD_MODE_HZ,
    EmulatedDoll,
    bus_time_s,
    recorded_transactions,
)
from voodoo.stream import frame_to_message  # noqa: E402

FRAME_PERIOD_MS = 1000.0 / 200.0


def _time(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    for _ in range(max(3, repeats // 20)):
        fn()
    samples = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        fn()
        samples[i] = time.perf_counter() - start
    samples *= 1e6
    return float(np.percentile(samples, 50)), float(np.percentile(samples, 99))


def _doll(joints: int, mux: bool) -> tuple[Doll, EmulatedDoll]:
    cfg = default_sensor_map(joints, bus=1, mux_address=0x70 if mux else None)
    emu = EmulatedDoll(cfg)
    return Doll.open(cfg, emu.bus_factory), emu


def bench_reads(repeats: int) -> None:
    print("one full doll read, host side (emulated bus; excludes kernel/ioctl time)")
    for joints, mux, label in (
        (3, True, "6 sensors, 3 joints, 1 mux"),
        (8, True, "16 sensors, 8 joints, 1 mux"),
        (8, False, "16 sensors, programmed addresses, no mux"),
    ):
        doll, emu = _doll(joints, mux)
        doll.read()
        p50, p99 = _time(doll.read, repeats)
        bus = emu.buses[1]
        bus.log.clear()
        doll.read()  # steady state: the mux channel cache is warm from the previous read
        trs = recorded_transactions(bus.log)
        print(f"  {label:<42} p50 {p50:8.1f} us  p99 {p99:8.1f} us   (frame period {FRAME_PERIOD_MS:.1f} ms)")
        for hz in (STANDARD_MODE_HZ, FAST_MODE_HZ):
            t = bus_time_s(trs, hz) * 1e3
            note = "fits" if t < FRAME_PERIOD_MS else "DOES NOT FIT"
            print(
                f"      I2C bus time at {hz // 1000:3d} kHz: {t:6.2f} ms per read in {len(trs)} transaction(s) "
                f"-> max {1000.0 / t:6.0f} reads/s; {note} in the 200 Hz frame period"
            )


def bench_latency(repeats: int) -> None:
    """Doll frame (JSON, as it arrives on ``WS /api/v1/doll``) -> parse, limits, tick -> ``bridge.send``."""
    from app.controller import Controller
    from kinematics import PAPER_ROBOT
    from robot_bridge.base import make_backend

    print("doll frame arriving at the station -> command leaving for the bridge")
    geometry = PAPER_ROBOT
    bridge = make_backend("sim", geometry, realtime=False)
    bridge.connect()
    sent: list[float] = []
    original = bridge.send

    def send(command):  # type: ignore[no-untyped-def]
        sent.append(time.perf_counter())
        return original(command)

    bridge.send = send  # type: ignore[method-assign]
    period = 1.0 / 75.0
    try:
        bridge.step(period)  # first telemetry
        controller = Controller(geometry, bridge)
        token = controller.acquire_lease("bench")
        doll, emu = _doll(geometry.joints, True)
        emu.set_pose(np.zeros((geometry.joints, 2)))
        controller.submit_doll_frame(frame_to_message(doll.read(), 0))
        controller.tick()
        controller.set_mode("puppet", None, token)
        samples = []
        rng = np.random.default_rng(0)
        for seq in range(1, repeats + 1):
            bridge.step(period)
            emu.set_pose(rng.uniform(-0.02, 0.02, (geometry.joints, 2)))  # small moves: no rate limiting
            message = frame_to_message(doll.read(), seq)
            sent.clear()
            start = time.perf_counter()
            controller.submit_doll_frame(message)
            controller.tick()
            samples.append((sent[-1] - start) * 1e6)
        snap = controller.latest_snapshot()
        assert snap is not None and snap.mode == "puppet", "the bench must measure puppet mode"
    finally:
        bridge.close()
    a = np.array(samples)
    print(
        f"  submit_doll_frame + tick -> bridge.send   p50 {np.percentile(a, 50):8.1f} us  "
        f"p99 {np.percentile(a, 99):8.1f} us   (budget p99 < 2 ms on the server)"
    )
    print(
        f"  plus the wait for the next control tick: 0 .. {1000.0 * period:.1f} ms at 75 Hz "
        "(inputs only update intent; the tick sends)"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=500)
    args = parser.parse_args(argv)
    bench_reads(args.repeats)
    bench_latency(args.repeats)


if __name__ == "__main__":
    main()
