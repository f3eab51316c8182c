"""The browser 3D view of the operator station (viser): robot, ghost, limit cones, prediction, virtual doll, panel.

See ``docs/view.md``. :class:`ViewServer` draws the controller's snapshots and calls its intents, nothing else.
"""

from .server import ViewServer

__all__ = ["ViewServer"]
