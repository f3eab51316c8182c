"""The one robot interface every backend implements, and the registry that picks a backend by name.

The app talks only to :class:`RobotBridge`; it never learns whether a simulator, the segment network or a
recording is behind it. A backend registers itself with :func:`register_backend` so ``--robot NAME`` finds it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from kinematics import SnakeGeometry

from .types import RobotCommand, RobotState

StateListener = Callable[[RobotState], None]


class BridgeError(RuntimeError):
    """A backend cannot do what was asked (not connected, wrong segment count, unknown backend...)."""


@runtime_checkable
class RobotBridge(Protocol):
    """What the operator station needs from "the robot".

    Lifecycle: ``connect()`` once, then any number of ``send()`` / ``latest_state()`` calls from the control
    tick's thread, then ``close()`` (idempotent). Listeners added with ``subscribe`` are called from the
    backend's own thread with every new state; they must return quickly and never block.
    """

    name: str
    """Registry name of the backend (``"sim"``, ``"ros2"``, ``"replay"``...)."""
    geometry: SnakeGeometry
    """The robot's description; its segment count fixes every array's shape."""

    def connect(self) -> None:
        """Open the link (start threads, join the network). Raises :class:`BridgeError` on failure."""
        ...

    def send(self, command: RobotCommand) -> None:
        """Queue one command for the robot. Commands must have already passed the app's safety filter."""
        ...

    def latest_state(self) -> RobotState | None:
        """The newest telemetry, or ``None`` before the first arrives."""
        ...

    def subscribe(self, listener: StateListener) -> Callable[[], None]:
        """Call ``listener`` with each new state; returns a function that unsubscribes."""
        ...

    def close(self) -> None:
        """Stop the backend and release its resources; safe to call twice."""
        ...


BackendFactory = Callable[..., RobotBridge]
_BACKENDS: dict[str, BackendFactory] = {}


def register_backend(name: str) -> Callable[[BackendFactory], BackendFactory]:
    """Class decorator: make a backend available as ``--robot NAME``."""

    def deco(factory: BackendFactory) -> BackendFactory:
        _BACKENDS[name] = factory
        return factory

    return deco


def available_backends() -> list[str]:
    """Names of the registered backends."""
    _import_builtin_backends()
    return sorted(_BACKENDS)


def make_backend(name: str, geometry: SnakeGeometry, **options: Any) -> RobotBridge:
    """Build (but do not connect) the backend registered as ``name``.

    Raises:
        BridgeError: no such backend; the message lists the known ones.
    """
    _import_builtin_backends()
    try:
        factory = _BACKENDS[name]
    except KeyError:
        raise BridgeError(f"unknown robot backend {name!r}; available: {', '.join(sorted(_BACKENDS))}") from None
    return factory(geometry=geometry, **options)


def _import_builtin_backends() -> None:
    # Importing a backend's package registers it. Imported late because the backends import this module.
    import importlib

    importlib.import_module("robot_bridge.sim")
