"""The operator panel: e-stop, hold-to-drive, modes and their parameters, readouts, live plots.

Widgets live on ``server.gui`` (shared by every browser, so all viewers see the same settings). Callbacks are
``async def`` and never block: they only call :class:`Intents` methods, which forward to the controller (its
intents take a lock for microseconds) and never wait on the network.

Hold-to-drive uses viser 1.1.1's button hold events: while the pointer is held down on the button, the browser
sends a hold message every ``1 / DRIVE_HEARTBEAT_HZ`` seconds and each one becomes ``controller.set_drive`` (the
hold-to-run heartbeat). Releasing the pointer stops the messages and fires a click, which becomes
``release_drive``; if that last message is lost, the controller stops the screws by itself when the heartbeat is
older than its hold-to-run timeout (250 ms).

Keyboard shortcuts (viser's camera owns W A S D Q E and the arrows): ``Space`` e-stop, ``F`` follow camera,
``C`` head camera, ``0`` hold mode. Resetting the e-stop needs the reset button held for ``RESET_HOLD_S``
seconds, so a stray click or a keyboard activation of a focused button can never clear it.
"""

from __future__ import annotations

import math
import time
from collections import deque
from typing import Any, Protocol

import numpy as np
import viser
import viser.uplot as uplot

from app.snapshot import MODES, Snapshot

DRIVE_HEARTBEAT_HZ = 20.0
"""Hold messages per second while the drive button is held (the controller times out after 250 ms)."""
RESET_HOLD_S = 1.0
"""How long the e-stop reset button must be held, seconds."""
PLOT_WINDOW_S = 8.0
"""Length of the live plots' time window, seconds."""
READOUT_PERIOD_S = 0.2
"""Readout text refresh period, seconds."""


class Intents(Protocol):
    """What the panel asks of the view server (which forwards to the controller)."""

    def estop(self) -> None: ...
    def reset_estop(self, client: viser.ClientHandle | None) -> None: ...
    def drive_heartbeat(self, client: viser.ClientHandle | None) -> None: ...
    def release_drive(self, client: viser.ClientHandle | None) -> None: ...
    def mode_changed(self, client: viser.ClientHandle | None) -> None: ...
    def set_terrain(self, name: str, client: viser.ClientHandle | None) -> None: ...
    def sim_reset(self, client: viser.ClientHandle | None) -> None: ...
    def head_camera(self, client: viser.ClientHandle | None) -> None: ...
    def set_follow(self, on: bool) -> None: ...


def _deg(x: float) -> str:
    return f"{math.degrees(x):+6.1f}"


class ControlPanel:
    """All widgets of the panel; :meth:`update` refreshes readouts and plots from a snapshot (view thread).

    Args:
        gui: ``server.gui``.
        intents: the view server.
        segments: segment count ``n``.
        gaits: gait preset names.
        terrains: simulator terrain names (empty: no terrain control).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        intents: Intents,
        segments: int,
        gaits: tuple[str, ...],
        terrains: tuple[str, ...],
    ) -> None:
        self.gui = gui
        self.intents = intents
        self.n = segments
        self._reset_started: float | None = None
        self._last_readout = 0.0
        self._last_readout_text = ""
        self._status_key: tuple[Any, ...] | None = None
        self._last_status = 0.0
        self.drive_held_until = 0.0
        """Monotonic time until which the drive button counts as held (last hold message + 2 periods)."""

        # --- always visible: e-stop, status, drive.
        self.estop_button = gui.add_button("E-STOP  (Space)", color="red", icon=viser.Icon.HAND_STOP, order=0)
        self.reset_button = gui.add_button(
            f"Reset e-stop (hold {RESET_HOLD_S:g} s)", color="gray", icon=viser.Icon.REFRESH, order=1
        )
        self.status = gui.add_markdown("**connecting…**", order=2)
        self.drive_button = gui.add_button(
            "HOLD TO DRIVE",
            color="green",
            icon=viser.Icon.PLAYER_PLAY,
            order=3,
            hint="Screws turn only while this is held down",
        )

        @self.estop_button.on_click
        async def _(event: viser.GuiEvent) -> None:
            self.intents.estop()

        @self.reset_button.on_hold(callback_hz=10.0)
        async def _(event: viser.GuiEvent) -> None:
            now = time.monotonic()
            if self._reset_started is None or now - self._last_reset_hold > 0.75:
                self._reset_started = now  # a new press
            self._last_reset_hold = now
            if now - self._reset_started >= RESET_HOLD_S:
                self._reset_started = math.inf  # one reset per press
                self.intents.reset_estop(event.client)

        self._last_reset_hold = 0.0

        @self.drive_button.on_hold(callback_hz=DRIVE_HEARTBEAT_HZ)
        async def _(event: viser.GuiEvent) -> None:
            self.drive_held_until = time.monotonic() + 2.0 / DRIVE_HEARTBEAT_HZ
            self.intents.drive_heartbeat(event.client)

        @self.drive_button.on_click
        async def _(event: viser.GuiEvent) -> None:
            # The click arrives when the pointer is released: the hold is over.
            self.drive_held_until = 0.0
            self.intents.release_drive(event.client)

        # --- mode and parameters.
        with gui.add_folder("Mode", order=10):
            self.mode = gui.add_dropdown("Mode", MODES, initial_value="hold")
            self.speed = gui.add_slider("Speed (fraction)", min=-1.0, max=1.0, step=0.05, initial_value=0.3)
            self.straight = gui.add_checkbox("Straight", initial_value=False)
            self.radius = gui.add_slider("Turning radius (m, + left)", min=-3.0, max=3.0, step=0.01, initial_value=0.5)
            self.theta_m = gui.add_slider("theta_m (deg)", min=91.0, max=180.0, step=1.0, initial_value=140.0)
            self.steering = gui.add_slider(
                "Steering (-1 right .. 1 left)", min=-1.0, max=1.0, step=0.05, initial_value=0.0
            )
            self.gait = gui.add_dropdown(
                "Gait", gaits or ("lateral_undulation",), initial_value=(gaits or ("lateral_undulation",))[0]
            )
            self.terrain = gui.add_dropdown("Terrain (sim)", terrains or ("-",), visible=bool(terrains))
            self.sim_reset = gui.add_button("Reset simulation", visible=bool(terrains))

        # Only a browser's change is operator input: the server's own assignments (the panel shown the
        # controller's state again, see :meth:`show_controller`) arrive with ``event.client is None``.
        for handle in (self.mode, self.straight, self.radius, self.theta_m, self.steering, self.gait):

            @handle.on_update
            async def _(event: viser.GuiEvent) -> None:
                if event.client is not None:
                    self.intents.mode_changed(event.client)

        @self.terrain.on_update
        async def _(event: viser.GuiEvent) -> None:
            if event.client is not None:
                self.intents.set_terrain(self.terrain.value, event.client)

        @self.sim_reset.on_click
        async def _(event: viser.GuiEvent) -> None:
            self.intents.sim_reset(event.client)

        # --- camera.
        with gui.add_folder("Camera", order=20):
            self.follow = gui.add_checkbox("Follow robot (F)", initial_value=True)
            self.head_cam = gui.add_button("Head camera view (C)", icon=viser.Icon.CAMERA)

        @self.follow.on_update
        async def _(event: viser.GuiEvent) -> None:
            self.intents.set_follow(bool(self.follow.value))

        @self.head_cam.on_click
        async def _(event: viser.GuiEvent) -> None:
            self.intents.head_camera(event.client)

        # --- readouts and plots.
        with gui.add_folder("Readouts", order=30):
            self.radius_readout = gui.add_markdown("")
            self.segment_table = gui.add_markdown("")
        with gui.add_folder("Plots", order=40):
            self.plot_joint = gui.add_slider("Plotted joint", min=0, max=max(segments - 2, 0), step=1, initial_value=0)
            self._t: deque[float] = deque()
            self._rows: deque[np.ndarray] = deque()
            xs = (np.zeros(2),)
            self.joint_plot = gui.add_uplot(
                xs + tuple(np.zeros(2) for _ in range(4)),
                (
                    uplot.Series(label="t (s)"),
                    uplot.Series(label="pitch cmd", stroke="#e67e22", dash=[6, 4]),
                    uplot.Series(label="pitch", stroke="#e67e22"),
                    uplot.Series(label="yaw cmd", stroke="#2980b9", dash=[6, 4]),
                    uplot.Series(label="yaw", stroke="#2980b9"),
                ),
                title="Joint angles (deg): commanded vs measured",
                aspect=1.6,
            )
            palette = ["#c0392b", "#27ae60", "#2980b9", "#8e44ad", "#f39c12", "#16a085", "#d35400"]

            def seg_series(unit: str) -> tuple[uplot.Series, ...]:
                return (
                    uplot.Series(label="t (s)"),
                    *tuple(
                        uplot.Series(label=f"{i} {unit}", stroke=palette[i % len(palette)]) for i in range(segments)
                    ),
                )

            zeros = xs + tuple(np.zeros(2) for _ in range(segments))
            self.speed_plot = gui.add_uplot(zeros, seg_series("rad/s"), title="Screw speeds (rad/s)", aspect=1.6)
            self.current_plot = gui.add_uplot(zeros, seg_series("A"), title="Screw currents (A)", aspect=1.6)
            self.temp_plot = gui.add_uplot(zeros, seg_series("C"), title="Temperatures (C)", aspect=1.6)

        # --- keyboard shortcuts (command palette hotkeys).
        for label, key, fn in (
            ("E-stop", "space", lambda e: self.intents.estop()),
            ("Follow camera on/off", "F", lambda e: self._toggle_follow()),
            ("Head camera view", "C", lambda e: self.intents.head_camera(e.client)),
            ("Hold mode", "0", lambda e: self._select_mode("hold", e.client)),
        ):
            command = gui.add_command(label, hotkey=key)  # type: ignore[arg-type]
            command.on_trigger(self._async(fn))

    @staticmethod
    def _async(fn: Any) -> Any:
        async def run(event: Any) -> None:
            fn(event)

        return run

    def _toggle_follow(self) -> None:
        self.follow.value = not self.follow.value
        self.intents.set_follow(bool(self.follow.value))

    def _select_mode(self, mode: str, client: viser.ClientHandle | None) -> None:
        self.mode.value = mode  # a server-side assignment: its on_update is not operator input
        self.intents.mode_changed(client)

    # ------------------------------------------------------------------------------------------------ reading
    @property
    def drive_held(self) -> bool:
        """Whether hold messages are arriving from a browser right now."""
        return time.monotonic() < self.drive_held_until

    def mode_params(self) -> dict[str, Any]:
        """The parameters of the selected mode, in :data:`app.modes.MODE_PARAMS` keys (SI / ``_deg``)."""
        params: dict[str, Any] = {
            "turning_radius_m": None if self.straight.value else float(self.radius.value),
            "theta_m_deg": float(self.theta_m.value),
            "steering": float(self.steering.value),
        }
        if self.mode.value == "gait":
            params["gait"] = str(self.gait.value)
        return params

    @staticmethod
    def controller_key(snapshot: Snapshot) -> tuple[Any, ...]:
        """What of the controller's state the panel shows: mode, its parameters (none in ``hold``: the page sends
        none for it, and the panel keeps the operator's settings for the next mode), terrain."""
        p = snapshot.mode_params if snapshot.mode != "hold" else {}
        return (
            snapshot.mode,
            p.get("turning_radius_m"),
            p.get("theta_m_deg"),
            p.get("steering"),
            p.get("gait"),
            snapshot.terrain,
        )

    def show_controller(self, snapshot: Snapshot) -> None:
        """Set the mode, parameter and terrain widgets to the controller's (for every browser).

        Only widgets whose value differs are sent; their ``on_update`` runs with ``client=None`` and is ignored.
        """
        mode, radius, theta_m, steering, gait, terrain = self.controller_key(snapshot)
        if mode in self.mode.options:
            self.mode.value = mode
        if self.terrain.visible and terrain is not None and terrain in self.terrain.options:
            self.terrain.value = str(terrain)
        if mode == "hold":
            return
        if radius is None:
            self.straight.value = True
        else:
            self.straight.value = False
            self.radius.value = float(np.clip(float(radius), self.radius.min, self.radius.max))
        if theta_m is not None:
            self.theta_m.value = float(np.clip(float(theta_m), self.theta_m.min, self.theta_m.max))
        if steering is not None:
            self.steering.value = float(np.clip(float(steering), self.steering.min, self.steering.max))
        if gait is not None and gait in self.gait.options:
            self.gait.value = str(gait)

    # ------------------------------------------------------------------------------------------------ updates
    def update(self, snapshot: Snapshot, plot_due: bool) -> None:
        """Refresh readouts (every :data:`READOUT_PERIOD_S`) and, when ``plot_due``, the plots."""
        self._record(snapshot)
        now = time.monotonic()
        state = snapshot.state
        # The status line at once when what it says changes (e-stop, drive, mode, link, control), and its
        # numbers (round trip, data age) at the readout rate.
        key = (
            snapshot.estop,
            snapshot.drive_active,
            snapshot.mode,
            getattr(snapshot, "transition", False),
            snapshot.lease_holder,
            snapshot.backend,
            snapshot.terrain,
            None if state is None else state.link.connected,
        )
        if key != self._status_key or now - self._last_status >= READOUT_PERIOD_S:
            self._status_key = key
            self._last_status = now
            self._status(snapshot)
        if now - self._last_readout >= READOUT_PERIOD_S:
            self._last_readout = now
            self._readouts(snapshot)
        if plot_due:
            self._plots()

    def _status(self, s: Snapshot) -> None:
        state = s.state
        link = state.link if state is not None else None
        if s.estop:
            head = "### <span style='color:#d00'>E-STOP LATCHED</span>"
        elif s.drive_active:
            head = "### <span style='color:#080'>DRIVING</span>"
        else:
            head = "### stopped"
        if link is None:
            link_text = "no telemetry"
        else:
            rtt = "–" if link.round_trip_ms is None else f"{link.round_trip_ms:.1f} ms"
            age = getattr(s, "telemetry_age_s", None)
            age = link.data_age_s if age is None else age
            link_text = f"{'connected' if link.connected else '**DISCONNECTED**'}, rtt {rtt}, age {age * 1000:.0f} ms"
        text = (
            f"{head}\n\nmode **{s.mode}**{' (moving to pose)' if getattr(s, 'transition', False) else ''}"
            f" · backend {s.backend}{' · ' + s.terrain if s.terrain else ''}\n\nlink: {link_text}"
            f"\n\ncontrol: {s.lease_holder or 'free'}"
        )
        if text != self._last_readout_text:
            self._last_readout_text = text
            self.status.content = text

    def _readouts(self, s: Snapshot) -> None:
        pred = s.predicted.turning_radius_m if s.predicted is not None else None
        meas = s.measured.turning_radius_m if s.measured is not None else None

        def fmt(r: float | None) -> str:
            return "straight / still" if r is None else f"{r:+.3f} m"

        self.radius_readout.content = (
            f"predicted radius {fmt(pred)} · measured {fmt(meas)} · fitted "
            f"{'–' if s.fitted_radius_m is None else f'{s.fitted_radius_m:.3f} m'}"
        )
        state = s.state
        if state is None:
            self.segment_table.content = "no telemetry"
            return
        rows = ["| seg | pitch° | yaw° | w rad/s | A | °C | IMU roll/pitch° |", "|---|---|---|---|---|---|---|"]
        wxyz = np.asarray(state.imu.orientation_wxyz, dtype=float)
        w, x, y, z = wxyz[:, 0], wxyz[:, 1], wxyz[:, 2], wxyz[:, 3]
        roll = np.degrees(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
        pitch_imu = np.degrees(np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)))
        for i in range(self.n):
            if i < self.n - 1:
                jp, jy = _deg(state.joint_angles[i, 0]), _deg(state.joint_angles[i, 1])
            else:
                jp = jy = ""
            rows.append(
                f"| {i} | {jp} | {jy} | {state.screw_speeds[i]:+.2f} | {state.screw_currents_a[i]:.2f} "
                f"| {state.temperatures_c[i]:.0f} | {roll[i]:+.0f}/{pitch_imu[i]:+.0f} |"
            )
        self.segment_table.content = "\n".join(rows)

    def _record(self, s: Snapshot) -> None:
        state = s.state
        if state is None:
            return
        n = self.n
        row = np.concatenate(
            [
                np.degrees(np.asarray(s.command.joint_targets).ravel()),
                np.degrees(np.asarray(state.joint_angles).ravel()),
                np.asarray(state.screw_speeds),
                np.asarray(state.screw_currents_a),
                np.asarray(state.temperatures_c),
            ]
        )
        assert row.shape[0] == 4 * (n - 1) + 3 * n
        if self._t and s.stamp - self._t[-1] < 1.0 / 30.0:
            return  # the plots need no more than 30 samples per second
        self._t.append(s.stamp)
        self._rows.append(row)
        while self._t and self._t[-1] - self._t[0] > PLOT_WINDOW_S:
            self._t.popleft()
            self._rows.popleft()

    def _plots(self) -> None:
        if len(self._t) < 2:
            return
        n = self.n
        t = np.asarray(self._t)
        t = t - t[-1]
        data = np.asarray(self._rows)
        k = int(min(max(self.plot_joint.value, 0), n - 2))
        j = 2 * (n - 1)
        cmd, meas = data[:, :j], data[:, j : 2 * j]
        self.joint_plot.data = (t, cmd[:, 2 * k], meas[:, 2 * k], cmd[:, 2 * k + 1], meas[:, 2 * k + 1])
        base = 2 * j
        self.speed_plot.data = (t, *(data[:, base + i] for i in range(n)))
        self.current_plot.data = (t, *(data[:, base + n + i] for i in range(n)))
        self.temp_plot.data = (t, *(data[:, base + 2 * n + i] for i in range(n)))
