"""Terrain presets: how a screw segment in contact pushes on, rolls over and is resisted by the ground.

Each segment in contact expresses two wishes in its own planar frame (axis ``a``, normal ``n`` = left) and resists
deviations from them (see :mod:`kinematics.resistive`):

* nut wish (screw-propellable media): ``a . v = eta * h * w * lead / (2 pi)``;
* wheel wish: ``n . v = -w * r_eff * chi * tau * lambda`` where ``chi`` is the surface's wheel share, ``tau`` the
  traction left after slip and ``lambda`` the leverage factor (see :mod:`robot_bridge.sim.model`);
* resistance weights ``w_a = c_a * N``, ``w_n = c_n * N`` for a normalised ground load ``N``.

The presets live in ``robot_bridge/sim/data/terrains.toml``; every number there says where it comes from.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from functools import cache
from importlib import resources
from typing import Any, Literal

TerrainKind = Literal["granular", "liquid", "rigid"]


class TerrainError(ValueError):
    """Unknown terrain name or a bad terrain table; the message names the key."""


@dataclass(frozen=True)
class Terrain:
    """One ground/medium preset. Dimensionless unless the name carries a unit.

    Attributes:
        name: preset name (``"gravel"``...).
        kind: ``"granular"`` and ``"liquid"`` are screw-propellable, ``"rigid"`` is not (wheel only).
        description: one line for people.
        nut_efficiency: ``eta``, fraction of the lead speed a gripping screw realises axially (0 on rigid ground).
        wheel_share: ``chi``, how much of the shell's rolling drive reaches the ground (0 in liquids, 1 on rigid).
        rolling_radius_m: ``r_eff``, effective rolling radius of the bladed shell, metres.
        axial_weight: ``c_a``, resistance to motion along the segment's axis.
        normal_weight: ``c_n``, resistance to motion along the segment's normal (sideways / rolling stiffness).
        base_slip: ``s0``, slip of a rolling shell even with no fighting neighbours.
        fight_gain: ``k`` of the traction curve ``tau = (1 - s0) * clip(1 - k f^p, 0, 1)``, ``f`` the fight between
            co-rolling neighbours (``1 - cos`` of the angle between their rolling drives).
        fight_exponent: ``p`` of that curve.
        rolling_resistance: ``c_rr``, rolling resistance per unit load; the lever arm needed to hold the inner core
            against the drive's reaction torque is ``c_rr * r_eff``.
        friction_coefficient: ``mu``, traction limit per unit load, for motor currents.
        source: where the numbers come from.
    """

    name: str
    kind: TerrainKind
    description: str
    nut_efficiency: float
    wheel_share: float
    rolling_radius_m: float
    axial_weight: float
    normal_weight: float
    base_slip: float
    fight_gain: float
    fight_exponent: float
    rolling_resistance: float
    friction_coefficient: float
    source: str

    @property
    def propellable(self) -> bool:
        """Whether a screw can push on it like a nut (granular media and liquids)."""
        return self.kind != "rigid"

    def validate(self) -> None:
        """Raise :class:`TerrainError` naming the first bad field."""
        if self.kind not in ("granular", "liquid", "rigid"):
            raise TerrainError(f"terrain.{self.name}.kind: expected granular, liquid or rigid, got {self.kind!r}")
        unit = ("nut_efficiency", "wheel_share", "base_slip")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "kind", "description", "source"):
                continue
            if not isinstance(value, float) or value < 0 or value != value:
                raise TerrainError(f"terrain.{self.name}.{f.name}: expected a non-negative number, got {value!r}")
            if f.name in unit and value > 1:
                raise TerrainError(f"terrain.{self.name}.{f.name}: expected a number in [0, 1], got {value!r}")
        if self.axial_weight + self.normal_weight <= 0:
            raise TerrainError(f"terrain.{self.name}: axial_weight and normal_weight cannot both be 0")


TABLE_III_M_S: dict[str, tuple[float, float, float, float]] = {
    "tile": (0.16, 0.22, 0.23, 0.24),
    "forest_floor": (0.13, 0.16, 0.19, 0.00),
    "concrete": (0.20, 0.22, 0.24, 0.25),
    "grass": (0.10, 0.15, 0.20, 0.03),
    "gravel": (0.17, 0.21, 0.23, 0.06),
}
"""The paper's Table III (Sec. IV-C): M-configuration speed in m/s at 30 % screw speed, per surface, at the
angles :data:`TABLE_III_THETA_M_DEG`. The rigid surfaces' presets are calibrated against it."""
TABLE_III_THETA_M_DEG: tuple[float, float, float, float] = (100.0, 120.0, 140.0, 160.0)
"""Columns of :data:`TABLE_III_M_S`: the M-configuration angle ``theta_m`` in degrees."""
TABLE_III_SPEED_FRACTION = 0.3
"""Table III's screw speed: 30 % of the maximum."""

_FLOATS = tuple(f.name for f in fields(Terrain) if f.name not in ("name", "kind", "description", "source"))


def terrain_from_dict(name: str, table: dict[str, Any]) -> Terrain:
    """Build one :class:`Terrain` from its TOML table."""
    if not isinstance(table, dict):
        raise TerrainError(f"terrain.{name}: expected a table")
    known = {f.name for f in fields(Terrain)} - {"name"}
    unknown = set(table) - known
    if unknown:
        raise TerrainError(f"terrain.{name}: unknown key(s) {sorted(unknown)}")
    missing = sorted(known - set(table))
    if missing:
        raise TerrainError(f"terrain.{name}: missing key(s) {missing}")
    kwargs: dict[str, Any] = {"name": name}
    for key, value in table.items():
        if key in _FLOATS:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TerrainError(f"terrain.{name}.{key}: expected a number, got {value!r}")
            kwargs[key] = float(value)
        else:
            if not isinstance(value, str):
                raise TerrainError(f"terrain.{name}.{key}: expected a string, got {value!r}")
            kwargs[key] = value
    terrain = Terrain(**kwargs)
    terrain.validate()
    return terrain


def terrains_from_toml(text: str) -> dict[str, Terrain]:
    """Parse a terrains file: one table per preset."""
    data = tomllib.loads(text)
    return {name: terrain_from_dict(name, table) for name, table in data.items()}


@cache
def builtin_terrains() -> dict[str, Terrain]:
    """The presets shipped in ``robot_bridge/sim/data/terrains.toml`` (parsed once)."""
    text = resources.files("robot_bridge.sim").joinpath("data/terrains.toml").read_text(encoding="utf-8")
    return terrains_from_toml(text)


def get_terrain(name: str) -> Terrain:
    """A built-in preset by name.

    Raises:
        TerrainError: unknown name; the message lists the presets.
    """
    presets = builtin_terrains()
    try:
        return presets[name]
    except KeyError:
        raise TerrainError(f"unknown terrain {name!r}; available: {', '.join(sorted(presets))}") from None


TERRAINS: tuple[str, ...] = tuple(sorted(builtin_terrains()))
"""Names of the built-in presets."""
