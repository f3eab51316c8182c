"""ARCSnake kinematics: pure numpy, no I/O, no threads, and nothing else of ours imported.

See :mod:`kinematics.conventions` for the frames, joint-angle order and sign conventions every function uses.
"""

from .conventions import (
    PITCH,
    YAW,
    deflection_from_planar,
    joint_angles_from_direction,
    joint_direction,
    planar_from_deflection,
    ujoint_rotation,
    wrap_angle,
)
from .fk import SnakePoses, forward_kinematics, planar_pose_to_rotation
from .geometry import (
    PAPER_ROBOT,
    GeometryError,
    JointRange,
    SnakeGeometry,
    geometry_from_dict,
    geometry_to_dict,
    load_geometry,
    save_geometry,
)

__all__ = [
    "PAPER_ROBOT",
    "PITCH",
    "YAW",
    "GeometryError",
    "JointRange",
    "SnakeGeometry",
    "SnakePoses",
    "deflection_from_planar",
    "forward_kinematics",
    "geometry_from_dict",
    "geometry_to_dict",
    "joint_angles_from_direction",
    "joint_direction",
    "load_geometry",
    "planar_from_deflection",
    "planar_pose_to_rotation",
    "save_geometry",
    "ujoint_rotation",
    "wrap_angle",
]
