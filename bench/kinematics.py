"""Time per call of forward kinematics and predict_motion, with the budgets beside them. Never asserts.

Run: ``python bench/kinematics.py`` (``--repeats N`` to change the number of timed repeats).

Budgets (README): FK for n = 14 under 20 us per configuration in a batch of 1,000; predict_motion for n = 14
under 100 us per call.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and its name would shadow the kinematics package.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import numpy as np  # noqa: E402

import kinematics as K  # noqa: E402

SEGMENTS = (4, 14, 64)
BATCH = 1000
FK_BATCH_BUDGET_US = {14: 20.0}  # per configuration, in a batch
PREDICT_BUDGET_US = {14: 100.0}  # per call


def _time(fn: Callable[[], object], repeats: int, per: int = 1) -> tuple[float, float]:
    """p50 and p99 in microseconds per unit of work over ``repeats`` timed calls (after a warm-up)."""
    for _ in range(max(3, repeats // 20)):
        fn()
    samples = np.empty(repeats)
    for i in range(repeats):
        start = time.perf_counter()
        fn()
        samples[i] = time.perf_counter() - start
    samples *= 1e6 / per
    return float(np.percentile(samples, 50)), float(np.percentile(samples, 99))


def _row(label: str, p50: float, p99: float, budget: float | None) -> str:
    verdict = ""
    if budget is not None:
        verdict = f"budget {budget:7.1f} us  {'ok' if p50 <= budget else 'OVER BUDGET'}"
    return f"{label:<42} p50 {p50:9.2f} us  p99 {p99:9.2f} us  {verdict}"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    print(f"kinematics bench (numpy {np.__version__}); times per configuration or per call")
    for n in SEGMENTS:
        g = K.PAPER_ROBOT.with_segments(n)
        l = g.half_pitch_m
        one = rng.uniform(-1.2, 1.2, (n - 1, 2))
        batch = rng.uniform(-1.2, 1.2, (BATCH, n - 1, 2))
        p50, p99 = _time(lambda one=one, l=l: K.forward_kinematics(one, l), args.repeats)
        print(_row(f"FK n={n:<3} single", p50, p99, None))
        reps = max(20, args.repeats // 10)
        p50, p99 = _time(lambda batch=batch, l=l: K.forward_kinematics(batch, l), reps, per=BATCH)
        print(_row(f"FK n={n:<3} batch of {BATCH} (per config)", p50, p99, FK_BATCH_BUDGET_US.get(n)))
        q = K.tunneling_joint_angles(0.6 if n < 10 else 2.0, g)
        w = K.tunneling_screw_speeds(0.5, g)
        p50, p99 = _time(lambda g=g, q=q, w=w: K.predict_motion(g, q, w, "screw"), args.repeats)
        print(_row(f"predict_motion n={n:<3} screw", p50, p99, PREDICT_BUDGET_US.get(n)))
        qm = K.m_config_joint_angles(np.radians(140.0), g)
        wm = K.m_config_screw_ratios(0.5, np.radians(140.0), g) * g.max_screw_speed_rad_s
        p50, p99 = _time(lambda g=g, q=qm, w=wm: K.predict_motion(g, q, w, "wheel"), args.repeats)
        print(_row(f"predict_motion n={n:<3} wheel", p50, p99, PREDICT_BUDGET_US.get(n)))
        configs = batch[:100]
        p50, p99 = _time(
            lambda g=g, configs=configs, w=w: [K.predict_motion(g, c, w, "screw") for c in configs],
            max(10, args.repeats // 30),
            per=len(configs),
        )
        print(_row(f"predict_motion n={n:<3} random configs", p50, p99, PREDICT_BUDGET_US.get(n)))


if __name__ == "__main__":
    main()
