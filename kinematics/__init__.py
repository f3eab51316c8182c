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
from .predict import MotionPrediction, Regime, predict_motion, regime_wishes
from .resistive import TwistSolution, instantaneous_centre, solve_planar_twist

__all__ = [
    "PAPER_ROBOT",
    "PITCH",
    "YAW",
    "GeometryError",
    "JointRange",
    "MotionPrediction",
    "Regime",
    "SnakeGeometry",
    "SnakePoses",
    "TwistSolution",
    "deflection_from_planar",
    "forward_kinematics",
    "geometry_from_dict",
    "geometry_to_dict",
    "instantaneous_centre",
    "joint_angles_from_direction",
    "joint_direction",
    "load_geometry",
    "planar_from_deflection",
    "planar_pose_to_rotation",
    "predict_motion",
    "regime_wishes",
    "save_geometry",
    "solve_planar_twist",
    "ujoint_rotation",
    "wrap_angle",
]
