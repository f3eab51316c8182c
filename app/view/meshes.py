"""Meshes of the 3D view, generated with trimesh from the robot description.

Every mesh is built in the frame it is drawn in (metres):

* screw body, U-joint half and head camera: the segment frame ``S_i`` of :mod:`kinematics.conventions`, ``+x``
  along the body towards the head, the body's centre at the origin;
* joint-limit cone: the U-joint frame (oriented as the tail-side segment, apex at the joint centre), ``+x`` the
  straight joint direction.

The screw's helical blades follow the thread the kinematics assumes: a blade of handedness ``h`` at material
angle ``phi`` (right-hand rule about ``+x``) sits at axial position ``x = h * lead * phi / (2 pi)`` (plus one offset
per start), so a right-handed blade advances along ``+x`` as ``phi`` grows, and its helix angle measured from the
cross-section plane is ``atan(lead / (2 pi r))`` at radius ``r`` (22 deg at the shell on the prototype).

Every mesh returned here is watertight: the screw is the shell cylinder plus one closed swept solid per blade
start (their volumes overlap a little at the blade root, which keeps the blades attached when drawn).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import trimesh

from kinematics import SnakeGeometry

BLADE_ROOT_EMBED = 0.97
"""Blade roots start at this fraction of the shell radius, so the blade solid overlaps the shell (no gap)."""
BLADE_ROOT_THICKNESS_M = 0.008
"""Axial thickness of a blade at its root, metres (drawing only)."""
BLADE_TIP_THICKNESS_M = 0.004
"""Axial thickness of a blade at its tip, metres (drawing only)."""


def helix_axial_position(phi: npt.ArrayLike, lead_m: float, handedness: int, start_offset_m: float = 0.0) -> np.ndarray:
    """Axial position ``x`` (metres, segment frame) of a blade's centre line at material angle ``phi`` (rad).

    ``x = handedness * lead * phi / (2 pi) + start_offset``: a right-handed (``+1``) thread advances ``+x`` when
    ``phi`` grows about ``+x``.
    """
    return handedness * lead_m * np.asarray(phi, dtype=float) / (2.0 * math.pi) + start_offset_m


def _swept_blade(
    r_root: float,
    r_tip: float,
    lead_m: float,
    handedness: int,
    x_min: float,
    x_max: float,
    start_offset_m: float,
    steps_per_turn: int,
) -> trimesh.Trimesh:
    """One closed helical blade: a trapezoid (root wide, tip narrow) swept along the helix between two x bounds."""
    half_root, half_tip = BLADE_ROOT_THICKNESS_M / 2.0, BLADE_TIP_THICKNESS_M / 2.0
    # The centre line must keep the whole cross-section inside [x_min, x_max].
    lo, hi = x_min + half_root, x_max - half_root
    # phi range where the centre line is within [lo, hi]: x = h*lead*phi/2pi + off.
    phi_a = (lo - start_offset_m) * 2.0 * math.pi / (handedness * lead_m)
    phi_b = (hi - start_offset_m) * 2.0 * math.pi / (handedness * lead_m)
    phi0, phi1 = min(phi_a, phi_b), max(phi_a, phi_b)
    steps = max(8, math.ceil((phi1 - phi0) / (2.0 * math.pi) * steps_per_turn))
    phi = np.linspace(phi0, phi1, steps + 1)
    xc = helix_axial_position(phi, lead_m, handedness, start_offset_m)
    c, s = np.cos(phi), np.sin(phi)
    # Cross-section corners (radius, axial offset), counter-clockwise in the (x, r) half-plane.
    profile = [(r_root, -half_root), (r_root, half_root), (r_tip, half_tip), (r_tip, -half_tip)]
    verts = np.empty((steps + 1, 4, 3))
    for j, (r, dx) in enumerate(profile):
        verts[:, j, 0] = xc + dx
        verts[:, j, 1] = r * c
        verts[:, j, 2] = r * s
    v = verts.reshape(-1, 3)
    faces = []
    for i in range(steps):
        for j in range(4):
            a, b = i * 4 + j, i * 4 + (j + 1) % 4
            a2, b2 = a + 4, b + 4
            faces.append((a, b, b2))
            faces.append((a, b2, a2))
    last = steps * 4
    faces.append((0, 2, 1))
    faces.append((0, 3, 2))
    faces.append((last, last + 1, last + 2))
    faces.append((last, last + 2, last + 3))
    mesh = trimesh.Trimesh(vertices=v, faces=np.asarray(faces), process=False)
    trimesh.repair.fix_normals(mesh)
    return mesh


def screw_body_mesh(
    geometry: SnakeGeometry,
    handedness: int,
    *,
    shell_sections: int = 48,
    steps_per_turn: int = 40,
) -> trimesh.Trimesh:
    """A screw body: the shell cylinder (diameter ``2 * screw_radius_m``) with ``screw_starts`` helical blades.

    Args:
        geometry: the robot description (``screw_radius_m``, ``blade_tip_radius_m``, ``screw_lead_m``,
            ``screw_starts``, ``body_length_m``).
        handedness: ``+1`` right-handed thread, ``-1`` left-handed.
        shell_sections: facets around the shell.
        steps_per_turn: sweep steps per blade revolution.

    Returns:
        A watertight mesh in the segment frame (axis ``+x``, centred), metres.
    """
    if handedness not in (1, -1):
        raise ValueError(f"handedness must be +1 or -1, got {handedness!r}")
    r_s, r_t, lead = geometry.screw_radius_m, geometry.blade_tip_radius_m, geometry.screw_lead_m
    half = geometry.body_length_m / 2.0
    shell = trimesh.creation.cylinder(radius=r_s, height=2 * half, sections=shell_sections)
    shell.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))  # z axis -> x axis
    parts = [shell]
    starts = geometry.screw_starts
    for k in range(starts):
        offset = k * lead / starts  # starts evenly spaced by lead / starts along x (= 2 pi / starts in phi)
        parts.append(_swept_blade(r_s * BLADE_ROOT_EMBED, r_t, lead, handedness, -half, half, offset, steps_per_turn))
    return trimesh.util.concatenate(parts)


def blade_vertex_mask(mesh: trimesh.Trimesh, geometry: SnakeGeometry) -> np.ndarray:
    """``(V,)`` bool: vertices of a screw mesh that belong to the blades (radius beyond the shell)."""
    r = np.hypot(mesh.vertices[:, 1], mesh.vertices[:, 2])
    return r > geometry.screw_radius_m * (BLADE_ROOT_EMBED - 0.001) + 1e-9


def ujoint_half_mesh(geometry: SnakeGeometry, side: int) -> trimesh.Trimesh:
    """Half of a U-joint, drawn in the frame of the segment it is fixed to.

    The tail-side half (``side=+1``, a child of segment ``k + 1``) reaches from the body's front end to the joint
    centre at ``(+l, 0, 0)`` and carries the cross (a sphere at the centre); the head-side half (``side=-1``, a
    child of segment ``k``) reaches from its rear end to ``(-l, 0, 0)``.

    Returns:
        A watertight mesh (a yoke cylinder, plus the cross sphere on the tail side), metres.
    """
    if side not in (1, -1):
        raise ValueError(f"side must be +1 (tail-side half) or -1 (head-side half), got {side!r}")
    l = geometry.half_pitch_m
    start = geometry.body_length_m / 2.0
    length = max(l - start, 1e-3)
    radius = 0.6 * geometry.screw_radius_m
    yoke = trimesh.creation.cylinder(radius=radius, height=length, sections=24)
    yoke.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    yoke.apply_translation([side * (start + length / 2.0), 0.0, 0.0])
    parts = [yoke]
    if side == 1:
        cross = trimesh.creation.icosphere(subdivisions=2, radius=0.75 * geometry.screw_radius_m)
        cross.apply_translation([l, 0.0, 0.0])
        parts.append(cross)
    return trimesh.util.concatenate(parts)


def head_camera_mesh(geometry: SnakeGeometry) -> trimesh.Trimesh:
    """The head's camera housing: a short box with a lens cylinder, in the head frame at the body's front end."""
    front = geometry.body_length_m / 2.0
    size = 0.9 * geometry.screw_radius_m
    housing = trimesh.creation.box(extents=[0.04, size, 0.7 * size])
    housing.apply_translation([front + 0.02, 0.0, 0.0])
    lens = trimesh.creation.cylinder(radius=0.25 * size, height=0.02, sections=24)
    lens.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    lens.apply_translation([front + 0.05, 0.0, 0.0])
    return trimesh.util.concatenate([housing, lens])


def head_camera_offset_m(geometry: SnakeGeometry) -> np.ndarray:
    """``(3,)`` position of the camera's lens in the head frame, metres (the head-camera viewpoint)."""
    return np.array([geometry.body_length_m / 2.0 + 0.06, 0.0, 0.0])


def limit_cone_mesh(boundary_directions: npt.ArrayLike, length_m: float) -> trimesh.Trimesh:
    """A closed cone with its apex at the origin and its rim at ``length_m`` along each boundary direction.

    Args:
        boundary_directions: ``(k, 3)`` unit head-side axes on the limit boundary in the U-joint frame
            (``JointLimitSet.boundary_directions``), ordered around the boundary.
        length_m: slant length of the cone, metres.

    Returns:
        A watertight mesh: the fan of side triangles plus a cap through the rim's centroid.
    """
    d = np.asarray(boundary_directions, dtype=float)
    if d.ndim != 2 or d.shape[1] != 3 or d.shape[0] < 3:
        raise ValueError(f"boundary_directions must have shape (k >= 3, 3), got {d.shape}")
    rim = length_m * d / np.linalg.norm(d, axis=1, keepdims=True)
    k = rim.shape[0]
    verts = np.vstack([np.zeros((1, 3)), rim, rim.mean(axis=0, keepdims=True)])
    apex, cap = 0, k + 1
    faces = []
    for i in range(k):
        a, b = 1 + i, 1 + (i + 1) % k
        faces.append((apex, a, b))
        faces.append((cap, b, a))
    mesh = trimesh.Trimesh(vertices=verts, faces=np.asarray(faces), process=False)
    trimesh.repair.fix_normals(mesh)
    return mesh


def ray_mesh(length_m: float, radius_m: float) -> trimesh.Trimesh:
    """A thin closed cylinder from the origin along ``+x`` (the joint-direction ray), metres."""
    ray = trimesh.creation.cylinder(radius=radius_m, height=length_m, sections=12)
    ray.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    ray.apply_translation([length_m / 2.0, 0.0, 0.0])
    return ray


def unit_circle_segments(samples: int = 96) -> np.ndarray:
    """``(samples, 2, 3)`` line segments of the unit circle in the ``z = 0`` plane (scaled to a radius by the node)."""
    t = np.linspace(0.0, 2.0 * math.pi, samples + 1)
    pts = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], -1)
    return np.stack([pts[:-1], pts[1:]], axis=1)
