"""robot_bridge: one interface to "the robot", whatever is behind it (simulator, segment network, recording).

Imports only :mod:`kinematics` of ours.
"""

from .base import BridgeError, RobotBridge, available_backends, make_backend, register_backend
from .types import ImuReading, LinkHealth, RobotCommand, RobotState

__all__ = [
    "BridgeError",
    "ImuReading",
    "LinkHealth",
    "RobotBridge",
    "RobotCommand",
    "RobotState",
    "available_backends",
    "make_backend",
    "register_backend",
]
