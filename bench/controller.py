"""Benchmark of the control tick: CPU time per tick, 75 Hz jitter, and input-to-command latency.

Run: ``python bench/controller.py``. Prints p50/p99 beside the budgets (DESIGN.md "Performance budgets"); it
never asserts: figures depend on the machine and its load.

* **tick CPU**: ``time.thread_time`` around ``Controller.tick()`` (intent, telemetry checks, mode targets, the
  safety filter, ``bridge.send``, two motion predictions, the trajectory fit, publishing), stepped simulator,
  tunneling at full speed with a heartbeat every tick. Budget for n = 14: under 1 ms.
* **jitter**: the tick thread at 75 Hz against the real-time simulator for a few seconds; deviation of each tick's
  start-to-start interval from the period. Budget: p99 under 2 ms.
* **input -> command**: a puppet input (``set_puppet_joints``) arrives at a random moment; "processing" is from the
  tick picking it up to the command leaving for ``bridge.send`` (the budget, p99 under 2 ms); "incl. wait" adds
  the wait for the next tick, which is up to one period (13.3 ms) by design of a fixed-rate tick.
"""

from __future__ import annotations

import random
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import kinematics as K
from app.controller import Controller
from app.station import SimClock
from robot_bridge import make_backend


def pct(values: list[float] | np.ndarray, q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q))


def bench_tick_cpu(n: int, ticks: int = 1500) -> tuple[float, float]:
    """p50/p99 CPU time of one tick in ms, stepped simulator, tunneling at full speed."""
    geometry = K.PAPER_ROBOT.with_segments(n)
    clock = SimClock()
    sim = make_backend("sim", geometry, realtime=False, terrain="gravel")
    sim.connect()
    sim.step(1 / 75)
    controller = Controller(geometry, sim, clock=clock)
    token = controller.acquire_lease("bench")
    controller.set_mode("tunneling", {"turning_radius_m": 1.0}, token)
    cpu: list[float] = []
    for k in range(ticks + 200):
        controller.set_drive(1.0, token=token)
        t0 = time.thread_time()
        controller.tick()
        t1 = time.thread_time()
        if k >= 200:  # past the mode transition
            cpu.append((t1 - t0) * 1e3)
        clock.advance(1 / 75)
        sim.step(1 / 75)
    sim.close()
    return pct(cpu, 50), pct(cpu, 99)


def bench_realtime(n: int, seconds: float = 4.0) -> dict[str, float]:
    """Jitter and input->command latency with the tick thread at 75 Hz and the real-time simulator."""
    geometry = K.PAPER_ROBOT.with_segments(n)
    sim = make_backend("sim", geometry, terrain="gravel")
    sim.connect()
    controller = Controller(geometry, sim)
    token = controller.acquire_lease("bench")
    controller.record_timing = True
    controller.start()
    time.sleep(0.3)
    state = sim.latest_state()
    q0 = np.zeros((n - 1, 2)) if state is None else np.asarray(state.joint_angles)
    controller.set_puppet_joints(q0, source="api", token=token)
    controller.set_mode("puppet", None, token)
    inputs: list[float] = []
    rng = random.Random(1)
    stop = threading.Event()

    def feeder() -> None:
        while not stop.is_set():
            stop.wait(rng.uniform(0.005, 0.03))
            q = q0 + rng.uniform(-0.05, 0.05)
            t = time.perf_counter()
            controller.set_puppet_joints(q, source="api", token=token)
            inputs.append(t)

    feed = threading.Thread(target=feeder, daemon=True)
    controller.tick_stats.clear()
    feed.start()
    time.sleep(seconds)
    stop.set()
    feed.join()
    controller.stop()
    sim.close()
    stats = np.array(controller.tick_stats)
    starts, intents, sents = stats[:, 0], stats[:, 1], stats[:, 2]
    period = 1 / 75
    jitter = np.abs(np.diff(starts) - period) * 1e3
    processing, total = [], []
    for t in inputs:
        k = int(np.searchsorted(intents, t))
        if k < len(intents):
            processing.append((sents[k] - intents[k]) * 1e3)
            total.append((sents[k] - t) * 1e3)
    return {
        "jitter_p50": pct(jitter, 50),
        "jitter_p99": pct(jitter, 99),
        "proc_p50": pct(processing, 50),
        "proc_p99": pct(processing, 99),
        "total_p50": pct(total, 50),
        "total_p99": pct(total, 99),
        "ticks": float(len(starts)),
        "overruns": float(controller.overruns),
    }


def main() -> None:
    print("ARCSnake control tick benchmark (figures only; budgets from DESIGN.md, never asserted)")
    for n in (4, 14):
        p50, p99 = bench_tick_cpu(n)
        budget = "budget < 1 ms" if n == 14 else "(budget applies to n = 14)"
        print(f"n = {n:2d}  tick CPU           p50 {p50:6.3f} ms   p99 {p99:6.3f} ms   {budget}")
    for n in (4, 14):
        r = bench_realtime(n)
        print(
            f"n = {n:2d}  75 Hz jitter        p50 {r['jitter_p50']:6.3f} ms   p99 {r['jitter_p99']:6.3f} ms   "
            f"budget p99 < 2 ms   ({int(r['ticks'])} ticks, {int(r['overruns'])} overruns)"
        )
        print(
            f"n = {n:2d}  input -> command    p50 {r['proc_p50']:6.3f} ms   p99 {r['proc_p99']:6.3f} ms   "
            "budget p99 < 2 ms   (from the tick picking the input up to bridge.send)"
        )
        print(
            f"n = {n:2d}  ... incl. wait      p50 {r['total_p50']:6.3f} ms   p99 {r['total_p99']:6.3f} ms   "
            "(adds the wait for the next 75 Hz tick, at most one 13.3 ms period)"
        )


if __name__ == "__main__":
    main()
