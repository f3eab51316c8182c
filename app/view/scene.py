"""The 3D scene: builds every node once, then poses them from each snapshot.

Node names (world frame ``W``: ``z`` up, ground at ``z = 0``; metres):

==============================  ==============================================================================
``/ground``                     grid, tinted by the simulator's terrain
``/trail/chunk_<i>``            the head's path so far (line segments, chunked so only the newest chunk changes)
``/robot/seg_<i>``              measured pose of segment ``i`` (``T_world_segment``; 0 = head)
``/robot/seg_<i>/screw``        the screw body, turned about its ``+x`` by the integrated measured screw speed
``/robot/seg_<i>/ujoint_*``     U-joint halves (``front`` on the tail side carries the cross, ``rear``)
``/robot/seg_0/camera``         the head camera
``/ghost/bodies_rh|lh``         translucent commanded pose, rooted at the measured head pose: one batched mesh
                                per kind (right/left-handed bodies, ``/ghost/ujoints_front|rear``), one instance
                                per segment
``/cones/robot``                the robot's joint ranges (red), one batched instance per joint ``k`` in its U-joint
                                frame (tail-side orientation); ``/cones/doll`` the doll's (blue)
``/cones/ray``                  the measured joint directions; amber near a limit or the 90 deg singularity
``/doll/root``                  the virtual Voodoo Doll's base, beside the robot's head (planar pose only)
``/doll/root/seg_<i>``          doll segments, posed by FK of the doll's angles (scaled)
``/doll/root/seg_<k>/gizmo``    the doll's U-joint ``k`` gizmo (see :mod:`app.view.gizmo`)
``/prediction/circle``          the predicted turning circle (a unit circle scaled to ``|R|`` at the ICR)
``/prediction/icr``             the predicted instantaneous centre of rotation
``/prediction/fitted``          the circle fitted to the actual trajectory (simulation)
==============================  ==============================================================================

Per frame only what changed is sent: poses are compared with what was last sent in one vectorised check per group
(:class:`_PoseGroup`, :class:`_BatchGroup`), and everything that moves together without being named per segment
(ghost, cones, rays) is one batched mesh per kind, so a frame is a few dozen messages (viser sends at most 128 in
one websocket window: a frame stays one window).

The view never computes kinematics of its own: the measured robot, the commanded ghost and the near-limit flags
come from the snapshot (the controller poses them). Only the virtual doll, whose pose is the view's own input state
while the operator drags it, is posed here, by :func:`kinematics.forward_kinematics` in :func:`chain_poses`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import viser

from app.snapshot import Snapshot
from kinematics import SnakeGeometry, SnakePoses, forward_kinematics, joint_direction, planar_pose_to_rotation
from kinematics.limits import JointLimitSet, doll_limit_set, robot_limit_set

from . import meshes
from .gizmo import joint_angles_to_gizmo_wxyz

ROBOT_COLOR = (196, 150, 60)
GHOST_COLOR = (90, 200, 255)
DOLL_COLOR = (120, 140, 230)
UJOINT_COLOR = (70, 70, 80)
ROBOT_CONE_COLOR = (230, 60, 50)
DOLL_CONE_COLOR = (60, 110, 235)
RAY_COLOR = (40, 200, 90)
RAY_WARN_COLOR = (255, 176, 0)
PREDICTION_COLOR = (255, 120, 0)
FITTED_COLOR = (20, 170, 160)
TRAIL_COLOR = (200, 40, 160)

TERRAIN_TINTS: dict[str, tuple[int, int, int]] = {
    "tile": (175, 175, 190),
    "concrete": (150, 150, 150),
    "forest_floor": (110, 85, 55),
    "grass": (70, 150, 60),
    "gravel": (140, 125, 105),
}
"""Grid cell colour per terrain name (the simulator's terrains, paper Table III)."""
DEFAULT_TINT = (120, 120, 130)

DOLL_SCALE = 0.5
"""Size of the virtual doll relative to the robot."""
DOLL_OFFSET_HEAD_M = np.array([0.0, 0.9, 0.35])
"""Where the doll's head sits, in the robot head's planar frame (x forward, y left, z up), metres."""
TRAIL_CHUNK = 200
"""Points per trail chunk: only the newest chunk is re-sent."""
TRAIL_STEP_M = 0.02
"""A new trail point is added once the head moved this far."""
TRAIL_MAX_CHUNKS = 30


def chain_poses(
    joint_angles: npt.ArrayLike,
    geometry: SnakeGeometry,
    base_rotation: npt.ArrayLike | None = None,
    base_position: npt.ArrayLike | None = None,
    scale: float = 1.0,
) -> SnakePoses:
    """The one place the view calls kinematics: poses of a snake from its joint angles and head pose.

    Args:
        joint_angles: ``(n - 1, 2)`` ``[pitch, yaw]``, radians.
        geometry: robot description (``half_pitch_m``).
        base_rotation: ``(3, 3)`` ``R_world_head`` (identity if omitted).
        base_position: ``(3,)`` head centre, metres (origin if omitted).
        scale: length scale (the doll is a scaled model).

    Returns:
        :class:`kinematics.SnakePoses` in the base's frame.
    """
    return forward_kinematics(joint_angles, geometry.half_pitch_m * scale, base_rotation, base_position)


@dataclass(frozen=True)
class RobotPose:
    """Measured world poses of the robot, metres: ``positions (n, 3)``, ``rotations (n, 3, 3)``."""

    positions: np.ndarray
    rotations: np.ndarray


def measured_pose(snapshot: Snapshot, geometry: SnakeGeometry) -> RobotPose:
    """World poses of the robot's segments, as the controller put them in the snapshot (``robot_poses``).

    Raises:
        ValueError: the snapshot carries no poses (every snapshot the controller publishes does).
    """
    poses = snapshot.robot_poses
    if poses is None:
        raise ValueError("the snapshot carries no robot_poses: the view draws the controller's snapshots only")
    if poses.segment_positions.shape[0] != geometry.segments:
        raise ValueError(f"the snapshot has {poses.segment_positions.shape[0]} segments, the view {geometry.segments}")
    return RobotPose(np.asarray(poses.segment_positions), np.asarray(poses.segment_rotations))


def wxyz_from_matrix(rotations: npt.ArrayLike) -> np.ndarray:
    """``(..., 4)`` wxyz unit quaternions (``w >= 0``) from ``(..., 3, 3)`` rotation matrices, vectorised.

    Shepperd's method: each matrix uses the best conditioned of its four candidate formulas.
    """
    m = np.asarray(rotations, dtype=float)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    cand = np.stack([trace, m00, m11, m22], -1)
    k = np.argmax(cand, axis=-1)
    q = np.empty((*m.shape[:-2], 4))
    t = 1.0 + 2.0 * np.take_along_axis(cand, k[..., None], -1)[..., 0] - trace  # 4 * (the big component)^2
    s = 0.5 / np.sqrt(np.maximum(t, 1e-300))
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]
    s21, s02, s10 = m[..., 2, 1] + m[..., 1, 2], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 0] + m[..., 0, 1]
    big = 0.25 / s  # = the big component (sqrt(t) / 2)
    rows = (
        (big, d21 * s, d02 * s, d10 * s),  # w largest
        (d21 * s, big, s10 * s, s02 * s),  # x largest
        (d02 * s, s10 * s, big, s21 * s),  # y largest
        (d10 * s, s02 * s, s21 * s, big),  # z largest
    )
    for case, row in enumerate(rows):
        sel = k == case
        if np.any(sel):
            q[sel] = np.stack([c[sel] for c in row], -1)
    q *= np.where(q[..., :1] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """``(..., 4)`` Hamilton products ``a * b`` of wxyz quaternions (rotation ``b`` first, then ``a``)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def rotation_x_wxyz(angle: npt.ArrayLike) -> np.ndarray:
    """``(..., 4)`` wxyz of rotations by ``angle`` (rad) about ``+x``."""
    a = np.asarray(angle, dtype=float) / 2.0
    out = np.zeros((*a.shape, 4))
    out[..., 0] = np.cos(a)
    out[..., 1] = np.sin(a)
    return out


def rotation_between_x(direction: npt.ArrayLike) -> np.ndarray:
    """``(..., 4)`` wxyz of the shortest rotation taking ``+x`` to each unit ``direction``."""
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    # q = (1 + x.d, x cross d) normalised; x cross d = (0, -d_z, d_y).
    w = 1.0 + d[..., 0]
    q = np.stack([w, np.zeros_like(w), -d[..., 2], d[..., 1]], -1)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    flip = n[..., 0] < 1e-9  # direction = -x: any half turn about an axis perpendicular to x
    q = np.where(flip[..., None], np.array([0.0, 0.0, 0.0, 1.0]), q / np.maximum(n, 1e-12))
    return q


POS_TOL_M = 2e-4
"""Position changes below this (metres, any axis) are not sent."""
ROT_TOL = 2e-4
"""Quaternion changes below this (any component, ``q`` and ``-q`` alike) are not sent."""


def _rot_changed(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """``(...)`` bool: quaternions that differ by more than :data:`ROT_TOL` (``q`` and ``-q`` are the same rotation)."""
    return np.minimum(np.max(np.abs(old - new), axis=-1), np.max(np.abs(old + new), axis=-1)) > ROT_TOL


class _PoseCache:
    """Skip pose assignments of one node that changed less than a tolerance (fewer messages to every viewer)."""

    def set(self, handle: viser.SceneNodeHandle, position: np.ndarray | None, wxyz: np.ndarray | None) -> None:
        if position is not None and np.max(np.abs(handle.position - position)) > POS_TOL_M:
            handle.position = position
        if wxyz is not None and _rot_changed(handle.wxyz, wxyz):
            handle.wxyz = wxyz


class _PoseGroup:
    """Poses of several named nodes: one vectorised comparison with their current poses, then only the nodes that
    moved more than the tolerance are assigned (each assignment is one message to every viewer)."""

    def __init__(self, handles: list[Any]) -> None:
        self.handles = list(handles)

    def set(self, positions: np.ndarray | None, wxyzs: np.ndarray | None, skip: frozenset[int] = frozenset()) -> None:
        handles = self.handles
        if not handles:
            return
        if positions is not None:
            current = np.array([h.position for h in handles])  # read back: the browser may move a gizmo
            for i in np.flatnonzero(np.max(np.abs(current - positions), axis=-1) > POS_TOL_M):
                if i not in skip:
                    handles[i].position = positions[i]
        if wxyzs is not None:
            current = np.array([h.wxyz for h in handles])
            for i in np.flatnonzero(_rot_changed(current, wxyzs)):
                if i not in skip:
                    handles[i].wxyz = wxyzs[i]


class _BatchGroup:
    """One batched mesh (one instance per item): the instance poses are re-sent, as one message each for positions
    and orientations, only when some instance moved more than the tolerance."""

    def __init__(self, handle: viser.BatchedMeshHandle, positions: np.ndarray, wxyzs: np.ndarray) -> None:
        self.handle = handle
        self.positions = np.array(positions, dtype=float)
        self.wxyzs = np.array(wxyzs, dtype=float)

    def set(self, positions: np.ndarray, wxyzs: np.ndarray) -> None:
        if np.any(np.abs(self.positions - positions) > POS_TOL_M):
            self.positions = np.array(positions, dtype=float)
            self.handle.batched_positions = self.positions.astype(np.float32)
        if np.any(_rot_changed(self.wxyzs, wxyzs)):
            self.wxyzs = np.array(wxyzs, dtype=float)
            self.handle.batched_wxyzs = self.wxyzs.astype(np.float32)


class SnakeScene:
    """Every scene node of the view, built once; :meth:`apply` poses them from one snapshot.

    Args:
        scene: ``server.scene`` of a :class:`viser.ViserServer`.
        geometry: the robot description (fixes the segment count).
    """

    def __init__(self, scene: viser.SceneApi, geometry: SnakeGeometry) -> None:
        self.scene = scene
        self.geometry = geometry
        self.robot_limits: JointLimitSet = robot_limit_set(geometry)
        self.doll_limits: JointLimitSet = doll_limit_set(geometry)
        self.screw_angles = np.zeros(geometry.segments)
        """Integrated screw rotation per segment, radians (drawn, not a measurement)."""
        self._cache = _PoseCache()
        self._last_stamp: float | None = None
        self._trail: list[np.ndarray] = []
        self._trail_chunks: list[viser.LineSegmentsHandle] = []
        self._trail_chunk_start = 0
        self._terrain: str | None = "__unset__"
        self._ray_warn = np.zeros(geometry.joints, dtype=bool)
        self._drawn_doll: np.ndarray | None = None
        self._gizmo_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (geometry.joints, 1))
        self.doll_angles = np.zeros((geometry.joints, 2))
        """Angles the doll is drawn at, radians."""
        self.gizmos: list[viser.TransformControlsHandle] = []
        self._build()

    # ------------------------------------------------------------------------------------------------ building
    def _build(self) -> None:
        g, s = self.geometry, self.scene
        n = g.segments
        s.configure_default_lights(enabled=True, cast_shadow=False)  # shadow maps cost more than they show here
        self.ground = s.add_grid(
            "/ground",
            width=40.0,
            height=40.0,
            plane="xy",
            cell_size=0.25,
            section_size=1.0,
            cell_color=DEFAULT_TINT,
            section_color=(80, 80, 90),
            infinite_grid=True,
            plane_color=DEFAULT_TINT,
            plane_opacity=0.35,
            shadow_opacity=0.0,
        )
        screw = {h: meshes.screw_body_mesh(g, h) for h in (1, -1)}
        front, rear = meshes.ujoint_half_mesh(g, 1), meshes.ujoint_half_mesh(g, -1)
        self.robot_segments = []
        self.robot_screws = []
        for i in range(n):
            h = int(g.screw_handedness[i])
            seg = s.add_frame(f"/robot/seg_{i}", show_axes=False)
            self.robot_segments.append(seg)
            self.robot_screws.append(
                self._mesh(f"/robot/seg_{i}/screw", screw[h].vertices, screw[h].faces, color=ROBOT_COLOR)
            )
            if i < n - 1:  # a joint behind this segment: this segment is its head side
                self._mesh(f"/robot/seg_{i}/ujoint_rear", rear.vertices, rear.faces, color=UJOINT_COLOR)
            if i > 0:  # a joint in front: this segment is its tail side, it carries the cross
                self._mesh(f"/robot/seg_{i}/ujoint_front", front.vertices, front.faces, color=UJOINT_COLOR)
        cam = meshes.head_camera_mesh(g)
        self._mesh("/robot/seg_0/camera", cam.vertices, cam.faces, color=(30, 30, 35))
        self._robot_frames = _PoseGroup(self.robot_segments)
        self._robot_spin = _PoseGroup(self.robot_screws)

        # The ghost: one batched mesh per kind, one instance per segment (segment frames, world).
        s.add_frame("/ghost", show_axes=False)
        handed = np.asarray(g.screw_handedness, dtype=int)
        self._ghost_parts: list[tuple[np.ndarray, _BatchGroup]] = []
        parts = (
            ("bodies_rh", screw[1], np.flatnonzero(handed == 1)),
            ("bodies_lh", screw[-1], np.flatnonzero(handed == -1)),
            ("ujoints_rear", rear, np.arange(0, n - 1)),
            ("ujoints_front", front, np.arange(1, n)),
        )
        for name, mesh, index in parts:
            if index.size:
                self._ghost_parts.append((index, self._batch(f"/ghost/{name}", mesh, index.size, GHOST_COLOR, 0.3)))

        # Joint-limit cones and joint rays: one batched mesh each, one instance per robot joint (U-joint frames).
        cone_len = 1.6 * g.screw_radius_m
        robot_cone = meshes.limit_cone_mesh(self.robot_limits.boundary_directions(64), cone_len)
        doll_cone = meshes.limit_cone_mesh(self.doll_limits.boundary_directions(64), cone_len * 0.97)
        ray = meshes.ray_mesh(cone_len * 1.25, 0.004)
        s.add_frame("/cones", show_axes=False)
        self._cones: list[_BatchGroup] = []
        self._rays: _BatchGroup | None = None
        if g.joints:
            self._cones = [
                self._batch("/cones/robot", robot_cone, g.joints, ROBOT_CONE_COLOR, 0.18, side="double"),
                self._batch("/cones/doll", doll_cone, g.joints, DOLL_CONE_COLOR, 0.25, side="double"),
            ]
            self._rays = self._batch("/cones/ray", ray, g.joints, RAY_COLOR, None)

        # The virtual doll: scaled meshes, one gizmo per U-joint on its head-side segment.
        self.doll_root = s.add_frame("/doll/root", show_axes=False)
        self.doll_segments = []
        for i in range(n):
            h = int(g.screw_handedness[i])
            seg = s.add_frame(f"/doll/root/seg_{i}", show_axes=False)
            self.doll_segments.append(seg)
            self._mesh(
                f"/doll/root/seg_{i}/body", screw[h].vertices, screw[h].faces, color=DOLL_COLOR, scale=DOLL_SCALE
            )
            if i < n - 1:
                self._mesh(
                    f"/doll/root/seg_{i}/ujoint_rear",
                    rear.vertices,
                    rear.faces,
                    color=UJOINT_COLOR,
                    scale=DOLL_SCALE,
                )
                self.gizmos.append(
                    s.add_transform_controls(
                        f"/doll/root/seg_{i}/gizmo",
                        scale=0.22,
                        disable_axes=True,
                        disable_sliders=True,
                        # Roll about the tail-side axis is not a U-joint motion: its ring is locked in the browser,
                        # and the server drops any roll anyway (app.view.gizmo).
                        rotation_limits=((0.0, 0.0), (-math.pi, math.pi), (-math.pi, math.pi)),
                        position=(-g.half_pitch_m * DOLL_SCALE, 0.0, 0.0),
                        depth_test=False,
                    )
                )
            if i > 0:
                self._mesh(
                    f"/doll/root/seg_{i}/ujoint_front",
                    front.vertices,
                    front.faces,
                    color=UJOINT_COLOR,
                    scale=DOLL_SCALE,
                )

        self._doll_frames = _PoseGroup(self.doll_segments)
        self._gizmo_group = _PoseGroup(self.gizmos)

        circle = meshes.unit_circle_segments(128)
        self.prediction_circle = s.add_line_segments(
            "/prediction/circle",
            circle,
            colors=PREDICTION_COLOR,
            thickness=3.0,
            thickness_units="screen",
            visible=False,
        )
        icr = meshes.trimesh.creation.icosphere(subdivisions=2, radius=0.03)
        self.prediction_icr = self._mesh(
            "/prediction/icr", icr.vertices, icr.faces, color=PREDICTION_COLOR, visible=False
        )
        self.fitted_circle = s.add_line_segments(
            "/prediction/fitted", circle, colors=FITTED_COLOR, thickness=2.0, thickness_units="screen", visible=False
        )
        s.add_frame("/trail", show_axes=False)

    def _mesh(self, name: str, vertices: np.ndarray, faces: np.ndarray, **kwargs: Any) -> viser.MeshHandle:
        """A mesh node without shadows (cheap to render in software WebGL, too)."""
        return self.scene.add_mesh_simple(name, vertices, faces, cast_shadow=False, receive_shadow=False, **kwargs)

    def _batch(
        self, name: str, mesh: Any, count: int, color: tuple[int, int, int], opacity: float | None, **kwargs: Any
    ) -> _BatchGroup:
        """A batched mesh of ``count`` instances, all at the origin until the first frame poses them."""
        positions, wxyzs = np.zeros((count, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (count, 1))
        handle = self.scene.add_batched_meshes_simple(
            name,
            mesh.vertices,
            mesh.faces,
            batched_wxyzs=wxyzs,
            batched_positions=positions,
            batched_colors=np.tile(np.asarray(color, dtype=np.uint8), (count, 1)),
            opacity=opacity,
            lod="off",
            cast_shadow=False,
            receive_shadow=False,
            **kwargs,
        )
        return _BatchGroup(handle, positions, wxyzs)

    # ------------------------------------------------------------------------------------------------ posing
    def apply(self, snapshot: Snapshot, doll_angles: np.ndarray | None = None, held: frozenset[int] = frozenset()):
        """Pose every node from one snapshot (call inside ``server.atomic()``).

        Args:
            snapshot: the newest published snapshot.
            doll_angles: ``(n - 1, 2)`` angles to draw the doll at (radians); ``None`` keeps the last.
            held: doll joints being dragged right now; their gizmos are left to the operator's hand.
        """
        g = self.geometry
        dt = 0.0 if self._last_stamp is None else float(np.clip(snapshot.stamp - self._last_stamp, 0.0, 0.25))
        self._last_stamp = snapshot.stamp
        pose = measured_pose(snapshot, g)
        state = snapshot.state

        # Screws turn with the measured speed, integrated over the time between the drawn snapshots.
        if state is not None:
            self.screw_angles = np.mod(self.screw_angles + np.asarray(state.screw_speeds) * dt, 2 * math.pi)
        # Ghost: the commanded joint targets, rooted at the measured head pose (posed by the controller).
        ghost = snapshot.ghost_poses
        if ghost is None:
            raise ValueError("the snapshot carries no ghost_poses: the view draws the controller's snapshots only")
        n = g.segments
        wxyz_all = wxyz_from_matrix(np.concatenate([pose.rotations, ghost.segment_rotations]))  # one call for both
        wxyz, gw = wxyz_all[:n], wxyz_all[n:]
        self._robot_frames.set(pose.positions, wxyz)
        self._robot_spin.set(None, rotation_x_wxyz(self.screw_angles))
        for index, part in self._ghost_parts:
            part.set(ghost.segment_positions[index], gw[index])

        # Cones at the measured joints; the ray is the measured joint direction in the joint frame.
        if self._rays is not None:
            q = np.asarray(state.joint_angles if state is not None else snapshot.command.joint_targets, dtype=float)
            joint_pos = pose.positions[:-1] - g.half_pitch_m * pose.rotations[:-1, :, 0]
            jw = wxyz[1:]
            for cone in self._cones:
                cone.set(joint_pos, jw)
            self._rays.set(joint_pos, quat_multiply(jw, rotation_between_x(joint_direction(q))))
            warn = snapshot.joint_near_limit
            if warn is None:  # no telemetry yet: nothing measured is near a limit
                warn = np.zeros(g.joints, dtype=bool)
            if np.any(warn != self._ray_warn):
                self._ray_warn = warn
                colors = np.where(warn[:, None], np.array(RAY_WARN_COLOR), np.array(RAY_COLOR)).astype(np.uint8)
                self._rays.handle.batched_colors = colors

        self._apply_doll(pose, doll_angles, held)
        self._apply_prediction(snapshot)
        self._apply_trail(pose.positions[0])
        if snapshot.terrain != self._terrain:
            self._terrain = snapshot.terrain
            tint = TERRAIN_TINTS.get(snapshot.terrain or "", DEFAULT_TINT)
            self.ground.plane_color = tint
            self.ground.cell_color = tuple(int(c * 0.7) for c in tint)

    def _apply_doll(self, pose: RobotPose, doll_angles: np.ndarray | None, held: frozenset[int]) -> None:
        g = self.geometry
        head_x = pose.rotations[0][:, 0]
        heading = math.atan2(head_x[1], head_x[0])
        r = planar_pose_to_rotation(heading)
        root = np.array([pose.positions[0][0], pose.positions[0][1], 0.0]) + r @ DOLL_OFFSET_HEAD_M
        self._cache.set(self.doll_root, root, wxyz_from_matrix(r))
        if doll_angles is not None:
            self.doll_angles = np.asarray(doll_angles, dtype=float).copy()
        if self._drawn_doll is None or not np.array_equal(self._drawn_doll, self.doll_angles):
            # Only when the doll's own pose changed does anything under its root move.
            self._drawn_doll = self.doll_angles.copy()
            doll = chain_poses(self.doll_angles, g, scale=DOLL_SCALE)
            self._doll_frames.set(doll.segment_positions, wxyz_from_matrix(doll.segment_rotations))
            self._gizmo_wxyz = joint_angles_to_gizmo_wxyz(self.doll_angles)
        # Gizmos every frame: a browser may have turned one (its handle then holds the browser's rotation).
        self._gizmo_group.set(None, self._gizmo_wxyz, skip=held)

    def _apply_prediction(self, snapshot: Snapshot) -> None:
        p = snapshot.predicted
        if p is not None and p.turning_radius_m is not None and p.icr_world is not None:
            radius = abs(float(p.turning_radius_m))
            self._set_circle(self.prediction_circle, np.asarray(p.icr_world, dtype=float), radius)
            self._cache.set(self.prediction_icr, np.array([p.icr_world[0], p.icr_world[1], 0.01]), None)
            if not self.prediction_icr.visible:
                self.prediction_icr.visible = True
        else:
            self.prediction_circle.visible = False
            self.prediction_icr.visible = False
        fitted, centre = snapshot.fitted_radius_m, snapshot.fitted_center_world  # the controller sets both or neither
        if fitted is not None and centre is not None and math.isfinite(fitted) and abs(fitted) > 1e-3:
            self._set_circle(self.fitted_circle, np.asarray(centre, dtype=float)[:2], abs(float(fitted)))
        else:
            self.fitted_circle.visible = False

    def _set_circle(self, handle: viser.LineSegmentsHandle, centre: np.ndarray, radius: float) -> None:
        self._cache.set(handle, np.array([centre[0], centre[1], 0.005]), None)
        if abs(float(np.asarray(handle.scale).ravel()[0]) - radius) > 1e-4:
            handle.scale = radius
        if not handle.visible:
            handle.visible = True

    def _apply_trail(self, head: np.ndarray) -> None:
        p = np.array([head[0], head[1], 0.003])
        if self._trail and np.linalg.norm(p - self._trail[-1]) < TRAIL_STEP_M:
            return
        if self._trail and np.linalg.norm(p - self._trail[-1]) > 1.0:
            self.clear_trail()  # a jump (simulator reset): start a new path
        self._trail.append(p)
        pts = self._trail[self._trail_chunk_start :]
        if len(pts) < 2:
            return
        index = len(self._trail_chunks)
        segs = np.stack([np.asarray(pts[:-1]), np.asarray(pts[1:])], axis=1)
        if len(pts) - 1 >= TRAIL_CHUNK:  # seal this chunk, the next one starts at its last point
            self._trail_chunk_start = len(self._trail) - 1
            handle = self.scene.add_line_segments(f"/trail/chunk_{index}", segs, colors=TRAIL_COLOR, thickness=0.012)
            self._trail_chunks.append(handle)
            if len(self._trail_chunks) > TRAIL_MAX_CHUNKS:
                self._trail_chunks.pop(0).remove()
            self._live_trail(None)
        else:
            self._live_trail(segs)

    def _live_trail(self, segs: np.ndarray | None) -> None:
        name = "/trail/live"
        if segs is None:
            handle = self.scene.get_handle_by_name(name)
            if handle is not None:
                handle.remove()
            return
        self.scene.add_line_segments(name, segs, colors=TRAIL_COLOR, thickness=0.012)

    def clear_trail(self) -> None:
        """Forget the drawn path (the next head position starts a new one)."""
        for handle in self._trail_chunks:
            handle.remove()
        self._trail_chunks.clear()
        self._trail.clear()
        self._trail_chunk_start = 0
        self._live_trail(None)
