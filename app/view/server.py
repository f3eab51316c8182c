"""``ViewServer``: the viser page of the operator station.

Threads and data flow:

* The controller's tick calls :meth:`ViewServer._on_snapshot`, which only drops the snapshot into a one-slot
  mailbox (latest wins) and sets an event: a slow browser can never delay a command.
* The view's own thread (``arcsnake-view``) waits for a new snapshot, at most ``max_rate_hz`` times a second, and
  applies it in one ``server.atomic()`` batch: robot, ghost, cones, doll, prediction, trail, readouts, plots.
  Between frames it sleeps, so viser's sender thread always gets to run.
* Browser events (GUI, gizmos) arrive as ``async def`` callbacks on viser's event loop; they record intent and call
  controller intents, which take the controller's lock briefly and never wait on the network.
* State shared by the two sides (the doll being dragged, the follow camera, requests such as "clear the trail" or
  "show the controller's mode again") lives behind ``_state_lock``; the held-joint set is an immutable
  ``frozenset`` swapped whole. The lock is never held while calling the controller or viser.

The panel shows the controller, not the operator's wishes: after any refused intent (a :class:`ControlError`:
notification to the browser that asked) the view thread puts the controller's mode and parameters back on the
panel from the first snapshot taken after the view's last intent; while another client holds control (or when the
controller's mode changes without this page) the panel follows the snapshot.

Control: the page acts as one controller client (``client_id``); it takes the operator lease when a browser first
asks for something and takes it again if it lapsed. When another client (the REST API) holds control, the browser
that asked gets a notification saying who.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from typing import Any

import numpy as np
import viser

from app.snapshot import Snapshot
from kinematics import SnakeGeometry

from . import meshes
from .gizmo import clamp_gizmo, joint_angles_to_gizmo_wxyz
from .gui import ControlPanel
from .scene import SnakeScene, measured_pose

log = logging.getLogger(__name__)

try:  # the controller's errors; the view works without them against a stand-in source (tests, bench)
    from app.leases import ControlError, LeaseConflict, LeaseError
except ImportError:  # pragma: no cover - the controller always ships app.leases
    ControlError = LeaseConflict = LeaseError = RuntimeError  # type: ignore[assignment,misc]

DOLL_TOUCH_HOLD_S = 0.6
"""After a gizmo drag ends, the doll keeps showing the operator's pose this long before mirroring the snapshot."""
DOLL_MIRROR_RATE_HZ = 20.0
"""How often the doll re-reads the snapshot's doll (or commanded) pose when nobody is dragging it."""
NOTIFY_REPEAT_S = 2.0
"""The same notification to the same browser is not repeated within this many seconds."""


class ViewServer:
    """The browser 3D view and panel, drawing the controller's snapshots and sending it intents.

    Args:
        controller: the :class:`app.controller.Controller` (or anything with the same subscription and intent API).
        host: interface to bind; loopback by default.
        port: HTTP/websocket port; 0 picks a free one (see :attr:`port` after :meth:`start`).
        max_rate_hz: upper bound on scene updates per second (each is one atomic batch of the newest snapshot).
        plot_rate_hz: live plot refresh rate.
        client_id: the name the page uses for the operator lease.
        geometry: the robot; defaults to ``controller.geometry``.
    """

    def __init__(
        self,
        controller: Any,
        *,
        host: str = "127.0.0.1",
        port: int = 8080,
        max_rate_hz: float = 40.0,
        plot_rate_hz: float = 12.0,
        client_id: str = "viser-view",
        geometry: SnakeGeometry | None = None,
    ) -> None:
        self.controller = controller
        self.geometry: SnakeGeometry = geometry if geometry is not None else controller.geometry
        self.host = host
        self._requested_port = port
        self.max_rate_hz = float(max_rate_hz)
        self.plot_rate_hz = float(plot_rate_hz)
        self.client_id = client_id
        self.server: viser.ViserServer | None = None
        self.scene: SnakeScene | None = None
        self.panel: ControlPanel | None = None
        self._token: str | None = None
        self._token_lock = threading.Lock()
        self._mailbox: Snapshot | None = None
        self._mailbox_lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._unsubscribe: Any = None
        self._follow = True
        self._last_follow_head: np.ndarray | None = None
        self._state_lock = threading.Lock()
        """Guards what GUI/gizmo callbacks (viser's event loop) and the view thread both touch (see the module doc)."""
        self._held_joints: frozenset[int] = frozenset()
        self._gizmo_lock = threading.Lock()
        """Serialises gizmo events (from any thread) so the puppet input reaches the controller in the order the
        virtual doll changed; the view thread never takes it."""
        self._doll_touched_at = -math.inf
        self._virtual_doll: np.ndarray | None = None
        self._notified_alarms: dict[str, list[Any]] = {}
        self.frames = 0
        """Scene batches applied so far."""
        self.frame_cpu_s: list[float] = []
        """CPU seconds (thread time) of recent scene batches, for the benchmark (last 1000)."""
        self.frame_messages: list[int] = []
        """Messages queued to every viewer by recent scene batches, for the benchmark (last 1000)."""
        self.frame_messages_total = 0
        self.frame_count_total = 0
        self._doll_mirrored_at = -math.inf
        self._doll_source: np.ndarray | None = None
        self._latest_drawn: Snapshot | None = None
        self._clear_trail = False
        self._resync_panel = False
        """A refused intent: show the controller's mode and parameters again (view thread)."""
        self._last_intent_at = -math.inf
        """Controller-clock time of the last intent this page sent (a resync waits for a later snapshot)."""
        self._panel_key: tuple[Any, ...] | None = None
        self._notified_at: dict[tuple[Any, ...], float] = {}

    # ------------------------------------------------------------------------------------------------ lifecycle
    @property
    def port(self) -> int:
        """The port the server listens on (after :meth:`start`)."""
        return self.server.get_port() if self.server is not None else self._requested_port

    @property
    def url(self) -> str:
        """The page's address."""
        return f"http://{self.host}:{self.port}"

    def start(self) -> None:
        """Start the viser server, build the scene and panel, subscribe to snapshots and start the view thread."""
        if self.server is not None:
            return
        server = viser.ViserServer(host=self.host, port=self._requested_port, verbose=False)
        self.server = server
        server.gui.configure_theme(show_share_button=False, control_width="medium", brand_color=(196, 120, 30))
        server.gui.set_panel_label("ARCSnake operator station")
        server.scene.set_up_direction("+z")
        # The default environment map washes the colours out; studio light keeps the bodies readable.
        server.scene.configure_environment_map("studio", environment_intensity=0.4)
        server.initial_camera.position = (-0.9, -1.3, 0.9)
        server.initial_camera.look_at = (-0.3, 0.3, 0.0)
        self.scene = SnakeScene(server.scene, self.geometry)
        gaits: tuple[str, ...] = ()
        try:
            from app.modes import gait_names

            gaits = tuple(gait_names())
        except Exception:
            gaits = ()
        terrains_fn = getattr(self.controller, "terrains", None)
        terrains = tuple(terrains_fn()) if callable(terrains_fn) else ()
        self.panel = ControlPanel(server.gui, self, self.geometry.segments, gaits, terrains)
        for k, gizmo in enumerate(self.scene.gizmos):
            gizmo.on_update(self._gizmo_callback(k))
        self._stop.clear()
        self._unsubscribe = self.controller.subscribe(self._on_snapshot)
        latest = self.controller.latest_snapshot()
        if latest is not None:
            self._on_snapshot(latest)
        self._thread = threading.Thread(target=self._run, name="arcsnake-view", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Unsubscribe, stop the view thread, give the lease back and stop the viser server (idempotent)."""
        if self._unsubscribe is not None:
            self._unsubscribe()
            self._unsubscribe = None
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        with self._token_lock:
            token, self._token = self._token, None
        if token is not None:
            with contextlib.suppress(Exception):
                self.controller.release_lease(token)
        if self.server is not None:
            self.server.stop()
            self.server = None

    # ------------------------------------------------------------------------------------------------ snapshots
    def _on_snapshot(self, snapshot: Snapshot) -> None:
        """Called on the control tick: keep only the newest snapshot, wake the view thread. Never blocks."""
        with self._mailbox_lock:
            self._mailbox = snapshot
        self._wake.set()

    def _take(self) -> Snapshot | None:
        with self._mailbox_lock:
            snapshot, self._mailbox = self._mailbox, None
        return snapshot

    def _run(self) -> None:
        period = 1.0 / self.max_rate_hz
        plot_period = 1.0 / self.plot_rate_hz
        next_plot = 0.0
        while not self._stop.is_set():
            self._wake.wait(timeout=0.5)
            self._wake.clear()
            if self._stop.is_set():
                break
            snapshot = self._take()
            if snapshot is None:
                continue
            start = time.monotonic()
            cpu0 = time.thread_time()
            try:
                plot_due = start >= next_plot
                if plot_due:
                    next_plot = start + plot_period
                self.draw(snapshot, plot_due=plot_due)
            except Exception:  # a drawing bug must not kill the view
                log.exception("view frame failed")
            self.frame_cpu_s.append(time.thread_time() - cpu0)
            if len(self.frame_cpu_s) > 1000:
                del self.frame_cpu_s[:500]
                del self.frame_messages[:500]
            # Coalesce: never more than max_rate_hz batches; sleeping here also lets viser's sender run.
            rest = period - (time.monotonic() - start)
            if rest > 0:
                self._stop.wait(rest)

    def draw(self, snapshot: Snapshot, *, plot_due: bool = True) -> None:
        """Apply one snapshot to the scene and panel in one atomic batch (the view thread calls this)."""
        assert self.server is not None and self.scene is not None and self.panel is not None
        with self._state_lock:
            doll = self._doll_angles_for(snapshot)
            held = self._held_joints
            clear_trail, self._clear_trail = self._clear_trail, False
        queued0 = self._queued_messages()
        with self.server.atomic():
            if clear_trail:
                self.scene.clear_trail()
            self.scene.apply(snapshot, doll, held)
            self.panel.update(snapshot, plot_due)
            self._sync_panel(snapshot)
            self._follow_cameras()
        queued = self._queued_messages() - queued0
        self.frame_messages.append(queued)
        self.frame_messages_total += queued
        self.frame_count_total += 1
        self._alarms(snapshot)
        self._latest_drawn = snapshot
        self.frames += 1

    def _queued_messages(self) -> int:
        """Messages queued so far to every viewer (viser's broadcast buffer counter; 0 if it is not there)."""
        try:
            return int(self.server._websock_server._broadcast_buffer.message_counter)  # type: ignore[union-attr]
        except AttributeError:
            return 0

    def _controller_now(self) -> float:
        now = getattr(self.controller, "now", None)
        return float(now()) if callable(now) else time.monotonic()

    def _sync_panel(self, snapshot: Snapshot) -> None:
        """Put the controller's mode and parameters on the panel when the panel may disagree with them: after a
        refused intent (from the first snapshot newer than the page's last intent), while another client holds
        control, and when the controller's mode or parameters changed while this page did not hold control."""
        assert self.panel is not None
        key = self.panel.controller_key(snapshot)
        changed, self._panel_key = key != self._panel_key, key
        holder = snapshot.lease_holder
        with self._state_lock:
            resync = self._resync_panel and snapshot.stamp > self._last_intent_at
            if resync:
                self._resync_panel = False
        if resync or (holder != self.client_id and (holder is not None or changed)):
            self.panel.show_controller(snapshot)

    def _doll_angles_for(self, snapshot: Snapshot) -> np.ndarray | None:
        """What the doll shows: the operator's pose while (and just after) a drag, else the snapshot's doll
        angles (the physical doll, or the virtual doll's last input), else the robot's commanded pose projected
        into the doll's limits. Mirroring runs at :data:`DOLL_MIRROR_RATE_HZ`; ``None`` keeps the drawn pose.
        Called with ``_state_lock`` held."""
        now = time.monotonic()
        touched = self._held_joints or now - self._doll_touched_at < DOLL_TOUCH_HOLD_S
        if touched and self._virtual_doll is not None:
            return self._virtual_doll
        if self._virtual_doll is not None and now - self._doll_mirrored_at < 1.0 / DOLL_MIRROR_RATE_HZ:
            return None
        self._doll_mirrored_at = now
        assert self.scene is not None
        if snapshot.doll_angles is not None:
            q = np.asarray(snapshot.doll_angles, dtype=float)
        else:
            source = np.asarray(snapshot.command.joint_targets, dtype=float)
            if (
                self._virtual_doll is not None
                and self._doll_source is not None
                and np.array_equal(source, self._doll_source)
            ):
                return self._virtual_doll
            self._doll_source = source.copy()
            q = self.scene.doll_limits.project(source)
        self._virtual_doll = q.copy()
        return q

    # ------------------------------------------------------------------------------------------------ cameras
    def set_follow(self, on: bool) -> None:
        """Turn the follow camera on or off for every viewer."""
        with self._state_lock:
            self._follow = on
            self._last_follow_head = None

    def _head(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self._latest_drawn is None:
            return None
        pose = measured_pose(self._latest_drawn, self.geometry)
        return pose.positions[0], pose.rotations[0]

    def _follow_cameras(self) -> None:
        """Move every viewer's camera with the head (keeping each viewer's own orbit offset)."""
        if self.server is None or self.scene is None:
            return
        head = self.scene.robot_segments[0].position.copy()
        with self._state_lock:
            if not self._follow:
                return
            last = self._last_follow_head
            if last is not None and np.linalg.norm(head - last) < 0.005:
                return
            self._last_follow_head = head
        if last is None:
            return
        delta = head - last
        for client in self.server.get_clients().values():
            cam = client.camera
            cam.look_at = np.asarray(cam.look_at) + delta
            cam.position = np.asarray(cam.position) + delta

    def head_camera(self, client: viser.ClientHandle | None) -> None:
        """Put ``client``'s camera at the head camera's viewpoint, looking forward along the head's ``+x``."""
        head = self._head()
        if client is None or head is None:
            return
        position, rotation = head
        eye = position + rotation @ meshes.head_camera_offset_m(self.geometry)
        self.set_follow(False)
        if self.panel is not None:
            self.panel.follow.value = False
        client.camera.up_direction = rotation[:, 2]
        client.camera.position = eye
        client.camera.look_at = eye + rotation[:, 0]
        client.camera.fov = math.radians(70.0)

    # ------------------------------------------------------------------------------------------------ intents
    def _notify(self, client: viser.ClientHandle | None, title: str, body: str, color: str = "red") -> None:
        """A notification to ``client``; the same one again within :data:`NOTIFY_REPEAT_S` is dropped (a refused
        heartbeat would otherwise notify 20 times a second)."""
        if client is None:
            return
        key = (client.client_id, title)  # not the body: it may carry changing numbers (seconds left...)
        now = time.monotonic()
        with self._state_lock:
            if now - self._notified_at.get(key, -math.inf) < NOTIFY_REPEAT_S:
                return
            self._notified_at = {k: t for k, t in self._notified_at.items() if now - t < NOTIFY_REPEAT_S}
            self._notified_at[key] = now
        client.add_notification(title, body, auto_close_seconds=6.0, color=color)  # type: ignore[arg-type]

    def _refused(self, client: viser.ClientHandle | None, title: str, body: str) -> None:
        """An intent was refused: tell the browser that asked, and show the controller's state on the panel again."""
        self._notify(client, title, body)
        with self._state_lock:
            self._resync_panel = True

    def _with_lease(self, client: viser.ClientHandle | None, action: str, fn: Any) -> bool:
        """Run ``fn(token)`` holding the operator lease (taking it, or taking it again once if it lapsed).

        A refusal (:class:`ControlError`) notifies ``client`` and has the panel show the controller's state again.
        """
        for attempt in range(2):
            with self._token_lock:
                if self._token is None:
                    try:
                        self._token = self.controller.acquire_lease(self.client_id)
                    except ControlError as exc:
                        self._refused(client, f"{action}: no control", str(exc))
                        return False
                token = self._token
            with self._state_lock:
                self._last_intent_at = self._controller_now()
            try:
                fn(token)
                return True
            except LeaseError:
                with self._token_lock:
                    if self._token == token:
                        self._token = None
                if attempt == 1:
                    raise
            except ControlError as exc:
                self._refused(client, f"{action} refused", str(exc))
                return False
        return False

    def estop(self) -> None:
        """Latch the e-stop (no lease needed)."""
        self.controller.estop()

    def reset_estop(self, client: viser.ClientHandle | None) -> None:
        """Clear the e-stop."""
        if self._with_lease(client, "Reset e-stop", lambda t: self.controller.reset_estop(t)):
            self._notify(client, "E-stop reset", "the drive stays released until you hold it again", "green")

    def drive_heartbeat(self, client: viser.ClientHandle | None) -> None:
        """One hold-to-run heartbeat: drive with the panel's speed and shape."""
        assert self.panel is not None
        p = self.panel
        radius = None if p.straight.value else float(p.radius.value)
        self._with_lease(
            client,
            "Drive",
            lambda t: self.controller.set_drive(
                float(p.speed.value), radius, float(p.theta_m.value), float(p.steering.value), token=t
            ),
        )

    def release_drive(self, client: viser.ClientHandle | None) -> None:
        """The drive button was let go."""
        self._with_lease(client, "Release drive", lambda t: self.controller.release_drive(t))

    def mode_changed(self, client: viser.ClientHandle | None) -> None:
        """The mode or one of its parameters changed in the panel.

        While the drive is held, a new radius, theta_m or steering rides on the next heartbeat (``set_drive``); a
        new mode or gait is applied at once (the controller releases the drive on a mode change; the held button's
        next heartbeats drive again once the new mode is ready).
        """
        assert self.panel is not None
        mode = str(self.panel.mode.value)
        if self.panel.drive_held:
            latest = self.controller.latest_snapshot()
            gait = latest.mode_params.get("gait") if latest is not None else None
            same_gait = mode != "gait" or gait == self.panel.gait.value
            if latest is not None and latest.mode == mode and same_gait:
                return  # the next heartbeat carries the new shape
        params = self.panel.mode_params() if mode != "hold" else {}
        self._with_lease(client, f"Mode {mode}", lambda t: self.controller.set_mode(mode, params, t))

    def set_terrain(self, name: str, client: viser.ClientHandle | None) -> None:
        """Simulator terrain."""
        self._with_lease(client, "Terrain", lambda t: self.controller.set_terrain(name, t))

    def sim_reset(self, client: viser.ClientHandle | None) -> None:
        """Put the simulated robot back at the start."""
        if self._with_lease(client, "Reset simulation", lambda t: self.controller.sim_reset(t)):
            with self._state_lock:
                self._clear_trail = True  # the view thread owns the trail

    # ------------------------------------------------------------------------------------------------ the doll
    def _gizmo_callback(self, k: int) -> Any:
        async def on_gizmo(event: viser.TransformControlsEvent) -> None:
            self._on_gizmo(k, event)

        return on_gizmo

    def _on_gizmo(self, k: int, event: viser.TransformControlsEvent) -> None:
        """A drag on doll joint ``k``: clamp into the doll's limits, send it as virtual puppet input (mask = k)."""
        with self._gizmo_lock:
            self._gizmo_event(k, event)

    def _gizmo_event(self, k: int, event: viser.TransformControlsEvent) -> None:
        assert self.scene is not None
        phase = event.phase
        q_k, snapped = clamp_gizmo(np.asarray(event.target.wxyz, dtype=float), self.scene.doll_limits)
        with self._state_lock:
            if phase == "start":
                self._held_joints = self._held_joints | {k}
            base = self._virtual_doll if self._virtual_doll is not None else self.scene.doll_angles
            doll = np.array(base, dtype=float)  # a new array: the view thread may be drawing the old one
            doll[k] = q_k
            self._virtual_doll = doll
            self._doll_touched_at = time.monotonic()
        mask = np.zeros(self.geometry.joints, dtype=bool)
        mask[k] = True
        self._with_lease(
            event.client,
            "Doll",
            lambda t: self.controller.set_puppet_joints(doll.copy(), mask, source="virtual", token=t),
        )
        if phase == "end":
            # Snap the gizmo to the clamped pose (the browser may have turned it past the limit or rolled it),
            # then hand it back to the view thread.
            event.target.wxyz = snapped
            with self._state_lock:
                self._held_joints = self._held_joints - {k}
            latest = self._latest_drawn
            if latest is not None and latest.mode != "puppet":
                self._notify(
                    event.client, "Doll moved", "select mode 'puppet' to drive the robot's joints with the doll", "blue"
                )

    def doll_gizmo_wxyz(self) -> np.ndarray:
        """``(n - 1, 4)`` gizmo quaternions of the doll as drawn (for tests)."""
        assert self.scene is not None
        return joint_angles_to_gizmo_wxyz(self.scene.doll_angles)

    # ------------------------------------------------------------------------------------------------ alarms
    def _alarms(self, snapshot: Snapshot) -> None:
        if self.server is None:
            return
        active = {a.code: a for a in snapshot.alarms}
        for code in list(self._notified_alarms):
            if code not in active:
                for handle in self._notified_alarms.pop(code):
                    handle.remove()
        for code, alarm in active.items():
            if code in self._notified_alarms:
                continue
            color = {"info": "blue", "warning": "yellow", "error": "red"}.get(alarm.severity, "yellow")
            self._notified_alarms[code] = [
                client.add_notification(f"{alarm.severity}: {code}", alarm.message, color=color)  # type: ignore[arg-type]
                for client in self.server.get_clients().values()
            ]
