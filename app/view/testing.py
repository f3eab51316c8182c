"""Hand-built snapshots and a tiny snapshot source, for the view's unit tests and benchmark.

These construct :class:`app.snapshot.Snapshot` records directly (no controller, no kinematics of their own beyond
:func:`app.view.scene.chain_poses` for plausible world poses), so the scene can be exercised on its own.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from app.snapshot import Alarm, HeadPose, Prediction, Snapshot
from kinematics import SnakeGeometry, planar_pose_to_rotation
from robot_bridge import ImuReading, LinkHealth, RobotCommand, RobotState

from .scene import chain_poses


def make_snapshot(
    geometry: SnakeGeometry,
    *,
    seq: int = 0,
    stamp: float = 0.0,
    joint_angles: np.ndarray | None = None,
    joint_targets: np.ndarray | None = None,
    screw_speeds: np.ndarray | None = None,
    head: tuple[float, float, float] = (0.0, 0.0, 0.0),
    turning_radius_m: float | None = None,
    fitted_radius_m: float | None = None,
    mode: str = "hold",
    estop: bool = False,
    drive_active: bool = False,
    doll_angles: np.ndarray | None = None,
    alarms: tuple[Alarm, ...] = (),
    terrain: str | None = "tile",
) -> Snapshot:
    """A self-consistent snapshot of a robot at ``head = (x, y, heading)`` (metres, radians), world frame."""
    n = geometry.segments
    q = np.zeros((n - 1, 2)) if joint_angles is None else np.asarray(joint_angles, dtype=float)
    targets = q if joint_targets is None else np.asarray(joint_targets, dtype=float)
    w = np.zeros(n) if screw_speeds is None else np.asarray(screw_speeds, dtype=float)
    x, y, heading = head
    poses = chain_poses(q, geometry, planar_pose_to_rotation(heading), np.array([x, y, geometry.blade_tip_radius_m]))
    imu = ImuReading(np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), np.zeros((n, 3)), np.tile([0.0, 0.0, 9.81], (n, 1)))
    state = RobotState(
        stamp=stamp,
        joint_angles=q,
        joint_velocities=np.zeros_like(q),
        screw_speeds=w,
        imu=imu,
        joint_currents_a=np.full((n - 1, 2), 0.3),
        screw_currents_a=np.abs(w) * 0.1,
        temperatures_c=np.full(n, 35.0),
        bus_voltage_v=24.0,
        joint_faults=(None,) * (n - 1),
        link=LinkHealth(True, 9.2, 0.004, np.ones(n, dtype=bool)),
        segment_positions_world=poses.segment_positions,
        segment_rotations_world=poses.segment_rotations,
        compliant=np.zeros(n - 1, dtype=bool),
    )
    icr_world = None
    icr_head = None
    if turning_radius_m is not None:
        icr_head = np.array([0.0, turning_radius_m])
        c, s = np.cos(heading), np.sin(heading)
        icr_world = np.array([x - s * turning_radius_m, y + c * turning_radius_m])
    predicted = Prediction(np.zeros(3), turning_radius_m, icr_head, icr_world, np.zeros((n, 2)))
    return Snapshot(
        seq=seq,
        stamp=stamp,
        mode=mode,  # type: ignore[arg-type]
        mode_params={"turning_radius_m": turning_radius_m},
        estop=estop,
        drive_active=drive_active,
        state=state,
        command=RobotCommand(targets.copy(), np.zeros(n - 1, dtype=bool), w.copy(), stamp),
        predicted=predicted,
        measured=predicted,
        fitted_radius_m=fitted_radius_m,
        head_pose=HeadPose(x, y, heading),
        doll_angles=doll_angles,
        alarms=alarms,
        backend="sim",
        terrain=terrain,
    )


class SnapshotSource:
    """A stand-in for the controller's subscription API: ``subscribe(listener) -> unsubscribe``, ``latest_snapshot()``.

    :meth:`publish` calls every listener synchronously (as the control tick would).
    """

    def __init__(self, geometry: SnakeGeometry) -> None:
        self.geometry = geometry
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._latest: Snapshot | None = None
        self._lock = threading.Lock()

    def subscribe(self, listener: Callable[[Snapshot], None]) -> Callable[[], None]:
        """Add a listener; returns the function that removes it."""
        with self._lock:
            self._listeners.append(listener)

        def unsubscribe() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)

        return unsubscribe

    def latest_snapshot(self) -> Snapshot | None:
        """The last published snapshot."""
        return self._latest

    def publish(self, snapshot: Snapshot) -> None:
        """Hand one snapshot to every listener."""
        self._latest = snapshot
        with self._lock:
            listeners = list(self._listeners)
        for listener in listeners:
            listener(snapshot)
