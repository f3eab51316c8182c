"""Browser fixtures: a real controller served by a real ViewServer, and headless Chromium via Playwright.

Chromium is Debian's ``/usr/bin/chromium``. Without it the browser tests are skipped locally and fail in CI
(``CI=true``). The robot is the real simulator backend running in real time.
"""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from app.view.chromium import CHROMIUM, CHROMIUM_ARGS
from kinematics import PAPER_ROBOT, SnakeGeometry
from robot_bridge import make_backend

BROWSER_TEST_RATE_HZ = 12.0
"""Scene rate for the browser tests: headless Chromium renders WebGL in software on CI machines, and at 30+ Hz its
main thread has no time left for the hold button's timers; the rate itself is exercised by bench/view.py."""


def free_port() -> int:
    """A free TCP port on loopback."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Station:
    """Controller + bridge + ViewServer on loopback, for one test."""

    def __init__(self, geometry: SnakeGeometry = PAPER_ROBOT) -> None:
        from app.controller import Controller
        from app.view import ViewServer

        self.geometry = geometry
        self.bridge = make_backend("sim", geometry)
        self.bridge.connect()
        self.controller = Controller(geometry, self.bridge)
        self.controller.start()
        self.view = ViewServer(self.controller, host="127.0.0.1", port=free_port(), max_rate_hz=BROWSER_TEST_RATE_HZ)
        self.view.start()

    def snapshot(self):
        """The controller's newest snapshot."""
        return self.controller.latest_snapshot()

    def close(self) -> None:
        """Stop everything this station started."""
        self.view.stop()
        self.controller.stop()
        self.bridge.close()


@pytest.fixture
def station() -> Iterator[Station]:
    """A running station (controller, robot, view)."""
    st = Station()
    try:
        yield st
    finally:
        st.close()


@pytest.fixture(scope="session")
def browser():
    """Headless Debian Chromium; skipped locally without it, a failure in CI."""
    if not Path(CHROMIUM).exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{CHROMIUM} is missing: the CI image must install Debian's chromium package")
        pytest.skip(f"{CHROMIUM} not installed")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))
        try:
            yield b
        finally:
            b.close()


def open_page(browser, url: str):
    """A new page at ``url``, waiting until the robot's scene nodes exist in the client."""
    page = browser.new_page(viewport={"width": 960, "height": 600})
    page.goto(url)
    page.wait_for_function(
        "() => window.__viserMutable && window.__viserMutable.nodeRefFromName"
        " && window.__viserMutable.nodeRefFromName['/robot/seg_0/screw'] !== undefined",
        timeout=30000,
    )
    return page


@pytest.fixture
def page(browser, station):
    """A page connected to the station's view."""
    pg = open_page(browser, station.view.url)
    try:
        yield pg
    finally:
        pg.close()


def wait_until(predicate: Callable[[], bool], timeout: float = 10.0, period: float = 0.05) -> bool:
    """Poll ``predicate`` until true or ``timeout`` seconds pass; returns its last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())
