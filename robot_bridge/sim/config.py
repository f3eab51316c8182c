"""Typed configuration of the simulator, loadable from a TOML table (``[sim]`` with sub-tables).

Every field says its unit and why it has the value it has. Numbers from the paper cite it (Schreiber et al.,
"ARCSnake", Table I, Sec. II-A/B, Sec. IV-A); the rest are documented estimates.

Example TOML::

    [sim]
    rate_hz = 75.0
    seed = 7
    terrain = "gravel"
    [sim.link]
    loss_probability = 0.01
    [[sim.faults]]
    kind = "joint_stuck"
    index = 1
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Literal

from kinematics.tomlfile import read_toml_file

FaultKind = Literal["joint_stuck", "encoder_dropout", "segment_offline"]
FAULT_KINDS: tuple[str, ...] = ("joint_stuck", "encoder_dropout", "segment_offline")


class SimConfigError(ValueError):
    """A simulator configuration key is invalid; the message names the key."""


@dataclass(frozen=True)
class JointConfig:
    """U-joint actuator model (one per axis, pitch and yaw alike).

    The paper gives 3.4 Nm continuous per axis (ECX SPEED 16 L + GPX16HP 35:1 gearhead + 3.8:1 cable drive,
    Sec. II-A), "enough to lift an adjacent link". The drive train could turn far faster than we allow (the motor's
    no-load speed through 133:1 is tens of rad/s); what limits the joint is torque against the load and the 75 Hz
    PID on the BeagleBone, so the rate and acceleration below are estimates from the torque budget.
    """

    max_rate_rad_s: float = 2.0
    """rad/s. Estimate: a 90 deg move in about 0.8 s, which keeps the 3.4 Nm drive out of saturation when it swings
    an adjacent 1.5 kg link (0.3 m lever, ~4.5 W of mechanical power at 2 rad/s and 2.2 Nm of gravity torque)."""
    max_accel_rad_s2: float = 8.0
    """rad/s^2. Estimate: (3.4 Nm continuous - ~2.2 Nm gravity holding a lifted link) / ~0.15 kg m^2 (a 1.5 kg
    link at 0.3 m) ~ 8 rad/s^2."""
    position_gain_1_s: float = 12.0
    """1/s. Proportional gain of the position loop (the robot's PID, Sec. II-C); 12/s settles in ~0.3 s."""
    compliant_damping: float = 0.02
    """Dimensionless. Back-driving friction of a compliant joint through the cable drive, relative to the total
    ground resistance of the body times l^2: small, so the body follows the head through the medium."""
    compliant_restore_time_s: float = 4.0
    """s. Time constant of the light restoring term that relaxes a compliant joint towards straight (the cable
    drive's residual stiffness); long compared with one body length of travel (~1.6 s at 0.23 m/s)."""
    continuous_torque_nm: float = 3.4
    """Nm, Sec. II-A: the U-joint's measured continuous torque; maps torque to current."""
    continuous_current_a: float = 2.0
    """A. Estimate: continuous current of the ECX SPEED 16 L winding at 24 V (ESCON 50/5 can give 5 A)."""
    no_load_current_a: float = 0.05
    """A. Estimate: gearhead and cable friction while holding still."""
    inertia_kg_m2: float = 0.15
    """kg m^2. Estimate: a 1.5 kg link about a joint 0.3 m away; converts acceleration into torque (current)."""


@dataclass(frozen=True)
class ScrewConfig:
    """Screw (shell) drive: velocity tracking with an acceleration limit (ESCON velocity loop, Sec. II-C)."""

    max_accel_rad_s2: float = 30.0
    """rad/s^2. Estimate: 1.6 Nm continuous (Table I) on a shell of ~0.01 kg m^2 plus ground load reaches full
    speed (8.9 rad/s) in ~0.3 s."""
    continuous_torque_nm: float = 1.6
    """Nm, Table I: the screw's continuous torque; maps torque to current."""
    continuous_current_a: float = 2.0
    """A. Estimate, same motor as the U-joints."""
    no_load_current_a: float = 0.15
    """A. Estimate: sun gear and seal friction of a spinning shell."""
    encoder_counts_per_rev: int = 35840
    """Counts per shell revolution. Estimate: 256-line optical encoder, x4 quadrature, x35 gearhead."""


@dataclass(frozen=True)
class SensorConfig:
    """Noise and quantisation of the emulated sensors (seeded)."""

    joint_encoder_bits: int = 14
    """Bits. AS5048B magnetic encoders on both U-joint axes (Sec. II-A): 2 pi / 16384 per count."""
    joint_encoder_noise_counts: float = 0.5
    """Counts (1 sigma) before quantisation. AS5048B datasheet-level jitter, estimate."""
    joint_rate_noise_rad_s: float = 0.005
    """rad/s (1 sigma). Rate from the motor's optical encoder, estimate."""
    screw_rate_noise_rad_s: float = 0.01
    """rad/s (1 sigma) on the shell speed, estimate."""
    imu_orientation_noise_rad: float = 0.005
    """rad (1 sigma) per axis. BNO055 fused orientation jitter, estimate (the datasheet's heading accuracy is
    coarser, but it drifts slowly rather than jumping)."""
    imu_gyro_noise_rad_s: float = 0.002
    """rad/s (1 sigma). BNO055 gyro noise ~0.1 deg/s, estimate."""
    imu_gyro_lsb_rad_s: float = math.radians(1.0 / 16.0)
    """rad/s. BNO055 gyro output resolution, 1/16 deg/s per LSB."""
    imu_accel_noise_m_s2: float = 0.02
    """m/s^2 (1 sigma). BNO055 accelerometer noise (~150 ug/sqrt(Hz) over ~20 Hz), estimate."""
    imu_accel_lsb_m_s2: float = 0.01
    """m/s^2. BNO055 accelerometer output resolution (1 LSB = 1 mg ~ 0.01 m/s^2)."""
    current_noise_a: float = 0.01
    """A (1 sigma). ESCON 50/5 analogue current monitor noise, estimate."""
    temperature_noise_c: float = 0.1
    """deg C (1 sigma). Board temperature sensor (Table I), estimate."""
    voltage_noise_v: float = 0.02
    """V (1 sigma) on the bus voltage reading, estimate."""


@dataclass(frozen=True)
class ElectricalConfig:
    """Power rail and the first-order thermal model of each segment's electronics."""

    bus_voltage_v: float = 24.0
    """V, Sec. II-B: the 24 V internal rail (VICOR PI3740 at its most efficient point)."""
    bus_resistance_ohm: float = 0.08
    """Ohm. Estimate: daisy-chained power line plus connectors; gives a sag of a few tenths of a volt under load."""
    ambient_c: float = 25.0
    """deg C. Room temperature of the paper's bench tests (estimate)."""
    idle_power_w: float = 1.5
    """W. Estimate: BeagleBone Black, switch, regulators and IMU per segment; idles at ~37 C."""
    loss_resistance_ohm: float = 1.0
    """Ohm. Estimate: effective resistance of the motor drivers' losses, W per A^2 of motor current. With
    ``thermal_resistance_k_w`` it makes one axis at continuous torque (2.05 A) settle at ~71 C, the paper's thermal
    image under heavy U-joint load (Fig. 6)."""
    thermal_resistance_k_w: float = 8.0
    """K/W. Estimate: board to ambient inside the sealed inner shell."""
    thermal_time_constant_s: float = 240.0
    """s. Estimate: a few minutes for the board and shell to warm up."""


@dataclass(frozen=True)
class LinkConfig:
    """Emulated link between the station and the daisy-chained segments (Sec. IV-A)."""

    round_trip_ms: float = 8.85
    """ms, Sec. IV-A: round trip to the first segment (8.85 +- 0.11 ms over 1000 samples)."""
    per_segment_ms: float = 0.31
    """ms, Sec. IV-A: added per further segment along the daisy chain."""
    jitter_ms: float = 0.11
    """ms (1 sigma), Sec. IV-A."""
    loss_probability: float = 0.0
    """Probability in [0, 1) that one message (a command or a telemetry frame) is lost. Off by default."""


@dataclass(frozen=True)
class FaultConfig:
    """One injected fault: ``joint_stuck``/``encoder_dropout`` take a joint index, ``segment_offline`` a segment."""

    kind: FaultKind
    index: int
    at_s: float = 0.0
    """Simulation time at which the fault starts, seconds."""


@dataclass(frozen=True)
class SimConfig:
    """Everything the simulator needs besides the robot's geometry."""

    rate_hz: float = 75.0
    """Hz. The real-time runner's rate: the robot's 75 Hz main loop (Sec. IV-A)."""
    seed: int = 0
    """Seed of the numpy Generator that draws all noise (same seed, same run)."""
    terrain: str = "concrete"
    """Terrain preset at start (see ``robot_bridge/sim/data/terrains.toml``)."""
    rest_on_blades: bool = True
    """Whether a segment's centre rests at the blade-tip radius (hard ground) rather than the shell radius."""
    contact_tolerance_m: float = 0.02
    """m. A segment whose centre is within this of the lowest one touches the ground (ground roughness, sinkage)."""
    leverage_band: float = 0.5
    """Dimensionless. Width of the leverage ramp: the shells go from "cores spin" to full drive as the lever arm
    grows from the required arm to (1 + band) times it (spread of load sharing between neighbours)."""
    joint: JointConfig = field(default_factory=JointConfig)
    screw: ScrewConfig = field(default_factory=ScrewConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    electrical: ElectricalConfig = field(default_factory=ElectricalConfig)
    link: LinkConfig = field(default_factory=LinkConfig)
    faults: tuple[FaultConfig, ...] = ()

    def validate(self) -> None:
        """Raise :class:`SimConfigError` naming the first bad key."""
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 2000.0):
            raise SimConfigError(f"sim.rate_hz: expected 1..2000 Hz, got {self.rate_hz!r}")
        if not 0.0 <= self.link.loss_probability < 1.0:
            raise SimConfigError(f"sim.link.loss_probability: expected 0 <= p < 1, got {self.link.loss_probability!r}")
        for name, value in (
            ("sim.joint.max_rate_rad_s", self.joint.max_rate_rad_s),
            ("sim.joint.max_accel_rad_s2", self.joint.max_accel_rad_s2),
            ("sim.screw.max_accel_rad_s2", self.screw.max_accel_rad_s2),
            ("sim.contact_tolerance_m", self.contact_tolerance_m),
            ("sim.electrical.thermal_time_constant_s", self.electrical.thermal_time_constant_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise SimConfigError(f"{name}: expected a positive number, got {value!r}")
        for i, fault in enumerate(self.faults):
            if fault.kind not in FAULT_KINDS:
                raise SimConfigError(f"sim.faults[{i}].kind: expected one of {FAULT_KINDS}, got {fault.kind!r}")


def _build(cls: type, table: Any, key: str) -> Any:
    if not isinstance(table, dict):
        raise SimConfigError(f"{key}: expected a table")
    known = {f.name: f for f in fields(cls)}
    kwargs: dict[str, Any] = {}
    for name, value in table.items():
        if name not in known:
            raise SimConfigError(f"{key}.{name}: unknown key; expected one of {sorted(known)}")
        default = getattr(cls(), name) if cls is not FaultConfig else None
        sub = f"{key}.{name}"
        if name == "faults":
            if not isinstance(value, list):
                raise SimConfigError(f"{sub}: expected an array of tables")
            kwargs[name] = tuple(_build(FaultConfig, v, f"{sub}[{i}]") for i, v in enumerate(value))
        elif is_dataclass(default):
            kwargs[name] = _build(type(default), value, sub)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise SimConfigError(f"{sub}: expected true or false, got {value!r}")
            kwargs[name] = value
        elif isinstance(default, int) or name == "index":
            if isinstance(value, bool) or not isinstance(value, int):
                raise SimConfigError(f"{sub}: expected a whole number, got {value!r}")
            kwargs[name] = value
        elif isinstance(default, float) or name == "at_s":
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise SimConfigError(f"{sub}: expected a number, got {value!r}")
            kwargs[name] = float(value)
        else:
            if not isinstance(value, str):
                raise SimConfigError(f"{sub}: expected a string, got {value!r}")
            kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise SimConfigError(f"{key}: {exc}") from exc


def sim_config_from_dict(table: dict[str, Any], key: str = "sim") -> SimConfig:
    """Build a :class:`SimConfig` from a parsed TOML table (absent keys keep their defaults).

    Raises:
        SimConfigError: naming the first unknown or invalid key.
    """
    config = _build(SimConfig, table, key)
    config.validate()
    return config


def load_sim_config(path: str | Path, table: str = "sim") -> SimConfig:
    """Read the ``[sim]`` table (or ``table``) of a TOML file; a file without it gives the defaults."""
    data = read_toml_file(path, "the simulator configuration", SimConfigError)
    return sim_config_from_dict(data.get(table, {}), table)


def with_overrides(config: SimConfig, **changes: Any) -> SimConfig:
    """A copy of ``config`` with top-level fields replaced (validated)."""
    out = replace(config, **changes)
    out.validate()
    return out
