"""Emulated station-to-robot link: latency with jitter, message loss and injected faults (Sec. IV-A).

The paper measured a round trip of ``8.85 +- 0.11 ms`` to the first BeagleBone and ``+0.31 ms`` per further one
along the daisy chain. We model the round trip to the tail (the farthest segment answers last) as
``round_trip_ms + per_segment_ms * (n - 1)`` plus Gaussian jitter, split evenly between the command going down
and the telemetry coming back. A command is applied once its down-link delay has elapsed in simulation time; a
telemetry frame is stamped with its measurement time and its age includes the up-link delay.

Loss: each command and each telemetry frame is lost with ``loss_probability`` (seeded); a lost command leaves the
robot on its previous command, a lost frame leaves the station on its previous state.

Faults (from config, or injected at run time):

* ``joint_stuck`` (joint index): the joint stops moving on both axes and reports ``"stuck"``.
* ``encoder_dropout`` (joint index): its angle reading freezes at the last good value, its rate reads 0 and it
  reports ``"encoder dropout"``; the robot's joint controller holds the joint where it is (it cannot trust the
  reading).
* ``segment_offline`` (segment index): no telemetry from that segment (its readings are NaN), its screw stops and
  its U-joint holds (its controller no longer hears commands); ``LinkHealth.segments_online`` is False for it and
  ``connected`` is False. The joint it drives (``index - 1``, its head-side U-joint) reports ``"segment offline"``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .config import FAULT_KINDS, FaultConfig, LinkConfig


@dataclass(frozen=True)
class ActiveFaults:
    """Which faults are active now; boolean masks over joints ``(n - 1,)`` and segments ``(n,)``."""

    stuck: np.ndarray
    dropout: np.ndarray
    offline: np.ndarray

    @cached_property
    def any_stuck(self) -> bool:
        """Whether any joint is stuck."""
        return bool(self.stuck.any())

    @cached_property
    def any_dropout(self) -> bool:
        """Whether any joint encoder has dropped out."""
        return bool(self.dropout.any())

    @cached_property
    def any_offline(self) -> bool:
        """Whether any segment is offline."""
        return bool(self.offline.any())

    @cached_property
    def texts(self) -> tuple[str | None, ...]:
        """:meth:`joint_faults`, computed once per snapshot."""
        return self.joint_faults()

    def joint_faults(self) -> tuple[str | None, ...]:
        """Per-joint fault text for :class:`robot_bridge.RobotState` (the first that applies)."""
        out: list[str | None] = []
        for k in range(self.stuck.shape[0]):
            if self.offline[k + 1]:
                out.append("segment offline")
            elif self.stuck[k]:
                out.append("stuck")
            elif self.dropout[k]:
                out.append("encoder dropout")
            else:
                out.append(None)
        return tuple(out)


class LinkEmulator:
    """Delays, loses and faults messages between the station and the simulated robot (simulation time, s)."""

    def __init__(self, config: LinkConfig, segments: int, rng: np.random.Generator) -> None:
        self.config = config
        self.segments = segments
        self.rng = rng
        self._scheduled: list[FaultConfig] = []
        self.reset()

    def reset(self) -> None:
        """Empty queues; counters to zero; faults cleared (scheduled config faults are kept)."""
        n = self.segments
        self._commands: deque[tuple[float, object]] = deque()
        self.dropped = 0
        self.last_round_trip_ms: float | None = None
        self._stuck = np.zeros(n - 1, dtype=bool)
        self._dropout = np.zeros(n - 1, dtype=bool)
        self._offline = np.zeros(n, dtype=bool)
        self._snapshot: ActiveFaults | None = None

    # ------------------------------------------------------------------------------------------- latency
    @property
    def mean_round_trip_ms(self) -> float:
        """Mean round trip to the farthest segment, ms (Sec. IV-A)."""
        return self.config.round_trip_ms + self.config.per_segment_ms * (self.segments - 1)

    def sample_round_trip_ms(self) -> float:
        """One jittered round trip, ms (never below half the mean)."""
        rt = self.mean_round_trip_ms + float(self.rng.normal(0.0, self.config.jitter_ms))
        return max(rt, 0.5 * self.mean_round_trip_ms)

    def lost(self) -> bool:
        """Draw whether one message is lost (counts it)."""
        p = self.config.loss_probability
        if p <= 0.0:
            return False
        if float(self.rng.random()) < p:
            self.dropped += 1
            return True
        return False

    # ------------------------------------------------------------------------------------------- commands
    def push_command(self, now_s: float, command: object) -> None:
        """Queue a command sent at ``now_s``; it arrives after the down-link half of a round trip."""
        if self.lost():
            return
        rt = self.sample_round_trip_ms()
        self.last_round_trip_ms = rt
        self._commands.append((now_s + 0.5e-3 * rt, command))

    def pop_arrived(self, until_s: float) -> object | None:
        """The newest command that has arrived by ``until_s`` (older ones are superseded), or ``None``."""
        newest = None
        while self._commands and self._commands[0][0] <= until_s:
            newest = self._commands.popleft()[1]
        return newest

    # ------------------------------------------------------------------------------------------- faults
    def schedule(self, faults: tuple[FaultConfig, ...]) -> None:
        """Faults from config, activated by :meth:`activate_due` once their ``at_s`` has passed."""
        self._scheduled = list(faults)

    def activate_due(self, now_s: float) -> None:
        """Activate every scheduled fault whose start time has come."""
        for fault in self._scheduled:
            if fault.at_s <= now_s:
                self.inject(fault.kind, fault.index)

    def inject(self, kind: str, index: int) -> None:
        """Start a fault now. Raises ``ValueError`` for an unknown kind or an index out of range."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind {kind!r}; expected one of {FAULT_KINDS}")
        masks = {"segment_offline": self._offline, "joint_stuck": self._stuck, "encoder_dropout": self._dropout}
        target = masks[kind]
        if not 0 <= index < target.shape[0]:
            what = "segment" if kind == "segment_offline" else "joint"
            raise ValueError(f"{kind}: {what} index {index} out of range 0..{target.shape[0] - 1}")
        if not target[index]:
            target[index] = True
            self._snapshot = None

    def clear(self, kind: str | None = None) -> None:
        """Clear all faults (or those of one kind), including scheduled ones."""
        if kind in (None, "joint_stuck"):
            self._stuck[:] = False
        if kind in (None, "encoder_dropout"):
            self._dropout[:] = False
        if kind in (None, "segment_offline"):
            self._offline[:] = False
        self._snapshot = None
        self._scheduled = [f for f in self._scheduled if kind is not None and f.kind != kind]

    @property
    def faults(self) -> ActiveFaults:
        """Snapshot of the active faults (the same object until a fault starts or is cleared)."""
        if self._snapshot is None:
            masks = [m.copy() for m in (self._stuck, self._dropout, self._offline)]
            for m in masks:
                m.setflags(write=False)
            self._snapshot = ActiveFaults(*masks)
        return self._snapshot
