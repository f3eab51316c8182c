"""ViewServer without a browser: a real controller on the simulator, intents called as the panel's callbacks would.

Covers: a mode change while the drive is held is applied; a refused intent notifies and the panel goes back to the
controller's mode and parameters; the panel follows the controller while another client holds control; gizmo
callbacks from other threads racing the view thread; the fitted circle needs the controller's centre.
"""

from __future__ import annotations

import dataclasses
import logging
import socket
import threading
import time
from collections.abc import Callable, Iterator
from types import SimpleNamespace

import numpy as np
import pytest

from app.controller import Controller
from app.view import ViewServer
from app.view.gizmo import clamp_gizmo, joint_angles_to_gizmo_wxyz
from kinematics import PAPER_ROBOT
from robot_bridge import make_backend


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait(predicate: Callable[[], bool], timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.02)
    return bool(predicate())


class FakeClient:
    """Stands in for a ``viser.ClientHandle``: records notifications."""

    def __init__(self, client_id: int = 7) -> None:
        self.client_id = client_id
        self.notifications: list[tuple[str, str]] = []

    def add_notification(self, title: str, body: str, **kwargs: object) -> None:
        self.notifications.append((title, body))


@pytest.fixture
def station() -> Iterator[tuple[Controller, ViewServer]]:
    bridge = make_backend("sim", PAPER_ROBOT)
    bridge.connect()
    controller = Controller(PAPER_ROBOT, bridge)
    controller.start()
    view = ViewServer(controller, host="127.0.0.1", port=_free_port(), max_rate_hz=40.0)
    view.start()
    try:
        # The first frame shows the controller's mode on the panel: act on the panel only after it.
        assert _wait(lambda: view.frames > 0)
        yield controller, view
    finally:
        view.stop()
        controller.stop()
        bridge.close()


def _mode(controller: Controller) -> str | None:
    snap = controller.latest_snapshot()
    return None if snap is None else snap.mode


def test_mode_change_while_the_drive_is_held_is_applied(station) -> None:
    controller, view = station
    panel = view.panel
    panel.mode.value = "tunneling"  # a server-side assignment: not operator input by itself
    view.mode_changed(FakeClient())
    assert _wait(lambda: _mode(controller) == "tunneling")
    panel.drive_held_until = time.monotonic() + 30.0  # a browser is holding the drive button
    view.drive_heartbeat(FakeClient())
    panel.mode.value = "m_config"  # e.g. a second browser picks another mode
    view.mode_changed(FakeClient(8))
    assert _wait(lambda: _mode(controller) == "m_config"), "a mode change while driving must not be lost"
    assert panel.mode.value == "m_config"


def test_radius_change_while_the_drive_is_held_rides_on_the_heartbeat(station) -> None:
    controller, view = station
    panel = view.panel
    panel.mode.value = "tunneling"
    panel.straight.value = False
    panel.radius.value = 0.8
    view.mode_changed(FakeClient())
    assert _wait(lambda: _mode(controller) == "tunneling")
    panel.drive_held_until = time.monotonic() + 30.0
    panel.radius.value = 0.6
    view.mode_changed(FakeClient())  # no set_mode (which would stop the screws): the heartbeat carries it
    view.drive_heartbeat(FakeClient())
    assert _wait(lambda: controller.latest_snapshot().mode_params["turning_radius_m"] == pytest.approx(0.6))
    assert _mode(controller) == "tunneling"


def test_a_refused_mode_change_notifies_and_the_panel_shows_the_controller_again(station) -> None:
    controller, view = station
    panel = view.panel
    panel.mode.value = "tunneling"
    panel.straight.value = False
    panel.radius.value = 0.8
    view.mode_changed(FakeClient())
    assert _wait(lambda: _mode(controller) == "tunneling")
    assert _wait(lambda: controller.latest_snapshot().mode_params["turning_radius_m"] == pytest.approx(0.8))
    # Tighter than the robot's yaw range allows (0.182 m): the controller refuses it.
    client = FakeClient()
    panel.radius.value = 0.05
    view.mode_changed(client)
    assert client.notifications and "refused" in client.notifications[0][0]
    assert _wait(lambda: panel.radius.value == pytest.approx(0.8)), "the panel must show the controller's radius"
    # A refused mode: gait with an unknown preset is refused; the dropdown goes back to tunneling.
    panel.gait.options = (*panel.gait.options, "no_such_gait")
    panel.gait.value = "no_such_gait"
    panel.mode.value = "gait"
    view.mode_changed(client)
    assert _wait(lambda: panel.mode.value == "tunneling"), f"panel shows {panel.mode.value!r}"
    assert _mode(controller) == "tunneling"


def test_the_panel_follows_the_controller_while_another_client_holds_control(station) -> None:
    controller, view = station
    panel = view.panel
    token = controller.acquire_lease("api")
    try:
        controller.set_mode("tunneling", {"turning_radius_m": -0.9, "theta_m_deg": 150.0}, token)
        assert _wait(lambda: panel.mode.value == "tunneling")
        assert _wait(lambda: panel.radius.value == pytest.approx(-0.9) and not panel.straight.value)
        assert panel.theta_m.value == pytest.approx(150.0)
        # The page's own change is refused (no control) and the panel stays with the controller.
        client = FakeClient()
        panel.mode.value = "hold"
        view.mode_changed(client)
        assert client.notifications and "no control" in client.notifications[0][0]
        assert _wait(lambda: panel.mode.value == "tunneling")
        # The same refusal again at once is not a second notification (a refused heartbeat runs at 20 Hz).
        panel.mode.value = "hold"
        view.mode_changed(client)
        assert len(client.notifications) == 1
    finally:
        controller.release_lease(token)


def test_gizmo_callbacks_racing_the_view_thread(station, caplog) -> None:
    """Gizmo events from several threads (viser's loop and its thread pool) while the view thread draws: no frame
    fails, and after the drags the doll shows each joint's last (clamped) drag."""
    _controller, view = station
    limits = view.scene.doll_limits
    joints = PAPER_ROBOT.joints
    last: dict[int, np.ndarray] = {}
    errors: list[BaseException] = []

    def drag(k: int) -> None:
        rng = np.random.default_rng(k)
        try:
            for _ in range(40):
                for phase in ("start", "update", "update", "end"):
                    q = rng.uniform(-2.0, 2.0, size=2)  # often far outside the doll's limits
                    target = SimpleNamespace(wxyz=joint_angles_to_gizmo_wxyz(q))
                    view._on_gizmo(k, SimpleNamespace(phase=phase, target=target, client=None))
                    last[k] = clamp_gizmo(joint_angles_to_gizmo_wxyz(q), limits)[0]
                time.sleep(0.001)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    frames0 = view.frames
    with caplog.at_level(logging.ERROR, logger="app.view.server"):
        threads = [threading.Thread(target=drag, args=(k,)) for k in range(joints)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=30)
        assert _wait(lambda: view.frames > frames0 + 3)
    assert not errors
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR], "a view frame failed"
    assert view._held_joints == frozenset()
    assert _wait(lambda: np.allclose(view.scene.doll_angles, np.array([last[k] for k in range(joints)]), atol=1e-7))
    assert bool(np.all(limits.contains(view.scene.doll_angles)))


def test_the_fitted_circle_is_drawn_only_at_the_controllers_centre(station) -> None:
    controller, view = station
    assert _wait(lambda: view.frames > 0)
    view._stop.set()  # stop the view thread: only the frames below are drawn
    view._wake.set()
    view._thread.join(timeout=5)
    view._thread = None
    snap = controller.latest_snapshot()
    view.draw(dataclasses.replace(snap, fitted_radius_m=0.7, fitted_center_world=None))
    assert not view.scene.fitted_circle.visible
    view.draw(dataclasses.replace(snap, fitted_radius_m=0.7, fitted_center_world=np.array([1.0, 2.0])))
    assert view.scene.fitted_circle.visible
    np.testing.assert_allclose(view.scene.fitted_circle.position[:2], [1.0, 2.0])
    np.testing.assert_allclose(np.ravel(view.scene.fitted_circle.scale)[0], 0.7)
