"""The planar resistive solve shared by motion prediction and the simulator.

A snake lying on the ground moves as a rigid planar body (plus whatever its joints do). Each segment in contact
would like to move at some velocity along its own axis (``a``, a screw gripping like a nut) and along its normal
(``n``, a screw rolling like a wheel), and resists deviations from those wishes with a stiffness per direction.
With quasi-static motion (no inertia; the paper's model is kinematic) the body twist that balances all these
resistances is the weighted least-squares solution

    minimise  sum_i  w_a,i (a_i . v_i - d_a,i)^2  +  w_n,i (n_i . v_i - d_n,i)^2
    with      v_i = [vx - wz y_i,  vy + wz x_i] + b_i + J_i qdot

over the twist ``(vx, vy, wz)`` of the frame the positions are expressed in, and optionally over extra
generalised rates ``qdot`` (for example the rates of back-drivable joints) whose effect on each segment's
velocity is the Jacobian column ``J_i``. ``b_i`` is a known velocity (for example what actuated joints impose).

The paper's constraints are the limits of this model: tunneling's ``v_r = 0`` is a large normal weight, the
M-configuration's free axial sliding is a small axial weight. When the wishes are consistent (equal joint angles
and equal axial pushes, or the paper's M-configuration screw ratios) the solution satisfies them exactly and the
weights do not matter, which is why the closed forms come out of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class TwistSolution:
    """Result of :func:`solve_planar_twist`.

    Attributes:
        twist: ``(..., 3)`` ``(vx, vy, wz)``: velocity of the frame's origin (m/s) and yaw rate (rad/s).
        extra_rates: ``(..., k)`` solved generalised rates (empty when no Jacobian was given).
        segment_velocities: ``(..., n, 2)`` resulting planar velocity of each segment centre, m/s.
        residual: ``(...)`` weighted sum of squared residuals at the solution, (m/s)^2.
    """

    twist: np.ndarray
    extra_rates: np.ndarray
    segment_velocities: np.ndarray
    residual: np.ndarray


def solve_planar_twist(
    positions: npt.ArrayLike,
    axes: npt.ArrayLike,
    desired_axial: npt.ArrayLike,
    desired_normal: npt.ArrayLike,
    weight_axial: npt.ArrayLike,
    weight_normal: npt.ArrayLike,
    *,
    base_velocities: npt.ArrayLike | None = None,
    extra_jacobian: npt.ArrayLike | None = None,
    extra_damping: npt.ArrayLike | float = 0.0,
    regularization: float = 1e-9,
) -> TwistSolution:
    """Solve the weighted least-squares balance of segment resistances for a planar twist.

    Args:
        positions: ``(..., n, 2)`` segment centres in the solve frame, metres.
        axes: ``(..., n, 2)`` unit forward axes of the segments in the solve frame; the normal is the axis turned
            +90 deg (the segment's left).
        desired_axial: ``(..., n)`` wished velocity along each axis, m/s.
        desired_normal: ``(..., n)`` wished velocity along each normal, m/s.
        weight_axial: ``(..., n)`` non-negative resistance weight along the axis (0 for a lifted segment).
        weight_normal: ``(..., n)`` non-negative resistance weight along the normal.
        base_velocities: ``(..., n, 2)`` known extra velocity of each segment (e.g. from actuated joints), m/s.
        extra_jacobian: ``(..., n, 2, k)`` velocity of each segment per unit of each extra generalised rate.
        extra_damping: scalar or ``(..., k)`` penalty on each extra rate squared (a back-drivable joint's
            friction), in the same units as the weights times (m/s per unit rate)^2.
        regularization: relative Tikhonov term that keeps the solve defined when the resistances do not constrain
            every direction (for example a straight snake rolling like a wheel); it picks the smallest motion.

    Returns:
        A :class:`TwistSolution`.
    """
    p = np.asarray(positions, dtype=float)
    a = np.asarray(axes, dtype=float)
    n = p.shape[-2]
    batch = p.shape[:-2]
    jac = None if extra_jacobian is None else np.asarray(extra_jacobian, dtype=float)  # (..., n, 2, k)
    k = 0 if jac is None else jac.shape[-1]
    dim = 3 + k
    # A = [rows_a; rows_n]: the linear map from the unknowns to each segment's axial and normal velocity.
    # Filled in place with as few numpy calls as possible: for the small n of a snake each call costs more than
    # its arithmetic, so stacking is avoided and paired products share one broadcast multiply.
    rows = np.empty((*batch, 2 * n, dim))
    frame = rows.reshape(*batch, 2, n, dim)[..., :2]  # view: [axes; normals] of the segments, (..., 2, n, 2)
    frame[..., 0, :, :] = a
    np.multiply(a[..., ::-1], _NORMAL_SIGN, out=frame[..., 1, :, :])  # normal = (-a_y, a_x)
    normals = frame[..., 1, :, :]
    ap = a * p  # (a_x x, a_y y)
    aq = a * p[..., ::-1]  # (a_x y, a_y x)
    rows[..., :n, 2] = aq[..., 1] - aq[..., 0]  # a_y x - a_x y
    rows[..., n:, 2] = ap[..., 0] + ap[..., 1]  # a_x x + a_y y
    if jac is not None:
        along_jac = a[..., :, :, None] * jac  # (..., n, 2, k)
        rows[..., :n, 3:] = along_jac[..., 0, :] + along_jac[..., 1, :]
        normal_jac = normals[..., :, :, None] * jac
        rows[..., n:, 3:] = normal_jac[..., 0, :] + normal_jac[..., 1, :]
    desired = np.empty((*batch, 2 * n))
    desired[..., :n] = desired_axial
    desired[..., n:] = desired_normal
    targets = desired
    if base_velocities is not None:
        b = np.asarray(base_velocities, dtype=float)
        # minus the known velocities' axial and normal components: frame . b per segment
        targets = desired - np.add.reduce(frame * b[..., None, :, :], -1).reshape(*batch, 2 * n)
    weights = np.empty((*batch, 2 * n))
    weights[..., :n] = weight_axial
    weights[..., n:] = weight_normal
    # Normal equations, (A^T W A + D + lambda I) u = A^T W d.
    weighted_t = np.swapaxes(rows * weights[..., None], -1, -2)  # (..., dim, 2n)
    lhs = weighted_t @ rows
    rhs = weighted_t @ targets[..., None]
    diagonal = lhs.reshape(*batch, dim * dim)[..., :: dim + 1]  # a writeable view of the diagonal
    if k:
        diagonal[..., 3:] += extra_damping
    scale = np.add.reduce(diagonal, -1) / dim
    if batch:
        diagonal += (regularization * np.maximum(scale, 1e-12))[..., None]
    else:
        diagonal += regularization * max(float(scale), 1e-12)
    u = _solve_3x3(lhs, rhs) if lhs.shape == (3, 3) else np.linalg.solve(lhs, rhs)
    # Velocities of the segments along (axial, normal) and back in the frame.
    along = (rows @ u)[..., 0]
    if base_velocities is not None:
        along = along + (desired - targets)
    va, vn = along[..., :n], along[..., n:]
    vel = a * va[..., None] + normals * vn[..., None]  # (a_x va - a_y vn, a_y va + a_x vn)
    error = along - desired
    residual = np.add.reduce(weights * error * error, -1)
    u = u[..., 0]
    return TwistSolution(twist=u[..., :3], extra_rates=u[..., 3:], segment_velocities=vel, residual=residual)


_NORMAL_SIGN = np.array([-1.0, 1.0])


def _solve_3x3(lhs: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Cramer's rule for one symmetric positive-definite 3x3 system: ``np.linalg.solve`` costs ~25 us here."""
    (a, b, c), (d, e, f), (g, h, i) = lhs.tolist()
    r0, r1, r2 = rhs[:, 0].tolist()
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b * co1 + c * co2
    x0 = (r0 * co0 + b * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det
    x1 = (a * (r1 * i - f * r2) + r0 * (f * g - d * i) + c * (d * r2 - r1 * g)) / det
    x2 = (a * (e * r2 - r1 * h) + b * (r1 * g - d * r2) + r0 * (d * h - e * g)) / det
    return np.array([[x0], [x1], [x2]])


def instantaneous_centre(
    twist: npt.ArrayLike, *, straight_radius_m: float = 1e4
) -> tuple[np.ndarray | None, float | None]:
    """Instantaneous centre of rotation and signed turning radius of a frame moving with ``twist``.

    Args:
        twist: ``(3,)`` ``(vx, vy, wz)`` of the frame's origin in the frame itself, m/s and rad/s.
        straight_radius_m: a radius beyond this counts as straight (``None``).

    Returns:
        ``(icr, radius)``: ``icr`` is ``(2,)`` in the same frame, ``(-vy / wz, vx / wz)``; ``radius`` is the
        distance from the origin to the centre, positive when the centre lies to the left (``+y``) of the origin.
        Both are ``None`` when the frame moves straight or not at all.
    """
    vx, vy, wz = (float(c) for c in np.asarray(twist, dtype=float))
    speed = float(np.hypot(vx, vy))
    if abs(wz) < 1e-12 or speed > straight_radius_m * abs(wz):
        return None, None
    icr = np.array([-vy / wz, vx / wz])
    radius = float(np.hypot(icr[0], icr[1]))
    if icr[1] < 0.0:
        radius = -radius
    return icr, radius
