"""Circle fit of the recent head trajectory (simulation): the turning radius the robot actually drove.

:func:`fit_circle` is the algebraic least-squares fit (Kasa), computed about the points' mean for numerical
stability, and :class:`TrajectoryFitter` keeps a decimated window of recent head positions and refits it at a
modest rate so that the per-tick cost stays tiny.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CircleFit:
    """A fitted circle: centre ``(x, y)`` and radius in metres, and the RMS radial residual in metres."""

    center: tuple[float, float]
    radius_m: float
    rms_m: float


def fit_circle(
    points: np.ndarray, *, max_radius_m: float = 50.0, min_span_m: float = 0.02, max_rms_fraction: float = 0.1
) -> CircleFit | None:
    """Least-squares circle through ``(k, 2)`` planar points, metres.

    Solves ``x^2 + y^2 + D x + E y + F = 0`` (Kasa) about the mean of the points.

    Returns:
        The fit, or ``None`` with fewer than 3 points, points spanning less than ``min_span_m`` (the robot stands
        still), a radius beyond ``max_radius_m`` (a straight path) or an RMS residual above ``max_rms_fraction``
        of the radius (not a circle).
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[0] < 3 or p.shape[1] < 2 or not np.isfinite(p).all():
        return None
    p = p[:, :2]
    mean = p.mean(axis=0)
    q = p - mean
    if float(np.ptp(q, axis=0).max()) < min_span_m:
        return None
    a = np.column_stack([q, np.ones(len(q))])
    b = -(q**2).sum(axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    d, e, f = sol
    cx, cy = -d / 2.0, -e / 2.0
    r2 = cx * cx + cy * cy - f
    if not (math.isfinite(r2) and r2 > 0):
        return None
    r = math.sqrt(r2)
    if r > max_radius_m:
        return None
    rms = float(np.sqrt(np.mean((np.hypot(q[:, 0] - cx, q[:, 1] - cy) - r) ** 2)))
    if rms > max_rms_fraction * r:
        return None  # the points are not on a circle (a line, a stop-and-go zig-zag)
    return CircleFit((float(cx + mean[0]), float(cy + mean[1])), r, rms)


class TrajectoryFitter:
    """Keeps recent head positions and the circle fitted to them.

    Args:
        window_s: how much trajectory to fit, seconds.
        sample_period_s: one point is kept per this much time (decimation), seconds.
        refit_period_s: the fit is recomputed at most this often, seconds.
    """

    def __init__(self, window_s: float = 8.0, sample_period_s: float = 0.05, refit_period_s: float = 0.2) -> None:
        self.window_s = window_s
        self.sample_period_s = sample_period_s
        self.refit_period_s = refit_period_s
        self._points: deque[tuple[float, float, float]] = deque()
        self._last_sample = -math.inf
        self._last_fit = -math.inf
        self._fit: CircleFit | None = None

    def clear(self) -> None:
        """Forget the trajectory (after a simulator reset or a teleport)."""
        self._points.clear()
        self._last_sample = self._last_fit = -math.inf
        self._fit = None

    def add(self, t: float, x: float, y: float) -> None:
        """Record the head's world position ``(x, y)`` metres at time ``t`` seconds (decimated)."""
        if t - self._last_sample < self.sample_period_s:
            return
        self._last_sample = t
        self._points.append((t, x, y))
        while self._points and t - self._points[0][0] > self.window_s:
            self._points.popleft()

    def fit(self, t: float) -> CircleFit | None:
        """The circle fitted to the window, refreshed at most every ``refit_period_s``."""
        if t - self._last_fit >= self.refit_period_s:
            self._last_fit = t
            pts = np.array([(x, y) for _, x, y in self._points]) if len(self._points) >= 3 else np.zeros((0, 2))
            self._fit = fit_circle(pts)
        return self._fit
