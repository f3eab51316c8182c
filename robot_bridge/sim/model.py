"""The simulated robot's body: U-joint actuators, screw drives, ground support and the resistive locomotion solve.

One quasi-static model for every shape (tunneling, M-configuration, gaits, doll poses); no mode appears here.
Each :meth:`BodyModel.step`:

1. **Screws** track their speed targets under an acceleration limit.
2. **Joints**: each actuated axis tracks its target (P loop, rate limit, acceleration limit with braking
   distance); a stuck axis does not move; a compliant pitch axis relaxes towards flat ground; a compliant yaw
   axis is an unknown of the locomotion solve (step 5). Nothing leaves ``geometry.robot_limits``.
3. **Support**: 3D forward kinematics (:func:`kinematics.forward_kinematics`) from the joint angles, rooted at the
   head. The body rests on its lowest points: the support plane's normal is the mean up-axis (``+z``) of the
   segments touching it, and a segment touches when its centre lies within ``contact_tolerance_m`` of the lowest
   centre along that normal (two passes from "all touch"). Lifted segments neither push nor resist. The solve
   frame ``B`` is level (``z`` = support normal), centred under the head, ``x`` along the head's projected axis.
   Tipping over a support edge is not modelled.
4. **Wishes** per touching segment (:mod:`robot_bridge.sim.terrain`): a nut wish along the axis, a wheel wish
   along the normal. The wheel wish is scaled by
   * the **traction** ``tau_i = (1 - s0) clip(1 - k f_i^p, 0, 1)``, where the *fight* ``f_i`` is the mean over
     touching neighbours that roll the same way (drives less than 90 deg apart) of ``(1 - cos)`` of the angle
     between segment ``i``'s rolling drive ``-w_i n_i`` and theirs, times the weaker drive's share of the
     stronger. The M-configuration's zig-zag fights harder the steeper it is: its screws must push each other
     sideways along their axes (the paper's "the screws fight one another", Sec. IV-C).
   * the **lock** (screw-propellable media only): where the thread engages the medium, neighbours that roll
     against each other (drives 90 deg or more apart: tunneling's counter-rotating screws, ``w_i = h_i w``)
     cancel each other's rolling, in proportion to the weaker one's share: the paper's "alternating handedness
     cancels the wheel-like propulsion" (Sec. III-A). On rigid ground they roll freely (turning in place).
   * the **leverage** ``lambda_i = clip((arm_i / (c_rr r_eff) - 1) / band, 0, 1)``: the shell's drive reaction
     torque on the inner core must be held by the neighbours resting on the ground off the segment's axis.
     ``arm_i`` is the mean distance of the touching neighbours' centres from segment ``i``'s axis line (``l sin d``
     for a joint deflection ``d``); the torque to hold is the rolling resistance ``c_rr N r_eff``. Too little arm
     and "the inner cores spin while ARCSnake stays stationary" (Sec. III-B): near straight on high-resistance
     ground (forest floor, grass, gravel) the M-configuration collapses.
5. **Solve** the planar twist of ``B`` (and the compliant yaw rates, with a back-drive damping and a light
   restoring term towards straight) with :func:`kinematics.solve_planar_twist`, the solver
   :func:`kinematics.predict_motion` uses. Actuated yaw rates enter as known segment velocities.
6. **Integrate** the world pose (midpoint rule) and the compliant joints.

Frames: world ``W`` (z up, ground z = 0); head-rooted FK frame ``H``; level solve frame ``B``. Arrays are
``(n, ...)`` over segments and ``(n - 1, ...)`` over joints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kinematics import PITCH, YAW, SnakeGeometry, forward_kinematics, solve_planar_twist

from .config import SimConfig
from .terrain import Terrain

GRAVITY_M_S2 = 9.81


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (``np.cross`` costs ~15 us of dispatch)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _clip(x: np.ndarray | float, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """``np.clip`` without its dispatch overhead (a few microseconds per call adds up at 75 Hz x n)."""
    return np.minimum(np.maximum(x, lo), hi)


@dataclass
class Support:
    """Ground support of the current shape (step 3), all in the level frame ``B`` unless noted.

    Attributes:
        contact: ``(n,)`` bool, segment touches the ground.
        positions_b: ``(n, 3)`` segment centres in ``B`` (origin under... at the head centre), metres.
        rotations_b: ``(n, 3, 3)`` ``R_B_segment``.
        rot_b_h: ``(3, 3)`` ``R_B_H``.
        height_head_m: height of the head centre above the ground, metres.
        axes_2d: ``(n, 2)`` unit projected axes in ``B``.
        footprint: ``(n,)`` horizontal fraction of each segment's axis (1 when level).
        joints_b: ``(n - 1, 3)`` joint centres in ``B``.
    """

    contact: np.ndarray
    positions_b: np.ndarray
    rotations_b: np.ndarray
    rot_b_h: np.ndarray
    height_head_m: float
    axes_2d: np.ndarray
    footprint: np.ndarray
    joints_b: np.ndarray


@dataclass
class Forces:
    """Per-segment results of the locomotion solve used by the sensors (``B`` frame, SI units).

    Attributes:
        velocities_b: ``(n, 2)`` planar velocity of each segment centre, m/s.
        axial_error: ``(n,)`` achieved minus wished axial speed, m/s.
        normal_error: ``(n,)`` achieved minus wished normal speed, m/s.
        load: ``(n,)`` normalised ground load (sums to the number of touching segments' footprints).
        traction: ``(n,)`` ``tau``; leverage: ``(n,)`` ``lambda``.
    """

    velocities_b: np.ndarray
    axial_error: np.ndarray
    normal_error: np.ndarray
    load: np.ndarray
    traction: np.ndarray
    leverage: np.ndarray


class BodyModel:
    """State and dynamics of the simulated body. Not thread-safe; the backend serialises access.

    Attributes (state, SI units):
        q: ``(n - 1, 2)`` joint deflections ``[pitch, yaw]``, rad.
        qd: ``(n - 1, 2)`` joint rates, rad/s.
        w: ``(n,)`` shell speeds relative to the inner core, rad/s.
        pose: ``(3,)`` world ``(x, y, heading)`` of ``B``'s origin (under the head centre), m and rad.
        twist: ``(3,)`` last solved twist of ``B`` in ``B``, m/s and rad/s.
    """

    def __init__(self, geometry: SnakeGeometry, config: SimConfig, terrain: Terrain) -> None:
        self.geometry = geometry
        self.config = config
        self.terrain = terrain
        n = geometry.segments
        self.n = n
        lim = geometry.robot_limits
        self._lo = np.array([lim.pitch_min_rad, lim.yaw_min_rad])
        self._hi = np.array([lim.pitch_max_rad, lim.yaw_max_rad])
        self._ellipse = lim.shape == "ellipse"
        self._mask_tail = np.arange(n)[:, None] > np.arange(n - 1)[None, :]  # (n, n-1): segment i behind joint k
        self._lever_lead = geometry.screw_lead_m / (2.0 * math.pi)
        self.reset()

    # ------------------------------------------------------------------------------------------- state
    def reset(self, joint_angles: np.ndarray | None = None, pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Put the robot at rest at ``pose`` (world x, y in m, heading in rad) with the given joint angles."""
        n = self.n
        self.q = np.zeros((n - 1, 2)) if joint_angles is None else self.clip_limits(np.array(joint_angles, float))
        self.qd = np.zeros((n - 1, 2))
        self.w = np.zeros(n)
        self.pose = np.array(pose, dtype=float)
        self.twist = np.zeros(3)
        self.compliant_rates = np.zeros(n - 1)
        self._normal_h = np.array([0.0, 0.0, 1.0])
        self.support = self._support(self.q)
        self._world: tuple[np.ndarray, np.ndarray] | None = None
        self.forces = Forces(np.zeros((n, 2)), np.zeros(n), np.zeros(n), self.support.contact.astype(float),
                             np.zeros(n), np.zeros(n))
        self.joint_accel = np.zeros((n - 1, 2))

    def clip_limits(self, q: np.ndarray) -> np.ndarray:
        """Project ``(..., n - 1, 2)`` joint angles into the robot's range (box, or ellipse by radial scaling)."""
        if not self._ellipse:
            return _clip(q, self._lo, self._hi)
        centre, half = (self._lo + self._hi) / 2, (self._hi - self._lo) / 2
        u = (q - centre) / half
        r = np.sqrt((u * u).sum(-1, keepdims=True))
        return centre + half * u / np.maximum(r, 1.0)

    # ------------------------------------------------------------------------------------------- dynamics
    def step(
        self,
        dt: float,
        joint_targets: np.ndarray,
        compliant: np.ndarray,
        screw_targets: np.ndarray,
        frozen_joints: np.ndarray,
    ) -> None:
        """Advance the body by ``dt`` seconds.

        Args:
            dt: time step, s (> 0).
            joint_targets: ``(n - 1, 2)`` target deflections, rad (clipped to the robot's range).
            compliant: ``(n - 1,)`` bool, back-drivable joints (both axes).
            screw_targets: ``(n,)`` shell speed targets, rad/s.
            frozen_joints: ``(n - 1,)`` bool, joints that cannot move at all (stuck).
        """
        cfg = self.config
        jc = cfg.joint
        # 1. screws
        a_s = cfg.screw.max_accel_rad_s2 * dt
        self.w = self.w + _clip(screw_targets - self.w, -a_s, a_s)
        # 2. joints (per axis)
        q_prev, qd_prev = self.q, self.qd
        target = self.clip_limits(np.asarray(joint_targets, dtype=float))
        err = target - q_prev
        v_des = _clip(jc.position_gain_1_s * err, -jc.max_rate_rad_s, jc.max_rate_rad_s)
        # stop at the target without overshoot: the fastest rate from which decelerating by a*dt per step still
        # stops within |err| (discrete braking distance v^2 / 2a + v dt / 2)
        half = 0.5 * jc.max_accel_rad_s2 * dt
        brake = np.sqrt(half * half + 2.0 * jc.max_accel_rad_s2 * np.abs(err)) - half
        v_des = _clip(v_des, -brake, brake)
        a_j = jc.max_accel_rad_s2 * dt
        qd = qd_prev + _clip(v_des - qd_prev, -a_j, a_j)
        comp = np.asarray(compliant, dtype=bool) & ~frozen_joints
        # compliant pitch relaxes towards lying flat (on flat ground) at the restoring rate
        qd[comp, PITCH] = _clip(-q_prev[comp, PITCH] / jc.compliant_restore_time_s * 4.0,
                                  -jc.max_rate_rad_s, jc.max_rate_rad_s)
        qd[comp, YAW] = 0.0  # solved below
        qd[frozen_joints] = 0.0
        q = self.clip_limits(q_prev + qd * dt)
        # 3. support of the new shape
        sup = self._support(q)
        # 4. wishes and weights
        tr = self.terrain
        p2 = sup.positions_b[:, :2]
        ax = sup.axes_2d
        nrm = np.stack([-ax[:, 1], ax[:, 0]], -1)
        load = sup.contact * sup.footprint
        w = self.w
        h = self.geometry.handedness
        desired_axial = tr.nut_efficiency * h * w * self._lever_lead
        traction, leverage = self._traction_leverage(p2, nrm, w, sup.contact)
        desired_normal = -w * tr.rolling_radius_m * tr.wheel_share * traction * leverage
        weight_a = tr.axial_weight * load
        weight_n = tr.normal_weight * load
        # joint Jacobian (planar, B frame): a yaw rate at joint k swings the segments behind it about the joint
        r = p2[:, None, :] - sup.joints_b[None, :, :2]  # (n, n-1, 2)
        yaw_axis_z = sup.rotations_b[1:, 2, 2]  # up-component of each joint's yaw axis (tail-side z)
        jac = np.empty((self.n, 2, self.n - 1))
        jac[:, 0, :] = r[..., 1] * yaw_axis_z
        jac[:, 1, :] = -r[..., 0] * yaw_axis_z
        jac *= self._mask_tail[:, None, :]
        actuated_yaw = np.where(comp, 0.0, qd[:, YAW])
        restore = np.where(comp, -q_prev[:, YAW] / jc.compliant_restore_time_s, 0.0)
        base = jac @ (actuated_yaw + restore)  # (n, 2)
        idx = np.flatnonzero(comp)
        extra = jac[:, :, idx] if idx.size else None
        total = float((weight_a + weight_n).sum())
        damping = jc.compliant_damping * max(total, 1e-9) * self.geometry.half_pitch_m**2
        # 5. solve
        sol = solve_planar_twist(
            p2, ax, desired_axial, desired_normal, weight_a, weight_n,
            base_velocities=base, extra_jacobian=extra, extra_damping=damping,
        )
        twist = sol.twist if total > 0 else np.zeros(3)
        if idx.size:
            rates = restore[idx] + (sol.extra_rates if total > 0 else 0.0)
            qd[idx, YAW] = _clip(rates, -jc.max_rate_rad_s, jc.max_rate_rad_s)
            q[idx, YAW] = q_prev[idx, YAW] + qd[idx, YAW] * dt
            q = self.clip_limits(q)
        # 6. integrate the world pose (midpoint heading)
        x, y, psi = self.pose
        mid = psi + 0.5 * twist[2] * dt
        c, s = math.cos(mid), math.sin(mid)
        self.pose = np.array([x + (c * twist[0] - s * twist[1]) * dt, y + (s * twist[0] + c * twist[1]) * dt,
                              psi + twist[2] * dt])
        self.twist = np.asarray(twist, dtype=float)
        self.joint_accel = (qd - qd_prev) / dt
        self.qd = (q - q_prev) / dt
        self.q = q
        self.support = sup
        self._world = None
        vel = sol.segment_velocities
        va = (vel * ax).sum(-1)
        vn = (vel * nrm).sum(-1)
        self.forces = Forces(vel, va - desired_axial, vn - desired_normal, load, traction, leverage)

    # ------------------------------------------------------------------------------------------- pieces
    def _traction_leverage(
        self, p2: np.ndarray, nrm: np.ndarray, w: np.ndarray, contact: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Traction ``tau`` and leverage ``lambda`` per segment (module docstring, step 4), each ``(n,)``."""
        tr = self.terrain
        n = self.n
        drive = -w[:, None] * nrm  # rolling drive directions (unnormalised)
        mag = np.hypot(drive[:, 0], drive[:, 1])
        unit = drive / np.maximum(mag, 1e-12)[:, None]
        cos_next = (unit[:-1] * unit[1:]).sum(-1)  # (n-1,) between i and i+1
        # a weakly spinning neighbour fights (or locks) in proportion to its share of the pair's drive
        share_next = np.minimum(mag[:-1], mag[1:]) / np.maximum(np.maximum(mag[:-1], mag[1:]), 1e-12)
        lw = (contact[:-1] & contact[1:]).astype(float)  # both touch
        co = lw * (cos_next > 0.0)  # co-rolling pairs: they fight through the angle between their drives
        fight_pair = co * (1.0 - cos_next) * share_next
        fight_sum = np.zeros(n)
        co_count = np.zeros(n)
        fight_sum[:-1] += fight_pair
        fight_sum[1:] += fight_pair
        co_count[:-1] += co
        co_count[1:] += co
        fight = fight_sum / np.maximum(co_count, 1.0)
        traction = (1.0 - tr.base_slip) * _clip(1.0 - tr.fight_gain * fight**tr.fight_exponent, 0.0, 1.0)
        if tr.propellable:
            # where the thread engages the medium, neighbours rolling against each other (drives more than
            # 90 deg apart: tunneling's counter-rotating screws) lock each other's rolling (Sec. III-A)
            lock_pair = lw * (cos_next <= 0.0) * share_next
            lock = np.zeros(n)
            lock[:-1] = np.maximum(lock[:-1], lock_pair)
            lock[1:] = np.maximum(lock[1:], lock_pair)
            traction = traction * (1.0 - lock)
        count = np.zeros(n)
        count[:-1] += lw
        count[1:] += lw
        # lever arm: distance of the touching neighbours' centres from the segment's axis line
        diff = p2[1:] - p2[:-1]  # (n-1, 2) from i to i+1
        arm_sum = np.zeros(n)
        arm_sum[:-1] += lw * np.abs((nrm[:-1] * diff).sum(-1))
        arm_sum[1:] += lw * np.abs((nrm[1:] * diff).sum(-1))
        arm = arm_sum / np.maximum(count, 1.0)
        need = tr.rolling_resistance * tr.rolling_radius_m
        leverage = _clip((arm / need - 1.0) / self.config.leverage_band, 0.0, 1.0) if need > 0 else np.ones(n)
        return traction, leverage

    def _support(self, q: np.ndarray) -> Support:
        """Ground support and the level frame ``B`` for joint angles ``q`` (module docstring, step 3)."""
        poses = forward_kinematics(q, self.geometry.half_pitch_m)
        pos_h = poses.segment_positions
        rot_h = poses.segment_rotations
        ups = rot_h[:, :, 2]  # (n, 3) segment z axes in H
        tol = self.config.contact_tolerance_m
        contact = np.ones(self.n, dtype=bool)
        if np.all(q[:, PITCH] == 0.0):  # a planar shape lies flat: every segment touches, normal = head z
            normal = np.array([0.0, 0.0, 1.0])
        else:
            normal = self._normal_h
            for _ in range(2):
                m = ups[contact].sum(0)
                norm = math.sqrt(float(m @ m))
                normal = m / norm if norm > 1e-9 else normal
                heights = pos_h @ normal
                contact = heights - heights.min() < tol
        self._normal_h = normal
        ex = np.array([1.0, 0.0, 0.0])
        xb = ex - normal[0] * normal
        nx = math.sqrt(float(xb @ xb))
        xb = xb / nx if nx > 1e-6 else _cross(np.array([0.0, 1.0, 0.0]), normal)
        yb = _cross(normal, xb)
        rot_b_h = np.stack([xb, yb, normal])  # rows: B axes in H, so R_B_H maps H vectors into B
        pos_b = pos_h @ rot_b_h.T
        rot_b = rot_b_h @ rot_h
        heights = pos_b[:, 2]
        rest = self.geometry.blade_tip_radius_m if self.config.rest_on_blades else self.geometry.screw_radius_m
        height_head = rest - float(heights.min())
        axes3 = rot_b[:, :, 0]
        horiz = np.hypot(axes3[:, 0], axes3[:, 1])
        axes2 = axes3[:, :2] / np.maximum(horiz, 1e-9)[:, None]
        joints_b = poses.joint_positions @ rot_b_h.T
        return Support(contact, pos_b, rot_b, rot_b_h, height_head, axes2, horiz, joints_b)

    # ------------------------------------------------------------------------------------------- outputs
    def world_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """``(positions (n, 3), rotations (n, 3, 3))`` of the segments in the world frame (cached per step)."""
        if self._world is not None:
            return self._world
        x, y, psi = self.pose
        c, s = math.cos(psi), math.sin(psi)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        sup = self.support
        pos = sup.positions_b @ rz.T
        pos[:, 0] += x
        pos[:, 1] += y
        pos[:, 2] += sup.height_head_m
        self._world = (pos, rz @ sup.rotations_b)
        return self._world

    def gravity_torques(self) -> np.ndarray:
        """``(n - 1, 2)`` torque each joint axis holds against gravity, N m (``[pitch, yaw]``).

        A side of a joint with no segment on the ground hangs from the joint (cantilever): the joint holds the
        moment of that side's weight. When both sides touch, the ground carries the weight (torque 0).
        """
        sup = self.support
        n = self.n
        if sup.contact.all():
            return np.zeros((n - 1, 2))
        m_seg = self.geometry.mass_kg / n  # Table I: 6.1 kg over n segments
        pos = sup.positions_b
        joints = sup.joints_b
        head_side = ~self._mask_tail.T  # (n-1, n): segment i on the head side of joint k
        contact = sup.contact
        head_free = ~(head_side & contact).any(1)
        tail_free = ~(~head_side & contact).any(1)
        r = pos[None, :, :] - joints[:, None, :]  # (n-1, n, 3)
        # moment of weight (0, 0, -m g) at r: (-r_y m g, r_x m g, 0)
        mx = -r[..., 1] * m_seg * GRAVITY_M_S2
        my = r[..., 0] * m_seg * GRAVITY_M_S2
        hang = (head_side & head_free[:, None]) | (~head_side & tail_free[:, None])
        moment = np.stack([(mx * hang).sum(1), (my * hang).sum(1), np.zeros(n - 1)], -1)  # (n-1, 3)
        rot_tail = sup.rotations_b[1:]  # joint frames oriented as the tail-side segment
        yaw = self.q[:, YAW]
        pitch_axis_tail = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], -1)
        pitch_axis = np.einsum("kij,kj->ki", rot_tail, pitch_axis_tail)
        yaw_axis = rot_tail[:, :, 2]
        return np.stack([(moment * pitch_axis).sum(-1), (moment * yaw_axis).sum(-1)], -1)
