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

# sign patterns of the quaternion magnitudes from the diagonal: 1 + s0 m00 + s1 m11 + s2 m22 for w, x, y, z
_DIAG_SIGNS = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]).T  # (3, 4)
_FLAT_DIAG = np.array([0, 4, 8])  # m00, m11, m22 in a flattened 3x3
_FLAT_PLUS, _FLAT_MINUS = np.array([7, 2, 3]), np.array([5, 6, 1])  # m21 - m12, m02 - m20, m10 - m01: signs of x, y, z
# Hamilton product p * d: component i is sum_j p[j] * d[_HAM_INDEX[i, j]] * _HAM_SIGN[i, j] (terms in textbook order)
_HAM_INDEX = np.array([0, 1, 2, 3, 1, 0, 3, 2, 2, 3, 0, 1, 3, 2, 1, 0])
_HAM_SIGN = np.array([[1, -1, -1, -1], [1, 1, 1, -1], [1, -1, 1, 1], [1, 1, -1, 1]], dtype=float)


def quat_wxyz_from_matrix(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` (w, x, y, z, ``w >= 0``) from rotation matrices ``(..., 3, 3)``.

    The magnitudes come from the diagonal, the signs of x, y, z from the antisymmetric part (``copysign`` method);
    accurate to ~1e-8 for proper rotations and branch-free, hence cheap over segments.
    """
    r = np.asarray(rot, dtype=float)
    flat = r.reshape(*r.shape[:-2], 9)
    d = flat[..., _FLAT_DIAG]
    s = _DIAG_SIGNS
    q = 1.0 + d[..., 0:1] * s[0] + d[..., 1:2] * s[1] + d[..., 2:3] * s[2]
    q = 0.5 * np.sqrt(np.maximum(q, 0.0))
    q[..., 1:] = np.copysign(q[..., 1:], flat[..., _FLAT_PLUS] - flat[..., _FLAT_MINUS])
    return q / np.sqrt(np.add.reduce(q * q, -1, keepdims=True))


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
        cfg = config.sensors
        self._joint_lsb = 2.0 * math.pi / (1 << cfg.joint_encoder_bits)
        self._lead = geometry.screw_lead_m / (2.0 * math.pi)
        self._imu_noise = np.array([cfg.imu_gyro_noise_rad_s, cfg.imu_accel_noise_m_s2])[:, None, None]
        self._imu_lsb = np.array([cfg.imu_gyro_lsb_rad_s, cfg.imu_accel_lsb_m_s2])[:, None, None]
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
        normal_load = f.load / max(float(np.add.reduce(f.load)), 1e-9) * self.geometry.mass_kg * GRAVITY_M_S2  # N
        # Traction the shell transmits: the speed mismatch in each direction saturates at mu * N (a stiff
        # friction law, 5 cm/s of mismatch to saturate), rolling along the normal, pushing along the axis.
        sat = tr.friction_coefficient * normal_load
        spin = np.sign(body.w)
        # torque = rolling + axial push + rolling resistance, summed in that order (terms that are zero on this
        # terrain are skipped)
        torque = None
        if tr.normal_weight > 0 and tr.rolling_radius_m * tr.wheel_share != 0:
            torque = np.abs(sat * _clip(f.normal_error / 0.05, -1.0, 1.0)) * tr.rolling_radius_m * tr.wheel_share
        if tr.axial_weight > 0 and tr.nut_efficiency > 0:
            push = np.abs(sat * _clip(f.axial_error / 0.05, -1.0, 1.0)) * self._lead
            torque = push if torque is None else torque + push
        resist = tr.rolling_resistance * normal_load * tr.rolling_radius_m * 0.1
        torque = resist if torque is None else torque + resist
        torque = torque * spin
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
        sq[1:] += np.add.reduce(joint_currents**2, -1)
        power = el.idle_power_w + el.loss_resistance_ohm * sq
        steady = el.ambient_c + el.thermal_resistance_k_w * power
        alpha = 1.0 - math.exp(-dt / el.thermal_time_constant_s)
        self.temperatures = self.temperatures + alpha * (steady - self.temperatures)

    # --------------------------------------------------------------------------------------- readings
    def read(self, body: BodyModel, dt: float) -> Readings:
        """Sample every sensor once (after a step of ``dt`` seconds); advances the thermal model."""
        cfg = self.config.sensors
        n = self.geometry.segments
        joint_i, screw_i = self.currents(body)
        self.update_thermal(dt, joint_i, screw_i)
        m = n - 1
        # one draw for every noise source, in a fixed order (cheaper than a dozen small draws):
        # q, qd, joint currents (m x 2 each), screw speed, screw current, temperature (n each),
        # IMU orientation, gyro, accelerometer (n x 3 each), bus voltage
        z = self.rng.standard_normal(6 * m + 12 * n + 1)
        z_joint = z[: 6 * m].reshape(3, m, 2)
        z_seg = z[6 * m : 6 * m + 3 * n].reshape(3, n)
        z_imu = z[6 * m + 3 * n : -1].reshape(3, n, 3)
        z_v = float(z[-1])
        # encoders
        lsb = self._joint_lsb
        q = np.round((body.q + z_joint[0] * (cfg.joint_encoder_noise_counts * lsb)) / lsb) * lsb
        qd = body.qd + z_joint[1] * cfg.joint_rate_noise_rad_s
        w_lsb = 2.0 * math.pi / self.config.screw.encoder_counts_per_rev / dt
        w = np.round((body.w + z_seg[0] * cfg.screw_rate_noise_rad_s) / w_lsb) * w_lsb
        # IMU: rates and specific force into one (2, n, 3) block, noised and quantised together
        pos, rot = body.world_poses()
        imu = np.empty((2, n, 3))
        gyro, accel = imu[0], imu[1]
        if self._prev_rot is None:
            gyro[:] = 0.0
            vel = np.zeros((n, 3))
            acc = np.zeros((n, 3))
        else:
            delta = (np.swapaxes(self._prev_rot, -1, -2) @ rot).reshape(n, 9)  # body-frame rotation over the step
            np.multiply(delta[:, _FLAT_PLUS] - delta[:, _FLAT_MINUS], 0.5 / dt, out=gyro)
            vel = (pos - self._prev_pos) / dt
            acc = np.zeros((n, 3)) if self._prev_vel is None else (vel - self._prev_vel) / dt
        self._prev_rot, self._prev_pos, self._prev_vel = rot, pos, vel
        acc[:, 2] += GRAVITY_M_S2  # specific force: what an accelerometer reads
        np.einsum("nji,nj->ni", rot, acc, out=accel)
        quat = _perturb(quat_wxyz_from_matrix(rot), z_imu[0] * cfg.imu_orientation_noise_rad)
        imu += z_imu[1:] * self._imu_noise
        imu = np.round(imu / self._imu_lsb) * self._imu_lsb
        # currents, temperature, voltage
        ji = joint_i + z_joint[2] * cfg.current_noise_a
        si = screw_i + z_seg[1] * cfg.current_noise_a
        temps = self.temperatures + z_seg[2] * cfg.temperature_noise_c
        el = self.config.electrical
        total = float(np.add.reduce(np.abs(joint_i), None) + np.add.reduce(np.abs(screw_i))) + (
            n * el.idle_power_w / el.bus_voltage_v)
        volts = el.bus_voltage_v - el.bus_resistance_ohm * total + z_v * cfg.voltage_noise_v
        return Readings(q, qd, w, quat, imu[0], imu[1], ji, si, np.round(temps, 1), round(volts, 2))


def _perturb(quat: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """Compose unit quaternions ``(n, 4)`` with small body-frame rotations ``(n, 3)`` (rad)."""
    n = quat.shape[0]
    dq = np.empty((n, 4))
    dq[:, 0] = 1.0
    np.multiply(rotvec, 0.5, out=dq[:, 1:])
    dq /= np.sqrt(np.add.reduce(dq * dq, -1, keepdims=True))
    out = np.add.reduce(quat[:, None, :] * dq[:, _HAM_INDEX].reshape(n, 4, 4) * _HAM_SIGN, -1)  # quat * dq
    return out * np.where(out[:, :1] < 0, -1.0, 1.0)
