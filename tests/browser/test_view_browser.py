"""The real page in headless Chromium against a real controller and ViewServer on loopback."""

from __future__ import annotations

import os
import re
import threading
import time
from io import BytesIO
from pathlib import Path

import numpy as np
import pytest
from conftest import open_page, wait_until
from PIL import Image

from app.view.gizmo import gizmo_wxyz_to_joint_angles, joint_angles_to_gizmo_wxyz
from kinematics.limits import doll_limit_set

pytestmark = [pytest.mark.browser, pytest.mark.slow]

DOCS_SCREENSHOT = Path(__file__).resolve().parents[2] / "docs" / "screenshot.png"


def _node(page, name: str, expr: str):
    return page.evaluate(
        f"() => {{ const o = window.__viserMutable.nodeRefFromName[{name!r}]; return o ? {expr} : null; }}"
    )


def _select_mode(page, mode: str) -> None:
    page.get_by_label("Mode", exact=True).click()
    page.get_by_role("option", name=mode, exact=True).click()


def _set_number(page, label: str, value: float) -> None:
    """Type into the number box of a labelled slider."""
    box = page.locator(
        f"xpath=//label[starts-with(normalize-space(.), {label!r})]"
        "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input"
    ).last
    box.fill(str(value))
    box.press("Enter")


def _robot_pose(page, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(n, 3)`` positions and ``(n, 4)`` wxyz of the robot's segment nodes as this page has them (one read)."""
    rows = page.evaluate(
        """([n]) => { const m = window.__viserMutable.nodeRefFromName; const out = [];
            for (let i = 0; i < n; i++) { const o = m['/robot/seg_' + i];
                out.push([...o.position.toArray(), o.quaternion.w, o.quaternion.x, o.quaternion.y, o.quaternion.z]); }
            return out; }""",
        [n],
    )
    a = np.asarray(rows, dtype=float)
    return a[:, :3], a[:, 3:]


def _rot_gap(qa: np.ndarray, qb: np.ndarray) -> float:
    """Largest component difference of two sets of unit quaternions (``q`` and ``-q`` alike)."""
    return float(np.max(np.minimum(np.abs(qa - qb).max(-1), np.abs(qa + qb).max(-1))))


def _hold_button(page, text: str):
    box = page.get_by_role("button", name=text).bounding_box()
    assert box is not None
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()


def test_page_loads_and_renders_the_robot(page, station, tmp_path) -> None:
    time.sleep(1.5)
    names = page.evaluate("() => Object.keys(window.__viserMutable.nodeRefFromName)")
    n = station.geometry.segments
    for i in range(n):
        assert f"/robot/seg_{i}" in names and f"/robot/seg_{i}/screw" in names
    for k in range(n - 1):
        assert f"/doll/root/seg_{k}/gizmo" in names
    assert "/cones/robot" in names and "/cones/doll" in names and "/cones/ray" in names  # one batched mesh each
    assert "/prediction/circle" in names and "/ground" in names
    shot = page.screenshot(path=str(tmp_path / "robot.png"))
    if os.environ.get("ARCSNAKE_UPDATE_DOCS_SCREENSHOT") == "1":
        # Refresh the README's screenshot on request only: a test run must not change the working tree.
        Image.open(BytesIO(shot)).convert("RGB").quantize(colors=128).save(DOCS_SCREENSHOT, optimize=True)

    def canvas_pixels(png: bytes) -> np.ndarray:
        img = np.asarray(Image.open(BytesIO(png)).convert("RGB"), dtype=float)
        return img[:, : int(img.shape[1] * 0.7)]  # left of the panel

    with_robot = canvas_pixels(shot)
    assert with_robot.std() > 5.0, "the 3D canvas looks blank"
    # Hide the robot: the pixels it covered change, so it was really drawn.
    for seg in station.view.scene.robot_segments:
        seg.visible = False
    assert wait_until(lambda: _node(page, "/robot/seg_0", "o.visible") is False)
    time.sleep(0.5)
    without = canvas_pixels(page.screenshot(path=str(tmp_path / "robot_hidden.png")))
    changed = (np.abs(with_robot - without).sum(axis=-1) > 30).sum()
    assert changed > 500, f"only {changed} pixels belong to the robot"
    for seg in station.view.scene.robot_segments:
        seg.visible = True


def test_tunneling_radius_moves_the_predicted_circle(page, station, tmp_path) -> None:
    _select_mode(page, "tunneling")
    assert wait_until(lambda: station.snapshot().mode == "tunneling")
    _set_number(page, "Turning radius", 0.6)
    _hold_button(page, "HOLD TO DRIVE")
    try:
        ok = wait_until(
            lambda: (r := station.snapshot().predicted.turning_radius_m) is not None and abs(r - 0.6) < 0.02,
            timeout=15,
        )
        assert ok, f"predicted radius {station.snapshot().predicted.turning_radius_m}"
        assert wait_until(lambda: abs(float(np.ravel(station.view.scene.prediction_circle.scale)[0]) - 0.6) < 0.02)
        # viser puts a node's scale on the group inside the node's object.
        scale_js = (
            "(() => { let s = 1; o.traverse(c => { if (Math.abs(c.scale.x - 1) > 1e-6) s = c.scale.x; });"
            " return s; })()"
        )
        assert wait_until(lambda: abs((_node(page, "/prediction/circle", scale_js) or 0) - 0.6) < 0.02)
        page.screenshot(path=str(tmp_path / "tunneling.png"))
    finally:
        page.mouse.up()


def test_hold_to_drive_turns_screws_and_release_stops_them(page, station, tmp_path) -> None:
    _select_mode(page, "tunneling")
    assert wait_until(lambda: station.snapshot().mode == "tunneling")
    q0 = _node(page, "/robot/seg_0/screw", "o.quaternion.toArray()")
    _hold_button(page, "HOLD TO DRIVE")
    try:
        # Software WebGL can starve the page's hold timers, so the drive may flicker: it must turn at some point.
        assert wait_until(lambda: np.abs(station.snapshot().state.screw_speeds).max() > 0.5, timeout=15)
        assert wait_until(lambda: _node(page, "/robot/seg_0/screw", "o.quaternion.toArray()") != q0)
        page.screenshot(path=str(tmp_path / "driving.png"))
    finally:
        page.mouse.up()
    assert wait_until(lambda: not station.snapshot().drive_active, timeout=2)
    assert wait_until(lambda: np.abs(station.snapshot().command.screw_speeds).max() < 1e-6, timeout=5)
    # ...and the (simulated) screws themselves come to rest.
    assert wait_until(lambda: np.abs(station.snapshot().state.screw_speeds).max() < 0.05, timeout=5)


def test_estop_latches(page, station, tmp_path) -> None:
    page.get_by_role("button", name=re.compile(r"^E-STOP")).click()
    assert wait_until(lambda: station.snapshot().estop)
    time.sleep(1.0)
    assert station.snapshot().estop, "the e-stop must stay latched"
    page.get_by_role("button", name="Reset e-stop").click()  # a click is not a reset
    time.sleep(0.5)
    assert station.snapshot().estop
    page.screenshot(path=str(tmp_path / "estop.png"))
    _hold_button(page, "Reset e-stop")
    try:
        assert wait_until(lambda: not station.snapshot().estop, timeout=10)
    finally:
        page.mouse.up()
    page.keyboard.press("Space")  # the keyboard e-stop
    assert wait_until(lambda: station.snapshot().estop)


def test_doll_gizmo_drag_moves_the_robot_joint_inside_the_doll_limits(page, station, tmp_path) -> None:
    _select_mode(page, "puppet")
    assert wait_until(lambda: station.snapshot().mode == "puppet")
    view = station.view
    view.set_follow(False)
    view.panel.follow.value = False
    root = view.scene.doll_root.position
    client = next(iter(view.server.get_clients().values()))
    # Look down at the doll's head joint from above and slightly behind.
    joint = view.scene.doll_segments[0].position + root
    client.camera.position = joint + np.array([-0.05, -0.02, 0.9])
    client.camera.look_at = joint
    time.sleep(1.0)
    before = np.array(station.snapshot().command.joint_targets)
    # Record the raw (unclamped) angles the browser reports for joint 0, as the server receives them.
    raw: list[np.ndarray] = []
    on_gizmo = view._on_gizmo

    def recording(k, event):
        if k == 0:
            raw.append(gizmo_wxyz_to_joint_angles(np.asarray(event.target.wxyz, dtype=float)))
        on_gizmo(k, event)

    view._on_gizmo = recording
    # The yaw ring of the gizmo (about its local z) is a quarter arc at 0.65 * scale in its xy plane.
    r = 0.65 * 0.22
    start = page.evaluate(
        """([r]) => {
            const m = window.__viserMutable; const o = m.nodeRefFromName['/doll/root/seg_0/gizmo'];
            const v = o.position.clone().set(r * Math.cos(0.8), r * Math.sin(0.8), 0); o.localToWorld(v);
            v.project(m.camera); const c = m.canvas.getBoundingClientRect();
            return [c.left + (v.x + 1) / 2 * c.width, c.top + (1 - v.y) / 2 * c.height];
        }""",
        [r],
    )
    page.mouse.move(*start)
    page.mouse.down()
    for i in range(1, 31):  # a long drag: far past the doll's 75 deg limit
        page.mouse.move(start[0] - 12 * i, start[1] + 10 * i)
        time.sleep(0.02)
    page.mouse.up()
    limits = doll_limit_set(station.geometry)
    assert wait_until(lambda: np.abs(np.array(station.snapshot().command.joint_targets) - before).max() > 0.1, 10)
    time.sleep(1.5)
    snap = station.snapshot()
    assert snap.doll_angles is not None and bool(np.all(limits.contains(snap.doll_angles)))
    assert bool(np.all(limits.contains(np.array(snap.command.joint_targets))))
    # The drag went past the doll's limit (the browser does not clamp), and the result was clamped inside it.
    assert raw, "no gizmo events reached the server"
    outside = ~limits.contains(np.array(raw))
    assert bool(outside.any()), f"the drag never left the doll's limits: {np.degrees(raw[-1])} deg"
    clamped = limits.project(raw[-1])
    np.testing.assert_allclose(snap.doll_angles[0], clamped, atol=1e-6)
    assert bool(limits.contains(np.asarray(snap.doll_angles[0])))
    # The gizmo is snapped back to the clamped pose, on the server and in the browser.
    snapped = joint_angles_to_gizmo_wxyz(clamped)
    assert _rot_gap(np.asarray(view.scene.gizmos[0].wxyz)[None], snapped[None]) < 1e-4
    page_q = "[o.quaternion.w, o.quaternion.x, o.quaternion.y, o.quaternion.z]"
    assert wait_until(
        lambda: _rot_gap(np.asarray(_node(page, "/doll/root/seg_0/gizmo", page_q))[None], snapped[None]) < 1e-3
    ), f"page gizmo at {_node(page, '/doll/root/seg_0/gizmo', page_q)}, clamped {snapped}"
    page.screenshot(path=str(tmp_path / "doll.png"))


def test_two_browsers_see_the_same_moving_robot(browser, station, tmp_path) -> None:
    """Two pages on one view, the robot driven through the controller's API (tunneling on a 0.6 m circle): while it
    moves both pages show the same segment poses (within what the robot moves in a fraction of a frame's lag), and
    once it stops both show exactly the pose the server drew, far from where it started."""
    controller = station.controller
    a = open_page(browser, station.view.url)
    b = open_page(browser, station.view.url)
    n = station.geometry.segments
    start, _ = _robot_pose(a, n)
    token = controller.acquire_lease("test-driver")  # after the pages load: the lease lapses without commands
    stop = threading.Event()

    def heartbeat() -> None:  # the hold-to-run heartbeat, 20 Hz
        while not stop.is_set():
            controller.set_drive(0.3, token=token)
            stop.wait(0.05)

    driver = threading.Thread(target=heartbeat, daemon=True)
    try:
        controller.set_mode("tunneling", {"turning_radius_m": 0.6}, token)
        driver.start()
        assert wait_until(lambda: station.snapshot().drive_active, timeout=15)
        tol_m, tol_q = 0.05, 0.05
        heads: list[np.ndarray] = []
        gaps: list[float] = []

        def agree() -> bool:
            # Two software-rendered pages apply the same updates a little apart: read both, back to back.
            (pa, qa), (pb, qb) = _robot_pose(a, n), _robot_pose(b, n)
            gaps.append(float(np.abs(pa - pb).max()))
            if gaps[-1] < tol_m and _rot_gap(qa, qb) < tol_q:
                heads.append(pa[0])
                return True
            return False

        for _ in range(6):
            time.sleep(0.5)
            assert wait_until(agree, timeout=5, period=0.02), f"the pages disagree by {gaps[-5:]} m"
        steps = np.linalg.norm(np.diff(np.array(heads), axis=0), axis=-1)
        # Between samples the robot moved more than the tolerance: the pages agree on a moving pose.
        assert bool(np.all(steps > tol_m)), f"head steps between samples {steps} m"
        a.screenshot(path=str(tmp_path / "browser_a.png"))
        b.screenshot(path=str(tmp_path / "browser_b.png"))
        stop.set()
        driver.join(timeout=2)
        controller.release_drive(token)
        assert wait_until(lambda: np.abs(station.snapshot().state.screw_speeds).max() < 0.05, timeout=10)
        time.sleep(0.5)
        server = np.array([seg.position for seg in station.view.scene.robot_segments])
        server_q = np.array([seg.wxyz for seg in station.view.scene.robot_segments])
        for pg in (a, b):
            assert wait_until(lambda pg=pg: np.abs(_robot_pose(pg, n)[0] - server).max() < 2e-3, timeout=5)
            assert _rot_gap(_robot_pose(pg, n)[1], server_q) < 2e-3
        assert np.linalg.norm(server[0] - start[0]) > 0.2, "the robot did not move"
    finally:
        stop.set()
        driver.join(timeout=2)
        controller.release_lease(token)
        a.close()
        b.close()
