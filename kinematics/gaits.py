"""Compound-serpenoid gaits for a pitch-yaw U-joint snake (the parameterisation of Tesch et al. 2009).

For joint ``k`` (``0`` = the head joint) at time ``t`` (seconds)::

    pitch_k(t) = beta_p + A_p sin(w_sp_p k + w_t_p t)
    yaw_k(t)   = beta_y + A_y sin(w_sp_y k + w_t_y t + delta)

with offsets ``beta``, amplitudes ``A`` (rad), spatial frequencies ``w_sp`` (rad per joint), temporal frequencies
``w_t`` (rad/s) and the phase offset ``delta`` (rad) between the waves. The output is a joint-angle array in the
conventions of :mod:`kinematics.conventions` (deflections, ``[pitch, yaw]``) and is always projected into the
robot's joint range.

Presets live in the package's ``data/gaits.toml`` (degrees and Hz there, radians and rad/s here).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

import numpy as np
import numpy.typing as npt

from .conventions import PITCH, YAW
from .geometry import SnakeGeometry
from .limits import robot_limit_set

ArrayLike = npt.ArrayLike


class GaitError(ValueError):
    """A gait preset is unknown or a gait description is invalid; the message names the preset and key."""


@dataclass(frozen=True)
class GaitParams:
    """Parameters of one compound-serpenoid gait. Angles in radians, frequencies in rad/s.

    Attributes:
        name: preset name (``""`` for a custom gait).
        pitch_offset: ``beta_p``, rad.
        pitch_amplitude: ``A_p``, rad.
        pitch_spatial: ``w_sp_p``, phase advance per joint, rad.
        pitch_temporal: ``w_t_p``, rad/s.
        yaw_offset: ``beta_y``, rad.
        yaw_amplitude: ``A_y``, rad.
        yaw_spatial: ``w_sp_y``, rad per joint.
        yaw_temporal: ``w_t_y``, rad/s.
        phase_offset: ``delta``, rad, added to the yaw wave.
        steering_offset: yaw offset added at ``steering = +1`` (rad; positive curls the body left).
        screw_speed_fraction: recommended screw command ``f`` in ``[-1, 1]`` for the tunneling pattern
            ``w_i = h_i f w_max`` (0 = screws off).
        description: one sentence for people.
    """

    name: str = ""
    pitch_offset: float = 0.0
    pitch_amplitude: float = 0.0
    pitch_spatial: float = 0.0
    pitch_temporal: float = 0.0
    yaw_offset: float = 0.0
    yaw_amplitude: float = 0.0
    yaw_spatial: float = 0.0
    yaw_temporal: float = 0.0
    phase_offset: float = 0.0
    steering_offset: float = 0.0
    screw_speed_fraction: float = 0.0
    description: str = ""

    def __post_init__(self) -> None:
        for key in _FIELDS_FROM_TOML.values():
            value = getattr(self, key[0])
            if not math.isfinite(value):
                raise GaitError(f"{self.name or 'gait'}.{key[0]}: expected a finite number, got {value!r}")
        if abs(self.screw_speed_fraction) > 1.0:
            raise GaitError(
                f"{self.name or 'gait'}.screw_speed_fraction: expected a number in [-1, 1], "
                f"got {self.screw_speed_fraction!r}"
            )


_TWO_PI = 2.0 * math.pi
# TOML key -> (field name, factor from file units to radians or rad/s)
_FIELDS_FROM_TOML: dict[str, tuple[str, float]] = {
    "pitch_offset_deg": ("pitch_offset", math.pi / 180.0),
    "pitch_amplitude_deg": ("pitch_amplitude", math.pi / 180.0),
    "pitch_spatial_deg": ("pitch_spatial", math.pi / 180.0),
    "pitch_temporal_hz": ("pitch_temporal", _TWO_PI),
    "yaw_offset_deg": ("yaw_offset", math.pi / 180.0),
    "yaw_amplitude_deg": ("yaw_amplitude", math.pi / 180.0),
    "yaw_spatial_deg": ("yaw_spatial", math.pi / 180.0),
    "yaw_temporal_hz": ("yaw_temporal", _TWO_PI),
    "phase_offset_deg": ("phase_offset", math.pi / 180.0),
    "steering_deg": ("steering_offset", math.pi / 180.0),
    "screw_speed_fraction": ("screw_speed_fraction", 1.0),
}


def gaits_from_toml(text: str, source: str = "gaits.toml") -> dict[str, GaitParams]:
    """Parse gait presets from TOML text: one table per preset, keys as in the packaged ``gaits.toml``.

    Args:
        text: the TOML document.
        source: a label for error messages.

    Returns:
        Presets by name, in file order.

    Raises:
        GaitError: invalid TOML, or a preset with an unknown or non-numeric key (the message names it).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise GaitError(f"{source}: not valid TOML ({exc})") from exc
    presets: dict[str, GaitParams] = {}
    for name, table in data.items():
        if not isinstance(table, dict):
            raise GaitError(f"{source}: {name}: expected a table of gait parameters, got {table!r}")
        kwargs: dict[str, Any] = {"name": name}
        for key, value in table.items():
            if key == "description":
                if not isinstance(value, str):
                    raise GaitError(f"{source}: {name}.description: expected a string, got {value!r}")
                kwargs["description"] = value
                continue
            if key not in _FIELDS_FROM_TOML:
                expected = sorted([*_FIELDS_FROM_TOML, "description"])
                raise GaitError(f"{source}: {name}.{key}: unknown key; expected one of {expected}")
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise GaitError(f"{source}: {name}.{key}: expected a number, got {value!r}")
            field_name, factor = _FIELDS_FROM_TOML[key]
            kwargs[field_name] = float(value) * factor
        try:
            presets[name] = GaitParams(**kwargs)
        except GaitError as exc:
            raise GaitError(f"{source}: {exc}") from exc
    return presets


@lru_cache(maxsize=1)
def _packaged_presets() -> dict[str, GaitParams]:
    text = resources.files("kinematics").joinpath("data/gaits.toml").read_text(encoding="utf-8")
    return gaits_from_toml(text, source="kinematics/data/gaits.toml")


def gait_preset_names() -> tuple[str, ...]:
    """Names of the packaged presets (sidewinding, lateral_undulation, rolling, turn_in_place)."""
    return tuple(_packaged_presets())


def gait_preset(name: str) -> GaitParams:
    """A packaged preset by name.

    Raises:
        GaitError: no preset has that name (the message lists the ones that exist).
    """
    presets = _packaged_presets()
    if name not in presets:
        raise GaitError(f"unknown gait preset {name!r}; available: {', '.join(presets)}")
    return presets[name]


def gait_joint_angles(
    params: GaitParams,
    t: ArrayLike,
    geometry: SnakeGeometry,
    *,
    speed: float = 1.0,
    steering: float = 0.0,
) -> np.ndarray:
    """Joint angles of a gait at time(s) ``t``, projected into the robot's joint range.

    Args:
        params: the gait.
        t: time(s) in seconds, scalar or array of shape ``(...)``.
        geometry: the robot (number of joints and joint range).
        speed: scales both temporal frequencies; negative runs the gait backwards. Any finite number.
        steering: in ``[-1, 1]``; adds ``steering * params.steering_offset`` to every yaw (positive = left).

    Returns:
        ``(..., n - 1, 2)`` ``[pitch, yaw]`` deflections in radians, inside ``geometry.robot_limits``.

    Raises:
        ValueError: ``speed`` or ``t`` is not finite, or ``steering`` is outside ``[-1, 1]``.
    """
    s, st = float(speed), float(steering)
    if not math.isfinite(s):
        raise ValueError(f"speed must be a finite number, got {speed!r}")
    if not (math.isfinite(st) and -1.0 <= st <= 1.0):
        raise ValueError(f"steering must be in [-1, 1], got {steering!r}")
    tt = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(tt)):
        raise ValueError("t must be finite (seconds)")
    k = np.arange(geometry.joints, dtype=float)
    tk = tt[..., None]  # (..., 1) against k (n - 1,)
    out = np.empty((*tt.shape, geometry.joints, 2))
    out[..., PITCH] = params.pitch_offset + params.pitch_amplitude * np.sin(
        params.pitch_spatial * k + s * params.pitch_temporal * tk
    )
    out[..., YAW] = (
        params.yaw_offset
        + st * params.steering_offset
        + params.yaw_amplitude * np.sin(params.yaw_spatial * k + s * params.yaw_temporal * tk + params.phase_offset)
    )
    return robot_limit_set(geometry).project(out)


def gait_screw_speeds(params: GaitParams, geometry: SnakeGeometry, *, speed: float = 1.0) -> np.ndarray:
    """Recommended screw speeds for a gait: the tunneling pattern ``h_i * f * w_max`` with ``f`` scaled by speed.

    Args:
        params: the gait (its ``screw_speed_fraction``).
        geometry: the robot (handedness, maximum screw speed).
        speed: the same signed speed factor as :func:`gait_joint_angles`; ``f * speed`` is clipped to ``[-1, 1]``.

    Returns:
        ``(n,)`` screw speeds in rad/s (zeros for the packaged presets).
    """
    f = float(np.clip(params.screw_speed_fraction * float(speed), -1.0, 1.0))
    return geometry.handedness * f * geometry.max_screw_speed_rad_s


__all__ = [
    "GaitError",
    "GaitParams",
    "gait_joint_angles",
    "gait_preset",
    "gait_preset_names",
    "gait_screw_speeds",
    "gaits_from_toml",
]
