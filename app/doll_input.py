"""A doll plugged into the operator station itself (``arcsnake sim --doll i2c:1 --doll-config doll.toml``).

:class:`DollFeeder` reads the doll on its own thread at a fixed rate and hands every frame to
:meth:`app.controller.Controller.submit_doll_frame` in the very message form the WebSocket stream uses, so a local
doll and a streamed one go through the same parser, limits and staleness checks. A read that raises holds the
robot through the controller's stale-doll alarm (no frame arrives), and the feeder keeps trying.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any, Protocol

from voodoo.doll import DollFrame
from voodoo.stream import frame_to_message, hello_message

log = logging.getLogger(__name__)


class FrameSource(Protocol):
    """What the feeder reads: a doll (or the emulated demo doll)."""

    @property
    def joints(self) -> int: ...

    def read(self) -> DollFrame: ...

    def close(self) -> None: ...


class DollFeeder:
    """Read a local doll at ``rate_hz`` and feed the controller (thread; :meth:`start` / :meth:`stop`).

    Args:
        submit: the controller's ``submit_doll_frame``.
        doll: the opened doll.
        rate_hz: reads per second (the doll's sensors are read in one I2C transaction each).
        clock: monotonic seconds, for pacing.
    """

    def __init__(
        self,
        submit: Callable[[Any], Any],
        doll: FrameSource,
        rate_hz: float = 200.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (isinstance(rate_hz, int | float) and 0 < rate_hz <= 2000):
            raise ValueError(f"doll rate must be in (0, 2000] frames per second, got {rate_hz!r}")
        self.submit, self.doll, self.period, self.clock = submit, doll, 1.0 / rate_hz, clock
        self.frames = 0
        self.errors = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Announce the doll (its joint count is checked) and start reading."""
        self.submit(hello_message(self.doll.joints, "local doll"))
        self._thread = threading.Thread(target=self._run, name="arcsnake-doll", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_t = self.clock()
        while not self._stop.is_set():
            try:
                self.submit(frame_to_message(self.doll.read(), self.frames))
                self.frames += 1
            except Exception as exc:  # a bus error or a rejected frame: no frame this period, the alarm holds
                self.errors += 1
                if self.errors == 1 or self.errors % 1000 == 0:
                    log.warning("doll read failed (%d so far): %s", self.errors, exc)
            next_t += self.period
            delay = next_t - self.clock()
            if delay < -self.period:  # fell behind: do not burst
                next_t, delay = self.clock(), 0.0
            self._stop.wait(max(0.0, delay))

    def stop(self) -> None:
        """Stop reading and close the doll. Idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        close = getattr(self.doll, "close", None)
        if close is not None:
            close()
