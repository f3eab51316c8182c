"""Calibration of a Voodoo Doll: zero offsets, signs and joint ranges, saved to a doll file.

:func:`calibrate` is a loop function: it takes the opened doll (only its raw readings are used), a ``prompt``
function (shows a line to the user and returns what they typed), a ``clock`` and a ``sleep``, so tests drive it
with scripted prompts and an emulated bus. The steps:

1. *Hold the doll straight and confirm*: a few samples per sensor; their circular mean is the zero offset (counts).
   The doll must be still (spread below ``still_deg``) and every sensor healthy.
2. *Signs*, per joint: "raise the head-side segment" (positive pitch), then "turn it left" (positive yaw). The
   sensor must move by at least ``sign_threshold_deg``; its direction gives the sign, and the other axis of the
   joint must move less (otherwise the pitch and yaw sensors are probably swapped).
3. *Sweep*, per joint: for ``sweep_s`` seconds the user moves the joint to its stops; the minimum and maximum
   deflection of each axis are recorded (degrees). The range must contain straight and stay within +-90 deg.
4. The result is validated and written as a TOML doll file.

Typing ``q`` at any prompt aborts (:class:`CalibrationAborted`); nothing is written.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from .as5048b import COUNTS_PER_TURN, RAD_PER_COUNT, AS5048BReading
from .doll import AXES, Doll, DollConfig, DollError, replace_sensor, save_doll_config, wrap_counts

Prompt = Callable[[str], str]
DEG_PER_COUNT = math.degrees(RAD_PER_COUNT)


class CalibrationError(DollError):
    """Calibration cannot go on; the message says what went wrong and what to do."""


class CalibrationAborted(CalibrationError):
    """The user typed ``q``."""


def _ask(prompt: Prompt, text: str) -> str:
    answer = prompt(text)
    if (answer or "").strip().lower() in ("q", "quit", "abort"):
        raise CalibrationAborted("calibration aborted by the user; nothing was written")
    return answer or ""


def circular_mean_counts(counts: list[int]) -> int:
    """Mean of angles given in counts, on the circle (so 16383 and 1 average to 0)."""
    if not counts:
        raise ValueError("circular mean of no samples")
    s = sum(math.sin(c * RAD_PER_COUNT) for c in counts)
    c = sum(math.cos(c * RAD_PER_COUNT) for c in counts)
    return round(math.atan2(s, c) / RAD_PER_COUNT) % COUNTS_PER_TURN


def _samples(doll: Doll, n: int, sleep: Callable[[float], None], period_s: float) -> list[list[AS5048BReading]]:
    out = []
    for i in range(n):
        out.append(doll.read_raw())
        if i + 1 < n:
            sleep(period_s)
    return out


def _labels(cfg: DollConfig) -> list[str]:
    return [label for label, _ in cfg.sensor_list()]


def _held_deflections(
    doll: Doll, cfg: DollConfig, n: int, sleep: Callable[[float], None], period_s: float
) -> list[float]:
    """Mean deflection per sensor (degrees, sign +1, about the zero) over ``n`` samples; faults raise."""
    samples = _samples(doll, n, sleep, period_s)
    labels = _labels(cfg)
    out = []
    for i, (_label, s) in enumerate(cfg.sensor_list()):
        readings = [row[i] for row in samples]
        bad = [r.fault for r in readings if not r.ok]
        if bad:
            raise CalibrationError(f"{labels[i]}: {bad[0]}; fix the sensor and start again")
        mean = circular_mean_counts([r.raw for r in readings])
        out.append(wrap_counts(mean - s.zero_counts) * DEG_PER_COUNT)
    return out


def calibrate(
    doll: Doll,
    prompt: Prompt,
    clock: Callable[[], float] = time.monotonic,
    *,
    sleep: Callable[[float], None] = time.sleep,
    out_path: str | Path | None = None,
    sweep_s: float = 10.0,
    sample_period_s: float = 0.01,
    zero_samples: int = 20,
    still_deg: float = 1.0,
    sign_threshold_deg: float = 10.0,
    min_sweep_deg: float = 5.0,
    attempts: int = 3,
    alpha: float | None = None,
) -> DollConfig:
    """Run the calibration procedure (see the module docstring) and return the new doll description.

    Args:
        doll: the opened doll (its sensor map is kept; its old zeros, signs and ranges are ignored).
        prompt: shows one instruction and returns the user's answer (Enter = ``""``; ``q`` aborts).
        clock: monotonic seconds, for the sweep duration.
        sleep: waits between samples, seconds.
        out_path: where to write the doll file (``None``: not written).
        sweep_s: seconds of sweeping per joint.
        sample_period_s: seconds between samples.
        zero_samples: samples averaged for the zero.
        still_deg: largest spread (degrees) allowed while holding straight.
        sign_threshold_deg: a sign move must reach this deflection (degrees).
        min_sweep_deg: the sweep must reach at least this far (degrees) on both sides of straight.
        attempts: tries per sign move before giving up.
        alpha: smoothing written to the file (``None`` keeps the doll's).

    Raises:
        CalibrationError: a sensor faults, the doll was not still, a move was too small or the sensors look
            swapped, a sweep was too short; the message says which joint and what to do.
        CalibrationAborted: the user typed ``q``.
    """
    cfg = doll.config
    labels = _labels(cfg)
    n_sensors = len(labels)

    # 1. zero
    _ask(prompt, "Hold the doll straight (every joint at 0, head and tail in line) and press Enter.")
    samples = _samples(doll, zero_samples, sleep, sample_period_s)
    zeros: list[int] = []
    for i in range(n_sensors):
        readings = [row[i] for row in samples]
        bad = [r.fault for r in readings if not r.ok]
        if bad:
            raise CalibrationError(f"{labels[i]}: {bad[0]}; fix the sensor and start again")
        zero = circular_mean_counts([r.raw for r in readings])
        spread = max(abs(wrap_counts(r.raw - zero)) for r in readings) * DEG_PER_COUNT
        if spread > still_deg:
            raise CalibrationError(
                f"{labels[i]}: moved {spread:.1f} deg while it should be held straight and still "
                f"(allowed {still_deg} deg); start again"
            )
        zeros.append(zero)
    for i, zero in enumerate(zeros):
        k, axis = divmod(i, 2)
        cfg = replace_sensor(cfg, k, axis, zero_counts=zero, sign=1)

    # 2. signs
    moves = ("raise the head-side segment (positive pitch)", "turn the head-side segment left (positive yaw)")
    for k in range(cfg.joints):
        for axis in (0, 1):
            i = 2 * k + axis
            for attempt in range(1, attempts + 1):
                _ask(prompt, f"Joint {k}: {moves[axis]} about 30 deg and hold it, then press Enter.")
                held = _held_deflections(doll, cfg, 5, sleep, sample_period_s)
                moved, other = held[i], held[2 * k + (1 - axis)]
                if abs(other) >= sign_threshold_deg and abs(other) > abs(moved):
                    raise CalibrationError(
                        f"joint {k}: asked for {AXES[axis]} but the {AXES[1 - axis]} sensor moved more "
                        f"({other:.1f} vs {moved:.1f} deg): pitch and yaw sensors look swapped in the map"
                    )
                if abs(moved) >= sign_threshold_deg:
                    cfg = replace_sensor(cfg, k, axis, sign=1 if moved > 0 else -1)
                    break
                if attempt == attempts:
                    raise CalibrationError(
                        f"joint {k} {AXES[axis]}: moved only {moved:.1f} deg (need {sign_threshold_deg} deg) in "
                        f"{attempts} tries; is the magnet on the right axis?"
                    )
            _ask(prompt, f"Joint {k}: back to straight, then press Enter.")

    # 3. sweeps
    for k in range(cfg.joints):
        _ask(prompt, f"Joint {k}: press Enter, then sweep it to its stops in every direction for {sweep_s:g} s.")
        lo = [math.inf, math.inf]
        hi = [-math.inf, -math.inf]
        good = 0
        t0 = clock()
        while clock() - t0 < sweep_s:
            readings = doll.read_raw()
            for axis in (0, 1):
                r = readings[2 * k + axis]
                s = cfg.sensors[k][axis]
                if not r.ok:
                    continue
                d = s.sign * wrap_counts(r.raw - s.zero_counts) * DEG_PER_COUNT
                lo[axis], hi[axis] = min(lo[axis], d), max(hi[axis], d)
                good += 1
            sleep(sample_period_s)
        if good == 0:
            raise CalibrationError(f"joint {k}: no good reading during the sweep; check its sensors")
        for axis in (0, 1):
            if not (lo[axis] <= -min_sweep_deg and hi[axis] >= min_sweep_deg):
                raise CalibrationError(
                    f"joint {k} {AXES[axis]}: the sweep reached only {lo[axis]:.1f}..{hi[axis]:.1f} deg; sweep to "
                    f"both stops (at least +-{min_sweep_deg} deg)"
                )
            if lo[axis] < -90.0 or hi[axis] > 90.0:
                raise CalibrationError(
                    f"joint {k} {AXES[axis]}: the sweep reached {lo[axis]:.1f}..{hi[axis]:.1f} deg, beyond the "
                    "+-90 deg a U-joint can do; a magnet is loose or the zero is wrong"
                )
            cfg = replace_sensor(cfg, k, axis, min_deg=round(lo[axis], 2), max_deg=round(hi[axis], 2))
        _ask(prompt, f"Joint {k}: done ({_summary(cfg, k)}). Press Enter.")

    if alpha is not None:
        cfg = replace(cfg, alpha=float(alpha))
    cfg.validate()
    if out_path is not None:
        save_doll_config(cfg, out_path)
    return cfg


def _summary(cfg: DollConfig, k: int) -> str:
    p, y = cfg.sensors[k]
    return f"pitch {p.min_deg:.1f}..{p.max_deg:.1f} deg, yaw {y.min_deg:.1f}..{y.max_deg:.1f} deg"


__all__ = ["CalibrationAborted", "CalibrationError", "Prompt", "calibrate", "circular_mean_counts"]
