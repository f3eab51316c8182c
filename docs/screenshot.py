"""Make the README's screenshot: the real station (simulator, controller, view) driving a tunneling turn.

Run: ``python docs/screenshot.py`` (needs Debian's ``/usr/bin/chromium``). Writes ``docs/screenshot.png``.
Everything binds to 127.0.0.1 and is stopped before the script ends.
"""

from __future__ import annotations

import sys
import threading
import time
from io import BytesIO
from pathlib import Path

import numpy as np
from PIL import Image
from playwright.sync_api import sync_playwright

from app.station import Station, StationOptions
from app.view.chromium import CHROMIUM, CHROMIUM_ARGS

OUT = Path(__file__).resolve().parent / "screenshot.png"


def main() -> int:
    station = Station(StationOptions(port=0, view_port=0, terrain="gravel"))
    station.start()
    stop = threading.Event()
    try:
        c = station.controller
        token = c.acquire_lease("screenshot")
        c.set_mode("tunneling", {"turning_radius_m": 0.5}, token)

        def hold_drive() -> None:  # hold-to-run: a heartbeat well inside the 150 ms timeout
            while not stop.is_set():
                c.set_drive(0.6, token=token)
                stop.wait(0.05)

        threading.Thread(target=hold_drive, daemon=True).start()
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
            page = browser.new_page(viewport={"width": 1280, "height": 720})
            page.goto(station.view_url or "")
            time.sleep(9.0)  # let the robot drive part of its circle and leave a trail
            snap = c.latest_snapshot()
            icr = snap.predicted.icr_world if snap is not None else None
            centre = np.zeros(3) if icr is None else np.array([icr[0], icr[1], 0.0])
            station.view.set_follow(False)
            for client in station.view.server.get_clients().values():
                client.camera.position = centre + np.array([0.1, -1.55, 1.25])
                client.camera.look_at = centre + np.array([0.35, 0.0, 0.0])  # the panel covers the right
            time.sleep(3.0)
            for close in page.locator("button.mantine-Notification-closeButton").all():  # the software-WebGL notice
                close.click()
            shot = page.screenshot()
            browser.close()
        Image.open(BytesIO(shot)).convert("RGB").quantize(colors=160).save(OUT, optimize=True)
        print(f"wrote {OUT} ({OUT.stat().st_size // 1024} KiB)")
        return 0
    finally:
        stop.set()
        station.stop()


if __name__ == "__main__":
    sys.exit(main())
