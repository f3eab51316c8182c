"""Benchmark of the simulator: cost of one ``step`` and CPU share of the 75 Hz real-time runner.

Prints p50/p99 of ``SimBackend.step`` (stepped mode, a moving robot on gravel with two compliant joints) and the
process CPU time over wall time while the real-time runner runs for a few seconds, for n = 4, 14 and 64, with the
budgets beside (README / issue 3: one step for n = 14 under 0.5 ms; the runner for n = 14 under 10 % of one core).
Never asserts. Usage: ``python bench/sim.py [--seconds 3]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

# bench/ holds a kinematics.py benchmark that would shadow the package when run as a script
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import kinematics as K
from robot_bridge import RobotCommand, make_backend

STEP_BUDGET_MS = {14: 0.5}
RUNNER_BUDGET_PCT = {14: 10.0}


def command(n: int) -> RobotCommand:
    q = np.zeros((n - 1, 2))
    q[:, K.YAW] = 0.3
    q[0, K.PITCH] = 0.2  # lift the head a little: exercises the support search
    compliant = np.zeros(n - 1, dtype=bool)
    compliant[1::4] = True
    g = K.PAPER_ROBOT.with_segments(n)
    return RobotCommand(q, compliant, g.handedness * 0.5 * g.max_screw_speed_rad_s)


def bench_step(n: int, steps: int = 2000) -> tuple[float, float]:
    sim = make_backend("sim", K.PAPER_ROBOT.with_segments(n), realtime=False, terrain="gravel", seed=1)
    sim.send(command(n))
    for _ in range(100):
        sim.step()
    times = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter()
        sim.step()
        times[i] = time.perf_counter() - t0
    sim.close()
    return float(np.percentile(times, 50) * 1e3), float(np.percentile(times, 99) * 1e3)


def bench_runner(n: int, seconds: float) -> tuple[float, float]:
    sim = make_backend("sim", K.PAPER_ROBOT.with_segments(n), terrain="gravel", seed=1)
    count = [0]
    unsubscribe = sim.subscribe(lambda _s: count.__setitem__(0, count[0] + 1))
    sim.connect()
    sim.send(command(n))
    time.sleep(0.2)
    c0, w0, k0 = time.process_time(), time.monotonic(), count[0]
    time.sleep(seconds)
    c1, w1, k1 = time.process_time(), time.monotonic(), count[0]
    unsubscribe()
    sim.close()
    return 100.0 * (c1 - c0) / (w1 - w0), (k1 - k0) / (w1 - w0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="wall time of each runner measurement")
    args = parser.parse_args()
    head = ("n", "step p50 ms", "step p99 ms", "budget", "runner CPU %", "rate Hz", "budget")
    print("  ".join(f"{h:>{w}}" for h, w in zip(head, (3, 11, 11, 8, 12, 7, 7), strict=True)))
    for n in (4, 14, 64):
        p50, p99 = bench_step(n)
        cpu, rate = bench_runner(n, args.seconds)
        sb = f"<{STEP_BUDGET_MS[n]:.1f}" if n in STEP_BUDGET_MS else "-"
        rb = f"<{RUNNER_BUDGET_PCT[n]:.0f}%" if n in RUNNER_BUDGET_PCT else "-"
        print(f"{n:>3}  {p50:>11.3f}  {p99:>11.3f}  {sb:>8}  {cpu:>12.1f}  {rate:>7.1f}  {rb:>7}")


if __name__ == "__main__":
    main()
