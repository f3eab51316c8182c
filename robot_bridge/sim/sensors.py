"""Emulated sensors: encoders, BNO055-like IMUs, motor currents, electronics temperature and bus voltage.

All noise comes from the one seeded :class:`numpy.random.Generator` the backend owns, drawn in a fixed order, so a
seed fixes every reading. Quantisation follows the parts named in the paper (Sec. II-A/B, Table I):

* U-joint angles: AS5048B 14-bit magnetic encoders, ``2 pi / 16384`` rad per count.
* Screw speed: the motor's optical encoder through the gearhead, counted over one tick.
* IMU per segment (BNO055): orientation quaternion ``q_world_segment`` (w, x, y, z), body-frame angular rate, and
  body-frame specific force (gravity included: a level segment at rest reads ``+9.81`` along its ``z``).
* Currents: screw current from the traction the shell transmits plus rolling resistance; U-joint current from the
  torque it holds (gravity on lifted segments, acceleration), through the continuous torque/current pairs.
* Temperature: first-order thermal model of each segment's electronics (ambient 25 C; one U-joint axis at its
  continuous torque settles near the 71 C of the paper's thermal image).
* Bus voltage: the 24 V rail sagging over the line resistance with the total current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinematics import SnakeGeometry

from .config import SimConfig
from .model import GRAVITY_M_S2, BodyModel, _clip


def quat_wxyz_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` (w, x, y, z, ``w >= 0``) from rotation matrices ``(..., 3, 3)``.

    The magnitudes come from the diagonal, the signs of x, y, z from the antisymmetric part (``copysign`` method);
    accurate to ~1e-8 for proper rotations and branch-free, hence cheap over segments.
    """
    r = np.asarray(rot, dtype=float)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    q = np.empty((*r.shape[:-2], 4))
    q[..., 0] = 1.0 + m00 + m11 + m22
    q[..., 1] = 1.0 + m00 - m11 - m22
    q[..., 2] = 1.0 - m00 + m11 - m22
    q[..., 3] = 1.0 - m00 - m11 + m22
    q = 0.5 * np.sqrt(np.maximum(q, 0.0))
    q[..., 1] = np.copysign(q[..., 1], r[..., 2, 1] - r[..., 1, 2])
    q[..., 2] = np.copysign(q[..., 2], r[..., 0, 2] - r[..., 2, 0])
    q[..., 3] = np.copysign(q[..., 3], r[..., 1, 0] - r[..., 0, 1])
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@dataclass
class Readings:
    """One set of sensor readings (before the link drops or freezes anything), SI units."""

    joint_angles: np.ndarray
    joint_velocities: np.ndarray
    screw_speeds: np.ndarray
    orientation_wxyz: np.ndarray
    angular_velocity: np.ndarray
    linear_acceleration: np.ndarray
    joint_currents_a: np.ndarray
    screw_currents_a: np.ndarray
    temperatures_c: np.ndarray
    bus_voltage_v: float


class SensorModel:
    """Turns the body's true state into readings; keeps the thermal state and the previous poses."""

    def __init__(self, geometry: SnakeGeometry, config: SimConfig, rng: np.random.Generator) -> None:
        self.geometry = geometry
        self.config = config
        self.rng = rng
        self.reset()

    def reset(self) -> None:
        """Electronics at ambient temperature; no previous pose (the first IMU rate reads zero)."""
        n = self.geometry.segments
        self.temperatures = np.full(n, self.config.electrical.ambient_c)
        self._prev_rot: np.ndarray | None = None
        self._prev_vel: np.ndarray | None = None
        self._prev_pos: np.ndarray | None = None

    # --------------------------------------------------------------------------------------- loads
    def currents(self, body: BodyModel) -> tuple[np.ndarray, np.ndarray]:
        """True motor currents, amperes: ``(joint (n - 1, 2), screw (n,))``, signed like the torque."""
        cfg = self.config
        tr = body.terrain
        f = body.forces
        normal_load = f.load / max(float(f.load.sum()), 1e-9) * self.geometry.mass_kg * GRAVITY_M_S2  # N
        # Traction the shell transmits: the speed mismatch in each direction saturates at mu * N (a stiff
        # friction law, 5 cm/s of mismatch to saturate), rolling along the normal, pushing along the axis.
        sat = tr.friction_coefficient * normal_load
        f_n = sat * _clip(f.normal_error / 0.05, -1.0, 1.0) * (tr.normal_weight > 0)
        f_a = sat * _clip(f.axial_error / 0.05, -1.0, 1.0) * (tr.axial_weight > 0)
        spin = np.sign(body.w)
        lead = self.geometry.screw_lead_m / (2.0 * math.pi)
        torque = (
            np.abs(f_n) * tr.rolling_radius_m * tr.wheel_share
            + np.abs(f_a) * lead * (tr.nut_efficiency > 0)
            + tr.rolling_resistance * normal_load * tr.rolling_radius_m * 0.1
        ) * spin
        sc = cfg.screw
        screw = (sc.no_load_current_a * spin + torque / sc.continuous_torque_nm * sc.continuous_current_a)
        jc = cfg.joint
        hold = body.gravity_torques() + jc.inertia_kg_m2 * body.joint_accel
        joint = np.sign(hold) * jc.no_load_current_a + hold / jc.continuous_torque_nm * jc.continuous_current_a
        return joint, screw

    def update_thermal(self, dt: float, joint_currents: np.ndarray, screw_currents: np.ndarray) -> None:
        """Advance the first-order thermal model by ``dt`` seconds (joint ``k`` is driven by segment ``k + 1``)."""
        el = self.config.electrical
        sq = screw_currents**2
        sq[1:] += (joint_currents**2).sum(-1)
        power = el.idle_power_w + el.loss_resistance_ohm * sq
        steady = el.ambient_c + el.thermal_resistance_k_w * power
        alpha = 1.0 - math.exp(-dt / el.thermal_time_constant_s)
        self.temperatures = self.temperatures + alpha * (steady - self.temperatures)

    # --------------------------------------------------------------------------------------- readings
    def read(self, body: BodyModel, dt: float) -> Readings:
        """Sample every sensor once (after a step of ``dt`` seconds); advances the thermal model."""
        cfg = self.config.sensors
        rng = self.rng
        n = self.geometry.segments
        joint_i, screw_i = self.currents(body)
        self.update_thermal(dt, joint_i, screw_i)
        m = n - 1
        # one draw for every noise source, in a fixed order (cheaper than a dozen small draws)
        z = rng.standard_normal(6 * m + 12 * n + 1)
        z_q, z_qd, z_ji = (z[i * 2 * m : (i + 1) * 2 * m].reshape(m, 2) for i in range(3))
        rest = z[6 * m :]
        z_w, z_si, z_t = rest[:n], rest[n : 2 * n], rest[2 * n : 3 * n]
        z_rot, z_gyro, z_acc = (rest[3 * n + 3 * n * i : 6 * n + 3 * n * i].reshape(n, 3) for i in range(3))
        z_v = float(rest[-1])
        # encoders
        lsb = 2.0 * math.pi / (1 << cfg.joint_encoder_bits)
        q = np.round((body.q + z_q * (cfg.joint_encoder_noise_counts * lsb)) / lsb) * lsb
        qd = body.qd + z_qd * cfg.joint_rate_noise_rad_s
        w_lsb = 2.0 * math.pi / self.config.screw.encoder_counts_per_rev / dt
        w = np.round((body.w + z_w * cfg.screw_rate_noise_rad_s) / w_lsb) * w_lsb
        # IMU
        pos, rot = body.world_poses()
        if self._prev_rot is None:
            omega = np.zeros((n, 3))
            vel = np.zeros((n, 3))
            acc = np.zeros((n, 3))
        else:
            delta = np.swapaxes(self._prev_rot, -1, -2) @ rot  # body-frame rotation over the step
            omega = np.empty((n, 3))
            omega[:, 0] = delta[:, 2, 1] - delta[:, 1, 2]
            omega[:, 1] = delta[:, 0, 2] - delta[:, 2, 0]
            omega[:, 2] = delta[:, 1, 0] - delta[:, 0, 1]
            omega *= 0.5 / dt
            vel = (pos - self._prev_pos) / dt
            acc = np.zeros((n, 3)) if self._prev_vel is None else (vel - self._prev_vel) / dt
        self._prev_rot, self._prev_pos, self._prev_vel = rot, pos, vel
        acc[:, 2] += GRAVITY_M_S2  # specific force: what an accelerometer reads
        accel_body = np.einsum("nji,nj->ni", rot, acc)
        quat = _perturb(quat_wxyz_from_matrix(rot), z_rot * cfg.imu_orientation_noise_rad)
        gyro = omega + z_gyro * cfg.imu_gyro_noise_rad_s
        gyro = np.round(gyro / cfg.imu_gyro_lsb_rad_s) * cfg.imu_gyro_lsb_rad_s
        accel = accel_body + z_acc * cfg.imu_accel_noise_m_s2
        accel = np.round(accel / cfg.imu_accel_lsb_m_s2) * cfg.imu_accel_lsb_m_s2
        # currents, temperature, voltage
        ji = joint_i + z_ji * cfg.current_noise_a
        si = screw_i + z_si * cfg.current_noise_a
        temps = self.temperatures + z_t * cfg.temperature_noise_c
        el = self.config.electrical
        total = float(np.abs(joint_i).sum() + np.abs(screw_i).sum()) + n * el.idle_power_w / el.bus_voltage_v
        volts = el.bus_voltage_v - el.bus_resistance_ohm * total + z_v * cfg.voltage_noise_v
        return Readings(q, qd, w, quat, gyro, accel, ji, si, np.round(temps, 1), round(volts, 2))


def _perturb(quat: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """Compose unit quaternions ``(n, 4)`` with small body-frame rotations ``(n, 3)`` (rad)."""
    half = 0.5 * rotvec
    dq = np.concatenate([np.ones((quat.shape[0], 1)), half], -1)
    dq /= np.linalg.norm(dq, axis=-1, keepdims=True)
    w1, x1, y1, z1 = quat.T
    w2, x2, y2, z2 = dq.T
    out = np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        -1,
    )
    return out * np.where(out[:, :1] < 0, -1.0, 1.0)
