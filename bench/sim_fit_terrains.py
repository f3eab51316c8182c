"""Fit the Table III surfaces' terrain parameters of the simulator (run by hand; prints TOML-ready numbers).

Table III of the paper (Schreiber et al., "ARCSnake", Sec. IV-C): M-configuration speed at 30 % screw speed on five
surfaces for theta_m = 100/120/140/160 deg. For each surface we fit, by bounded least squares on the simulator's
own steady M-configuration speed (the same BodyModel the backend steps):

* ``rolling_radius_m`` (effective rolling radius of the bladed shell),
* ``fight_gain`` and ``fight_exponent`` (the traction curve against the neighbours' fight),
* ``rolling_resistance`` (sets the lever arm the inner core needs; only for the surfaces that collapse at 160 deg;
  tile and concrete keep an estimate of 0.05).

``axial_weight`` is fixed at 0.005: the screws slide nearly freely along their axes relative to how stiffly they
roll (the paper's M-configuration model); at 0.02 the 4-segment zig-zag turning in place already circles about a
point 1 cm off its centre.
The other parameters (nut efficiency of gravel and grass, friction coefficients) are estimates in terrains.toml.

Usage: ``python bench/sim_fit_terrains.py`` (fit; needs scipy, not a runtime dependency) or
``python bench/sim_fit_terrains.py --check`` (compare the shipped presets with Table III).
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

# bench/ holds a kinematics.py benchmark that would shadow the package when run as a script
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from scipy.optimize import least_squares

import kinematics as K
from kinematics.planar import m_config_joint_angles
from robot_bridge.sim.config import SimConfig
from robot_bridge.sim.model import BodyModel
from robot_bridge.sim.terrain import (
    TABLE_III_M_S,
    TABLE_III_SPEED_FRACTION,
    TABLE_III_THETA_M_DEG,
    get_terrain,
)

TABLE_III = TABLE_III_M_S
ANGLES_DEG = TABLE_III_THETA_M_DEG
SPEED_FRACTION = TABLE_III_SPEED_FRACTION
AXIAL_WEIGHT = 0.005  # fixed, see the module docstring
COLLAPSING = {"forest_floor", "grass", "gravel"}


def m_config_speed(model: BodyModel, theta_m_deg: float) -> float:
    """Steady planar speed of the body's centroid in the M-configuration with equal screw speeds, m/s."""
    g = model.geometry
    q = m_config_joint_angles(math.radians(theta_m_deg), g)
    model.reset(q)
    w = SPEED_FRACTION * g.max_screw_speed_rad_s * np.ones(g.segments)
    model.w = w.copy()
    model.step(1.0 / 75.0, q, np.zeros(g.joints, bool), w, np.zeros(g.joints, bool))
    vel = model.forces.velocities_b.mean(0)
    return float(np.hypot(vel[0], vel[1]))


def fit(name: str) -> tuple[dict[str, float], list[float]]:
    base = get_terrain(name)
    model = BodyModel(K.PAPER_ROBOT, SimConfig(), base)
    target = np.array(TABLE_III[name])
    collapse = name in COLLAPSING

    def terrain_for(x: np.ndarray):
        kw = {"rolling_radius_m": x[0], "fight_gain": x[1], "fight_exponent": x[2], "axial_weight": AXIAL_WEIGHT}
        if collapse:
            kw["rolling_resistance"] = x[3]
        return replace(base, **kw)

    def speeds(x: np.ndarray) -> np.ndarray:
        model.terrain = terrain_for(x)
        return np.array([m_config_speed(model, a) for a in ANGLES_DEG])

    lo = [0.05, 0.0, 0.5] + ([0.3] if collapse else [])
    hi = [0.15, 1.5, 6.0] + ([1.5] if collapse else [])
    best, cost = None, math.inf
    # multi-start: the traction curve makes the cost non-convex; the leverage ramp is piecewise linear, so its
    # parameter also starts from a grid that brackets the 160 deg cell.
    for p0 in (1.0, 2.0, 4.0):
        for crr0 in (0.75, 0.8, 0.85, 0.9) if collapse else (None,):
            x0 = [0.09, 0.3, p0] + ([crr0] if collapse else [])
            res = least_squares(lambda x: speeds(x) - target, x0, bounds=(lo, hi), diff_step=1e-3)
            worst = float(np.abs(res.fun).max())
            if worst < cost:
                best, cost = res.x, worst
    got = speeds(best)
    params = {"rolling_radius_m": best[0], "fight_gain": best[1], "fight_exponent": best[2]}
    if collapse:
        params["rolling_resistance"] = best[3]
    return params, list(got)


def check() -> None:
    """Print the Table III comparison with the shipped presets (no fitting)."""
    print(f"{'surface':<14}" + "".join(f"{a:>13.0f}" for a in ANGLES_DEG) + "   (sim/paper, m/s)")
    for name, row in TABLE_III.items():
        model = BodyModel(K.PAPER_ROBOT, SimConfig(), get_terrain(name))
        got = [m_config_speed(model, a) for a in ANGLES_DEG]
        print(f"{name:<14}" + "".join(f"  {s:5.3f}/{t:4.2f}" for s, t in zip(got, row, strict=True)))


def main() -> None:
    if "--check" in sys.argv:
        check()
        return
    print(f"{'surface':<14}" + "".join(f"{a:>13.0f}" for a in ANGLES_DEG))
    for name in TABLE_III:
        params, got = fit(name)
        cells = "".join(f"  {s:5.3f}/{t:4.2f}" for s, t in zip(got, TABLE_III[name], strict=True))
        print(f"{name:<14}{cells}")
        print("   " + ", ".join(f"{k} = {v:.4g}" for k, v in params.items()))


if __name__ == "__main__":
    main()
