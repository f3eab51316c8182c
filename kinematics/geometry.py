"""Robot description: the geometry, screws and joint limits of an n-segment ARCSnake.

The built-in default is the paper's prototype (Schreiber et al., "ARCSnake", Table I and Sections II-III):

=========================  ==========  ===============================================================
field                      value       where it comes from
=========================  ==========  ===============================================================
segments                   4           four screw bodies, three U-joints
half_pitch_m (l)           0.182       one body (19.6 cm) + one U-joint (16.8 cm) = 2 l = 36.4 cm
screw_radius_m             0.064       128 mm screw shell diameter
blade_tip_radius_m         0.075       15 cm across the blades
screw_pitch_angle_deg      22          thread pitch angle, two-start
screw_lead_m               0.1625      estimate: 2 pi r tan(22 deg) at the shell radius (helix angle from the
                                       cross-section plane); the paper gives no lead
lead_speed_m_s             0.23        the paper's screw lead speed at full speed
body_length_m              0.196       Table I
ujoint_length_m            0.168       Table I
mass_kg                    6.1         Table I (whole robot)
robot joint range          +-90 deg    "just over 180 deg of range in both pitch and yaw" (hemisphere)
doll joint range           +-75 deg    "slightly more restricted" convex subset; 75 deg is our default
=========================  ==========  ===============================================================

The maximum screw speed follows from the lead and the lead speed: ``w_max = 2 pi * 0.23 / lead``.

A robot description file is TOML; :func:`load_geometry` reads one and :func:`save_geometry` writes one.
Every bad key gets a :class:`GeometryError` that names the key and says what was expected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .tomlfile import read_toml_file

LimitShape = Literal["box", "ellipse"]


class GeometryError(ValueError):
    """A robot description (file or arguments) is invalid; the message names the key."""


@dataclass(frozen=True)
class JointRange:
    """A convex set of allowed ``(pitch, yaw)`` deflections for one U-joint, in radians.

    ``shape="box"`` is the rectangle ``pitch_min..pitch_max`` x ``yaw_min..yaw_max``; ``shape="ellipse"`` is the
    ellipse inscribed in that rectangle. The robot's hemisphere is the box of +-90 deg (``cos p cos y >= 0``).
    """

    pitch_min_rad: float
    pitch_max_rad: float
    yaw_min_rad: float
    yaw_max_rad: float
    shape: LimitShape = "box"

    @classmethod
    def symmetric_deg(cls, pitch_deg: float, yaw_deg: float, shape: LimitShape = "box") -> JointRange:
        """A range symmetric about straight, given half-widths in degrees."""
        p, y = math.radians(pitch_deg), math.radians(yaw_deg)
        return cls(-p, p, -y, y, shape)

    def validate(self, key: str) -> None:
        """Raise :class:`GeometryError` naming ``key`` if the range is empty, non-finite or beyond 90 deg."""
        vals = (self.pitch_min_rad, self.pitch_max_rad, self.yaw_min_rad, self.yaw_max_rad)
        if not all(math.isfinite(v) for v in vals):
            raise GeometryError(f"{key}: limits must be finite numbers, got {vals}")
        if not (self.pitch_min_rad < self.pitch_max_rad and self.yaw_min_rad < self.yaw_max_rad):
            raise GeometryError(f"{key}: each minimum must be below its maximum, got {vals}")
        if max(abs(v) for v in vals) > math.pi / 2 + 1e-9:
            raise GeometryError(f"{key}: a U-joint cannot deflect beyond 90 deg (the hemisphere), got {vals}")
        if self.shape not in ("box", "ellipse"):
            raise GeometryError(f"{key}.shape: expected 'box' or 'ellipse', got {self.shape!r}")

    def contains_range(self, other: JointRange) -> bool:
        """Whether ``other`` lies inside this range (used to check the doll's range against the robot's)."""
        if self.shape == "box":
            return (
                other.pitch_min_rad >= self.pitch_min_rad - 1e-12
                and other.pitch_max_rad <= self.pitch_max_rad + 1e-12
                and other.yaw_min_rad >= self.yaw_min_rad - 1e-12
                and other.yaw_max_rad <= self.yaw_max_rad + 1e-12
            )
        # An ellipse contains a box or ellipse iff it contains the box's corners (a superset test for an ellipse).
        cp, cy = (self.pitch_min_rad + self.pitch_max_rad) / 2, (self.yaw_min_rad + self.yaw_max_rad) / 2
        ap, ay = (self.pitch_max_rad - self.pitch_min_rad) / 2, (self.yaw_max_rad - self.yaw_min_rad) / 2
        corners = [
            (p, y) for p in (other.pitch_min_rad, other.pitch_max_rad) for y in (other.yaw_min_rad, other.yaw_max_rad)
        ]
        return all(((p - cp) / ap) ** 2 + ((y - cy) / ay) ** 2 <= 1 + 1e-9 for p, y in corners)


def _alternating(n: int) -> tuple[int, ...]:
    return tuple(1 if i % 2 == 0 else -1 for i in range(n))


@dataclass(frozen=True)
class SnakeGeometry:
    """Everything about the robot's body that kinematics needs. Lengths in metres, angles in radians.

    Attributes:
        segments: number of screw bodies ``n >= 2``; there are ``n - 1`` U-joints.
        half_pitch_m: ``l``, from the centre of a body to its neighbouring joint centre.
        screw_radius_m: radius of the screw shell (the paper's ``r_s``).
        blade_tip_radius_m: radius over the blade tips.
        screw_lead_m: axial advance per screw revolution when the thread grips like a nut.
        screw_pitch_angle_rad: thread helix angle (22 deg on the prototype); used for drawing the blades.
        screw_starts: number of thread starts (2 on the prototype).
        screw_handedness: per segment ``+1`` (right-handed thread) or ``-1``; alternating on the prototype.
        max_screw_speed_rad_s: shell speed at full command.
        body_length_m: length of one screw body (for drawing and contact).
        ujoint_length_m: length of one U-joint (for drawing).
        mass_kg: mass of the whole robot.
        robot_limits: the robot's joint range (the same for every joint).
        doll_limits: the Voodoo Doll's range, a convex subset of ``robot_limits``.
        name: a label for people.
    """

    segments: int = 4
    half_pitch_m: float = 0.182
    screw_radius_m: float = 0.064
    blade_tip_radius_m: float = 0.075
    screw_lead_m: float = 2 * math.pi * 0.064 * math.tan(math.radians(22.0))
    screw_pitch_angle_rad: float = math.radians(22.0)
    screw_starts: int = 2
    screw_handedness: tuple[int, ...] = field(default_factory=lambda: _alternating(4))
    max_screw_speed_rad_s: float = 2 * math.pi * 0.23 / (2 * math.pi * 0.064 * math.tan(math.radians(22.0)))
    body_length_m: float = 0.196
    ujoint_length_m: float = 0.168
    mass_kg: float = 6.1
    robot_limits: JointRange = field(default_factory=lambda: JointRange.symmetric_deg(90.0, 90.0, "box"))
    doll_limits: JointRange = field(default_factory=lambda: JointRange.symmetric_deg(75.0, 75.0, "ellipse"))
    name: str = "ARCSnake (paper prototype)"

    def __post_init__(self) -> None:
        self.validate()

    # ----------------------------------------------------------------------------------------- derived values
    @property
    def joints(self) -> int:
        """Number of U-joints, ``n - 1``."""
        return self.segments - 1

    @property
    def total_length_m(self) -> float:
        """Length of the straight robot, ``n`` bodies plus ``n - 1`` U-joints (1.288 m on the prototype)."""
        return self.segments * self.body_length_m + self.joints * self.ujoint_length_m

    @property
    def lead_speed_m_s(self) -> float:
        """Axial speed of a gripping screw at full command, ``w_max * lead / (2 pi)``."""
        return self.max_screw_speed_rad_s * self.screw_lead_m / (2 * math.pi)

    @property
    def handedness(self) -> np.ndarray:
        """``(n,)`` float array of ``+1 / -1`` thread handedness."""
        return np.asarray(self.screw_handedness, dtype=float)

    def with_segments(self, segments: int) -> SnakeGeometry:
        """The same robot with another segment count (handedness keeps alternating, head right-handed)."""
        return replace(self, segments=segments, screw_handedness=_alternating(segments))

    # ----------------------------------------------------------------------------------------- checks
    def validate(self) -> None:
        """Raise :class:`GeometryError` naming the first bad field."""
        if not isinstance(self.segments, int) or isinstance(self.segments, bool) or self.segments < 2:
            raise GeometryError(f"robot.segments: expected a whole number >= 2, got {self.segments!r}")
        positive = {
            "half_pitch_m": self.half_pitch_m,
            "screw_radius_m": self.screw_radius_m,
            "blade_tip_radius_m": self.blade_tip_radius_m,
            "screw_lead_m": self.screw_lead_m,
            "max_screw_speed_rad_s": self.max_screw_speed_rad_s,
            "body_length_m": self.body_length_m,
            "ujoint_length_m": self.ujoint_length_m,
            "mass_kg": self.mass_kg,
        }
        for key, value in positive.items():
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise GeometryError(f"robot.{key}: expected a positive number, got {value!r}")
        if self.blade_tip_radius_m < self.screw_radius_m:
            raise GeometryError(
                f"robot.blade_tip_radius_m: must be at least screw_radius_m ({self.screw_radius_m}), "
                f"got {self.blade_tip_radius_m}"
            )
        if not 0 < self.screw_pitch_angle_rad < math.pi / 2:
            raise GeometryError(
                f"robot.screw_pitch_angle_deg: expected 0..90, got {math.degrees(self.screw_pitch_angle_rad)}"
            )
        if not isinstance(self.screw_starts, int) or self.screw_starts < 1:
            raise GeometryError(f"robot.screw_starts: expected a whole number >= 1, got {self.screw_starts!r}")
        if len(self.screw_handedness) != self.segments or any(h not in (1, -1) for h in self.screw_handedness):
            raise GeometryError(
                f"robot.screw_handedness: expected {self.segments} values of 1 or -1 (one per segment), "
                f"got {list(self.screw_handedness)!r}"
            )
        self.robot_limits.validate("limits.robot")
        self.doll_limits.validate("limits.doll")
        if not self.robot_limits.contains_range(self.doll_limits):
            raise GeometryError("limits.doll: the doll's range must lie inside the robot's range (limits.robot)")


# --------------------------------------------------------------------------------------------- TOML files
_ROBOT_KEYS = {
    # TOML key: (field name, converter from file units)
    "segments": ("segments", None),
    "half_pitch_m": ("half_pitch_m", None),
    "screw_radius_m": ("screw_radius_m", None),
    "blade_tip_radius_m": ("blade_tip_radius_m", None),
    "screw_lead_m": ("screw_lead_m", None),
    "screw_pitch_angle_deg": ("screw_pitch_angle_rad", math.radians),
    "screw_starts": ("screw_starts", None),
    "screw_handedness": ("screw_handedness", None),
    "max_screw_speed_rad_s": ("max_screw_speed_rad_s", None),
    "body_length_m": ("body_length_m", None),
    "ujoint_length_m": ("ujoint_length_m", None),
    "mass_kg": ("mass_kg", None),
    "name": ("name", None),
}
_LIMIT_KEYS = ("pitch_min_deg", "pitch_max_deg", "yaw_min_deg", "yaw_max_deg", "shape")


def _number(key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise GeometryError(f"{key}: expected a number, got {value!r}")
    return float(value)


def _range_from_table(key: str, table: Any) -> JointRange:
    if not isinstance(table, dict):
        raise GeometryError(f"{key}: expected a table with {', '.join(_LIMIT_KEYS)}")
    unknown = set(table) - set(_LIMIT_KEYS)
    if unknown:
        raise GeometryError(f"{key}: unknown key(s) {sorted(unknown)}; expected {list(_LIMIT_KEYS)}")
    missing = [k for k in _LIMIT_KEYS[:4] if k not in table]
    if missing:
        raise GeometryError(f"{key}: missing key(s) {missing}")
    shape = table.get("shape", "box")
    rng = JointRange(
        math.radians(_number(f"{key}.pitch_min_deg", table["pitch_min_deg"])),
        math.radians(_number(f"{key}.pitch_max_deg", table["pitch_max_deg"])),
        math.radians(_number(f"{key}.yaw_min_deg", table["yaw_min_deg"])),
        math.radians(_number(f"{key}.yaw_max_deg", table["yaw_max_deg"])),
        shape,
    )
    rng.validate(key)
    return rng


def geometry_from_dict(data: dict[str, Any]) -> SnakeGeometry:
    """Build a geometry from a parsed robot description (``[robot]`` and ``[limits.robot]``/``[limits.doll]``).

    Keys that are absent take the paper's values; ``screw_handedness`` may be a list or ``"alternating"``.

    Raises:
        GeometryError: naming the first unknown or invalid key.
    """
    unknown_top = set(data) - {"robot", "limits"}
    if unknown_top:
        raise GeometryError(
            f"unknown table(s) {sorted(unknown_top)}; expected [robot] and [limits.robot]/[limits.doll]"
        )
    robot = data.get("robot", {})
    if not isinstance(robot, dict):
        raise GeometryError("robot: expected a table")
    kwargs: dict[str, Any] = {}
    for key, value in robot.items():
        if key not in _ROBOT_KEYS:
            raise GeometryError(f"robot.{key}: unknown key; expected one of {sorted(_ROBOT_KEYS)}")
        name, convert = _ROBOT_KEYS[key]
        if key == "segments":
            if isinstance(value, bool) or not isinstance(value, int):
                raise GeometryError(f"robot.segments: expected a whole number >= 2, got {value!r}")
            kwargs[name] = value
        elif key == "screw_starts":
            if isinstance(value, bool) or not isinstance(value, int):
                raise GeometryError(f"robot.screw_starts: expected a whole number >= 1, got {value!r}")
            kwargs[name] = value
        elif key == "name":
            if not isinstance(value, str):
                raise GeometryError(f"robot.name: expected a string, got {value!r}")
            kwargs[name] = value
        elif key == "screw_handedness":
            kwargs[name] = value  # resolved below, once the segment count is known
        else:
            number = _number(f"robot.{key}", value)
            kwargs[name] = convert(number) if convert else number
    segments = kwargs.get("segments", 4)
    handed = kwargs.get("screw_handedness", "alternating")
    if handed == "alternating":
        kwargs["screw_handedness"] = _alternating(segments) if isinstance(segments, int) else ()
    elif isinstance(handed, list) and all(isinstance(h, int) and not isinstance(h, bool) for h in handed):
        kwargs["screw_handedness"] = tuple(handed)
    else:
        raise GeometryError(f"robot.screw_handedness: expected 'alternating' or a list of 1/-1, got {handed!r}")
    if "screw_lead_m" in kwargs and "max_screw_speed_rad_s" not in kwargs:
        # Keep the paper's lead speed when only the lead changes.
        kwargs["max_screw_speed_rad_s"] = 2 * math.pi * 0.23 / kwargs["screw_lead_m"]
    limits = data.get("limits", {})
    if not isinstance(limits, dict):
        raise GeometryError("limits: expected a table with [limits.robot] and/or [limits.doll]")
    unknown_limits = set(limits) - {"robot", "doll"}
    if unknown_limits:
        raise GeometryError(f"limits: unknown table(s) {sorted(unknown_limits)}; expected robot and doll")
    if "robot" in limits:
        kwargs["robot_limits"] = _range_from_table("limits.robot", limits["robot"])
    if "doll" in limits:
        kwargs["doll_limits"] = _range_from_table("limits.doll", limits["doll"])
    return SnakeGeometry(**kwargs)


def geometry_to_dict(geometry: SnakeGeometry) -> dict[str, Any]:
    """The TOML-ready form of a geometry (degrees where a key says ``_deg``)."""
    robot: dict[str, Any] = {}
    for key, (name, convert) in _ROBOT_KEYS.items():
        value = getattr(geometry, name)
        if convert is math.radians:
            value = math.degrees(value)
        if name == "screw_handedness":
            value = list(value)
        robot[key] = value

    def limit_table(rng: JointRange) -> dict[str, Any]:
        return {
            "pitch_min_deg": math.degrees(rng.pitch_min_rad),
            "pitch_max_deg": math.degrees(rng.pitch_max_rad),
            "yaw_min_deg": math.degrees(rng.yaw_min_rad),
            "yaw_max_deg": math.degrees(rng.yaw_max_rad),
            "shape": rng.shape,
        }

    return {
        "robot": robot,
        "limits": {"robot": limit_table(geometry.robot_limits), "doll": limit_table(geometry.doll_limits)},
    }


def load_geometry(path: str | Path) -> SnakeGeometry:
    """Read a robot description TOML file.

    Raises:
        GeometryError: the file is missing, not TOML, or has a bad key (the message names the file and key).
    """
    path = Path(path)
    data = read_toml_file(path, "the robot description", GeometryError)
    try:
        return geometry_from_dict(data)
    except GeometryError as exc:
        raise GeometryError(f"{path}: {exc}") from exc


def save_geometry(geometry: SnakeGeometry, path: str | Path) -> None:
    """Write a robot description TOML file that :func:`load_geometry` reads back to an equal geometry."""
    import tomli_w

    Path(path).write_text(tomli_w.dumps(geometry_to_dict(geometry)), encoding="utf-8")


PAPER_ROBOT = SnakeGeometry()
"""The paper's four-segment prototype."""

__all__ = [
    "PAPER_ROBOT",
    "GeometryError",
    "JointRange",
    "SnakeGeometry",
    "geometry_from_dict",
    "geometry_to_dict",
    "load_geometry",
    "save_geometry",
]
