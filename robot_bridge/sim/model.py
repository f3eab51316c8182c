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


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


_UP = _readonly(np.array([0.0, 0.0, 1.0]))
_EYE3 = _readonly(np.eye(3))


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
        # constants of the step (precomputed: each small numpy call costs about a microsecond)
        self._mask_tail_f = self._mask_tail.astype(float)
        self._head_side = ~self._mask_tail.T  # (n-1, n): segment i on the head side of joint k
        self._joint_index = np.arange(n - 1)
        self._all_touch = _readonly(np.ones(n, dtype=bool))
        self._normal_sign = np.array([-1.0, 1.0])  # (a_x, a_y)[::-1] * this = normal (-a_y, a_x)
        self._jac_sign = np.array([1.0, -1.0])[None, :, None]
        m_seg = geometry.mass_kg / n
        self._weight_coef = np.array([-m_seg, m_seg])[:, None, None]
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
        frozen_joints: np.ndarray | None = None,
    ) -> None:
        """Advance the body by ``dt`` seconds.

        Args:
            dt: time step, s (> 0).
            joint_targets: ``(n - 1, 2)`` target deflections, rad (clipped to the robot's range).
            compliant: ``(n - 1,)`` bool, back-drivable joints (both axes).
            screw_targets: ``(n,)`` shell speed targets, rad/s.
            frozen_joints: ``(n - 1,)`` bool, joints that cannot move at all (stuck); ``None`` when none are.

        Cost: one step is a few hundred tiny numpy calls, so the code below counts calls (fused expressions,
        Python floats for scalars, fast paths when no joint is compliant or stuck); the arithmetic is unchanged.
        """
        cfg = self.config
        jc = cfg.joint
        vmax = jc.max_rate_rad_s
        # 1. screws
        a_s = cfg.screw.max_accel_rad_s2 * dt
        w_prev = self.w
        w = w_prev + _clip(screw_targets - w_prev, -a_s, a_s)
        self.w = w
        # 2. joints (per axis)
        q_prev, qd_prev = self.q, self.qd
        target = self.clip_limits(np.asarray(joint_targets, dtype=float))
        err = target - q_prev
        v_des = _clip(jc.position_gain_1_s * err, -vmax, vmax)
        # stop at the target without overshoot: the fastest rate from which decelerating by a*dt per step still
        # stops within |err| (discrete braking distance v^2 / 2a + v dt / 2)
        half = 0.5 * jc.max_accel_rad_s2 * dt
        brake = np.sqrt(half * half + 2.0 * jc.max_accel_rad_s2 * np.abs(err)) - half
        v_des = _clip(v_des, -brake, brake)
        a_j = jc.max_accel_rad_s2 * dt
        qd = qd_prev + _clip(v_des - qd_prev, -a_j, a_j)
        comp = np.asarray(compliant, dtype=bool)
        frozen_any = frozen_joints is not None and bool(frozen_joints.any())
        if frozen_any:
            comp = comp & ~frozen_joints
        idx = comp.nonzero()[0]
        comp_any = idx.size > 0
        if comp_any:
            # compliant pitch relaxes towards lying flat (on flat ground) at the restoring rate
            qd[idx, PITCH] = _clip(-q_prev[idx, PITCH] / jc.compliant_restore_time_s * 4.0, -vmax, vmax)
            qd[idx, YAW] = 0.0  # solved below
        if frozen_any:
            qd[frozen_joints] = 0.0
        q = self.clip_limits(q_prev + qd * dt)
        # 3. support of the new shape
        sup = self._support(q)
        # 4. wishes and weights
        tr = self.terrain
        n = self.n
        p2 = sup.positions_b[:, :2]
        ax = sup.axes_2d
        frame = np.empty((2, n, 2))  # [axes; normals] of the segments in B
        frame[0] = ax
        nrm = np.multiply(ax[:, ::-1], self._normal_sign, out=frame[1])  # (-a_y, a_x)
        load = sup.contact * sup.footprint
        desired = np.empty((2, n))  # [axial; normal] wishes
        desired_axial = np.multiply(tr.nut_efficiency * self.geometry.handedness * w, self._lever_lead,
                                    out=desired[0])
        traction, leverage = self._traction_leverage(p2, nrm, w, sup.contact)
        desired_normal = np.multiply(-w * tr.rolling_radius_m * tr.wheel_share * traction, leverage, out=desired[1])
        weight_a = tr.axial_weight * load
        weight_n = tr.normal_weight * load
        # joint Jacobian (planar, B frame): a yaw rate at joint k swings the segments behind it about the joint;
        # jac[i, :, k] = (r_y, -r_x) * z_k for r = centre i - joint k, z_k the up-component of joint k's yaw axis
        # (tail-side z), zero for the segments ahead of the joint
        r = p2[:, :, None] - sup.joints_b[:, :2].T[None]  # (n, 2, n-1)
        yaw_z = self._mask_tail_f * sup.rotations_b[1:, 2, 2]  # (n, n-1)
        jac = r[:, ::-1, :] * (yaw_z[:, None, :] * self._jac_sign)
        yaw_rates = qd[:, YAW]
        if comp_any:
            restore = -q_prev[idx, YAW] / jc.compliant_restore_time_s
            yaw_rates = yaw_rates.copy()
            yaw_rates[idx] = restore
            extra = jac[:, :, idx]
        else:
            extra = None
        base = jac @ yaw_rates  # (n, 2)
        total = float(np.add.reduce(weight_a + weight_n))
        damping = jc.compliant_damping * max(total, 1e-9) * self.geometry.half_pitch_m**2
        # 5. solve
        sol = solve_planar_twist(
            p2, ax, desired_axial, desired_normal, weight_a, weight_n,
            base_velocities=base, extra_jacobian=extra, extra_damping=damping,
        )
        if total > 0:
            tx, ty, tw = sol.twist.tolist()
        else:
            tx = ty = tw = 0.0
        if comp_any:
            rates = restore + sol.extra_rates if total > 0 else restore + 0.0
            qd[idx, YAW] = rates = _clip(rates, -vmax, vmax)
            q[idx, YAW] = q_prev[idx, YAW] + rates * dt
            q = self.clip_limits(q)
        # 6. integrate the world pose (midpoint heading)
        x, y, psi = self.pose.tolist()
        mid = psi + 0.5 * tw * dt
        c, s = math.cos(mid), math.sin(mid)
        self.pose = np.array([x + (c * tx - s * ty) * dt, y + (s * tx + c * ty) * dt, psi + tw * dt])
        self.twist = np.array([tx, ty, tw])
        self.joint_accel = (qd - qd_prev) / dt
        self.qd = (q - q_prev) / dt
        self.q = q
        self.support = sup
        self._world = None
        vel = sol.segment_velocities
        error = np.add.reduce(vel * frame, -1) - desired  # (2, n): achieved minus wished, [axial; normal]
        self.forces = Forces(vel, error[0], error[1], load, traction, leverage)

    # ------------------------------------------------------------------------------------------- pieces
    def _traction_leverage(
        self, p2: np.ndarray, nrm: np.ndarray, w: np.ndarray, contact: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Traction ``tau`` and leverage ``lambda`` per segment (module docstring, step 4), each ``(n,)``.

        Pair quantities (segments ``i`` and ``i + 1``) are summed onto both segments through zero-padded rows:
        with ``pad = [0, pair, 0]``, ``pad[:-1] + pad[1:]`` is ``pair[i - 1] + pair[i]``.
        """
        tr = self.terrain
        n = self.n
        drive = -w[:, None] * nrm  # rolling drive directions (unnormalised)
        mag = np.hypot(drive[:, 0], drive[:, 1])
        unit = drive / np.maximum(mag, 1e-12)[:, None]
        cos_next = np.add.reduce(unit[:-1] * unit[1:], -1)  # (n-1,) between i and i+1
        # a weakly spinning neighbour fights (or locks) in proportion to its share of the pair's drive
        m0, m1 = mag[:-1], mag[1:]
        share_next = np.minimum(m0, m1) / np.maximum(np.maximum(m0, m1), 1e-12)
        pad = np.zeros((4, n + 1))  # rows: fight, co-rolling count, touching-neighbour count, lock
        lw = pad[2, 1:n]
        np.logical_and(contact[:-1], contact[1:], out=lw, casting="unsafe")  # both touch (0/1)
        co = np.multiply(lw, cos_next > 0.0, out=pad[1, 1:n])  # co-rolling pairs fight through their angle
        np.multiply(co * (1.0 - cos_next), share_next, out=pad[0, 1:n])
        sums = pad[:3, :-1] + pad[:3, 1:]  # (3, n) fight_sum, co_count, count
        fight = sums[0] / np.maximum(sums[1], 1.0)
        traction = (1.0 - tr.base_slip) * _clip(1.0 - tr.fight_gain * fight**tr.fight_exponent, 0.0, 1.0)
        if tr.propellable:
            # where the thread engages the medium, neighbours rolling against each other (drives more than
            # 90 deg apart: tunneling's counter-rotating screws) lock each other's rolling (Sec. III-A)
            lock_pad = pad[3]
            np.multiply(lw * (cos_next <= 0.0), share_next, out=lock_pad[1:n])
            traction = traction * (1.0 - np.maximum(lock_pad[:-1], lock_pad[1:]))
        # lever arm: distance of the touching neighbours' centres from the segment's axis line
        diff = p2[1:] - p2[:-1]  # (n-1, 2) from i to i+1
        prods = np.empty((2, n - 1, 2))
        np.multiply(nrm[:-1], diff, out=prods[0])
        np.multiply(nrm[1:], diff, out=prods[1])
        arms = lw * np.abs(np.add.reduce(prods, -1))  # (2, n-1): seen from i, seen from i+1
        arm_pad = np.zeros((2, n))
        arm_pad[0, :-1] = arms[0]
        arm_pad[1, 1:] = arms[1]
        arm = (arm_pad[0] + arm_pad[1]) / np.maximum(sums[2], 1.0)
        need = tr.rolling_resistance * tr.rolling_radius_m
        leverage = _clip((arm / need - 1.0) / self.config.leverage_band, 0.0, 1.0) if need > 0 else np.ones(n)
        return traction, leverage

    def _support(self, q: np.ndarray) -> Support:
        """Ground support and the level frame ``B`` for joint angles ``q`` (module docstring, step 3).

        The one forward kinematics of the step; its results (in ``B``) serve the contact, the solve, the sensors
        and the gravity torques.
        """
        poses = forward_kinematics(q, self.geometry.half_pitch_m)
        pos_h = poses.segment_positions
        rot_h = poses.segment_rotations
        if not q[:, PITCH].any():  # a planar shape lies flat: every segment touches, normal = head z, B = H
            contact = self._all_touch
            self._normal_h = _UP
            pos_b, rot_b, joints_b, rot_b_h = pos_h, rot_h, poses.joint_positions, _EYE3
        else:
            ups = rot_h[:, :, 2]  # (n, 3) segment z axes in H
            tol = self.config.contact_tolerance_m
            normal = self._normal_h
            contact = self._all_touch
            for _ in range(2):
                m = np.add.reduce(ups if contact is self._all_touch else ups[contact], 0)
                norm = math.sqrt(float(m @ m))
                normal = m / norm if norm > 1e-9 else normal
                heights = pos_h @ normal
                contact = heights - np.minimum.reduce(heights) < tol
            self._normal_h = normal
            n0, n1, n2 = normal.tolist()
            xb = (1.0 - n0 * n0, -n0 * n1, -n0 * n2)
            nx = math.sqrt(xb[0] * xb[0] + xb[1] * xb[1] + xb[2] * xb[2])
            # (head axis along the normal: use y x normal)
            xb = (xb[0] / nx, xb[1] / nx, xb[2] / nx) if nx > 1e-6 else (n2, 0.0, -n0)
            yb = (n1 * xb[2] - n2 * xb[1], n2 * xb[0] - n0 * xb[2], n0 * xb[1] - n1 * xb[0])
            rot_b_h = np.array([xb, yb, (n0, n1, n2)])  # rows: B axes in H, so R_B_H maps H vectors into B
            rot_b_h_t = rot_b_h.T
            pos_b = pos_h @ rot_b_h_t
            rot_b = rot_b_h @ rot_h
            joints_b = poses.joint_positions @ rot_b_h_t
        rest = self.geometry.blade_tip_radius_m if self.config.rest_on_blades else self.geometry.screw_radius_m
        height_head = rest - float(np.minimum.reduce(pos_b[:, 2]))
        axes3 = rot_b[:, :, 0]
        horiz = np.hypot(axes3[:, 0], axes3[:, 1])
        axes2 = axes3[:, :2] / np.maximum(horiz, 1e-9)[:, None]
        return Support(contact, pos_b, rot_b, rot_b_h, height_head, axes2, horiz, joints_b)

    # ------------------------------------------------------------------------------------------- outputs
    def world_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """``(positions (n, 3), rotations (n, 3, 3))`` of the segments in the world frame (cached per step)."""
        if self._world is not None:
            return self._world
        x, y, psi = self.pose.tolist()
        c, s = math.cos(psi), math.sin(psi)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        sup = self.support
        pos = sup.positions_b @ rz.T
        pos += np.array([x, y, sup.height_head_m])
        self._world = (pos, rz @ sup.rotations_b)
        return self._world

    def gravity_torques(self) -> np.ndarray:
        """``(n - 1, 2)`` torque each joint axis holds against gravity, N m (``[pitch, yaw]``).

        A side of a joint with no segment on the ground hangs from the joint (cantilever): the joint holds the
        moment of that side's weight. When both sides touch, the ground carries the weight (torque 0).
        """
        sup = self.support
        n = self.n
        contact = sup.contact
        if contact is self._all_touch or contact.all():
            return np.zeros((n - 1, 2))
        touching = contact.nonzero()[0]
        # the head side of joint k (segments 0..k) is free for k < first touching segment, the tail side
        # (k+1..n-1) for k >= the last one
        k = self._joint_index
        hang = np.where(self._head_side, (k < touching[0])[:, None], (k >= touching[-1])[:, None])  # (n-1, n)
        r = sup.positions_b[:, :2].T[:, None, :] - sup.joints_b[:, :2].T[:, :, None]  # (2, n-1, n) x, y
        # moment of weight (0, 0, -m g) at r: (-r_y m g, r_x m g, 0); m = 6.1 kg / n (Table I)
        weight = r[::-1] * self._weight_coef * GRAVITY_M_S2
        moment = np.add.reduce(weight * hang, -1).T  # (n-1, 2) x, y (z is 0)
        rot_tail = sup.rotations_b[1:]  # joint frames oriented as the tail-side segment
        yaw = self.q[:, YAW]
        axes = np.empty((n - 1, 2, 2))  # rows: (x, y) of the pitch axis Rtail (-sin yaw, cos yaw, 0), yaw axis
        pitch_tail = np.zeros((n - 1, 3))
        pitch_tail[:, 0] = -np.sin(yaw)
        pitch_tail[:, 1] = np.cos(yaw)
        axes[:, 0] = np.einsum("kij,kj->ki", rot_tail, pitch_tail)[:, :2]
        axes[:, 1] = rot_tail[:, :2, 2]
        return np.add.reduce(axes * moment[:, None, :], -1)
