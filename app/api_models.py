"""Pydantic models of the REST/WebSocket API, built from the controller's own records.

One source of truth:

* request models for ``PUT /mode`` and ``PUT /drive`` are *generated* from the parameter tables of
  :mod:`app.modes` (:data:`~app.modes.DRIVE_PARAMS`, :data:`~app.modes.MODE_PARAMS`), so their bounds, types and
  descriptions are the ones the controller checks; the mode names come from :data:`app.snapshot.MODES`;
* response models are filled from the controller's records by converters: :meth:`StateModel.from_snapshot`
  (a :class:`app.snapshot.Snapshot`) and :meth:`RobotModel.from_geometry` (a :class:`kinematics.SnakeGeometry`).

All models reject unknown keys, wrong JSON types (strings for numbers, booleans for numbers) and NaN/infinity.
Units are SI and radians unless a key says ``_deg``.
"""

from __future__ import annotations

import math
from typing import Any, Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, create_model

from kinematics import JointRange, SnakeGeometry

from .modes import DRIVE_PARAMS, MODE_PARAMS, ParamSpec, regime_for_mode
from .snapshot import Mode, Prediction, Snapshot

_STRICT = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False)


def _field_from_spec(spec: ParamSpec, *, required: bool) -> tuple[Any, Any]:
    """A pydantic ``(type, Field)`` pair for one :class:`app.modes.ParamSpec`."""
    base: Any = float if spec.kind == "number" else str
    annotation: Any = Optional[base] if spec.nullable else base  # noqa: UP045 - create_model needs a runtime type
    bounds: dict[str, float] = {}
    if spec.minimum is not None:
        bounds["gt" if spec.exclusive_minimum else "ge"] = spec.minimum
    if spec.maximum is not None:
        bounds["le"] = spec.maximum
    default = ... if required else None
    return annotation, Field(default, description=spec.description, **bounds)


class _Request(BaseModel):
    model_config = _STRICT


DriveRequest = create_model(
    "DriveRequest",
    __base__=_Request,
    __doc__="PUT /drive: the drive and hold-to-run heartbeat. Omitted keys keep their value; "
    "turning_radius_m null = straight. Repeat at least every heartbeat_timeout_s while driving.",
    **{k: _field_from_spec(s, required=(k == "speed")) for k, s in DRIVE_PARAMS.items()},
)

ModeRequest = create_model(
    "ModeRequest",
    __base__=_Request,
    __doc__="PUT /mode: the mode and its parameters; parameters not given take the mode's defaults.",
    mode=(Mode, Field(..., description="the mode to switch to")),
    **{k: _field_from_spec(s, required=False) for k, s in MODE_PARAMS.items()},
)


class JointsRequest(_Request):
    """PUT /joints: puppet joint angles from an API client (radians; must lie inside the robot's limits)."""

    pitch: list[float] = Field(..., description="pitch deflection per joint, radians, head joint first")
    yaw: list[float] = Field(..., description="yaw deflection per joint, radians (positive bends left)")
    mask: list[bool] | None = Field(None, description="which joints are meant (others keep their command)")


class ControlRequest(_Request):
    """POST /control: ask for the operator lease."""

    client_id: str = Field("api", min_length=1, max_length=64, description="a name for people")
    secret: str | None = Field(None, description="the operator secret (needed when bound beyond loopback)")


class TerrainRequest(_Request):
    """PUT /sim/terrain."""

    name: str = Field(..., description="a terrain name from GET /robot (terrains)")


class LeaseModel(BaseModel):
    """The lease granted by POST /control."""

    token: str = Field(description="send as 'Authorization: Bearer <token>' on every command")
    client_id: str
    lease_timeout_s: float = Field(description="the lease lapses this long after the last command")
    heartbeat_timeout_s: float = Field(description="hold-to-run: repeat PUT /drive at least this often")


class Ack(BaseModel):
    """A command was accepted (it takes effect at the next control tick)."""

    ok: bool = True
    message: str = ""


class ErrorModel(BaseModel):
    """Every 4xx: ``detail`` says what was wrong and what was expected."""

    detail: str
    code: str
    errors: list[dict[str, Any]] | None = None


# --------------------------------------------------------------------------------------------- responses
class LimitModel(BaseModel):
    """A joint range, radians."""

    shape: Literal["box", "ellipse"]
    pitch_min_rad: float
    pitch_max_rad: float
    yaw_min_rad: float
    yaw_max_rad: float

    @classmethod
    def from_range(cls, rng: JointRange) -> LimitModel:
        """From a :class:`kinematics.JointRange`."""
        return cls(
            shape=rng.shape,
            pitch_min_rad=rng.pitch_min_rad,
            pitch_max_rad=rng.pitch_max_rad,
            yaw_min_rad=rng.yaw_min_rad,
            yaw_max_rad=rng.yaw_max_rad,
        )


class RobotModel(BaseModel):
    """GET /robot: the geometry and what this station offers."""

    name: str
    backend: str
    segments: int
    joints: int
    half_pitch_m: float = Field(description="l: body centre to joint centre")
    screw_radius_m: float
    blade_tip_radius_m: float
    screw_lead_m: float
    max_screw_speed_rad_s: float
    screw_handedness: list[int]
    body_length_m: float
    ujoint_length_m: float
    limits: dict[str, LimitModel] = Field(description="'robot' and 'doll' joint ranges")
    modes: list[str]
    gaits: list[str]
    terrains: list[str] = Field(description="simulator terrains (empty for other backends)")
    rate_hz: float
    heartbeat_timeout_s: float
    lease_timeout_s: float

    @classmethod
    def from_geometry(cls, geometry: SnakeGeometry, **station: Any) -> RobotModel:
        """From the geometry plus the station's fields (backend, modes, gaits, terrains, rates)."""
        return cls(
            name=geometry.name,
            segments=geometry.segments,
            joints=geometry.joints,
            half_pitch_m=geometry.half_pitch_m,
            screw_radius_m=geometry.screw_radius_m,
            blade_tip_radius_m=geometry.blade_tip_radius_m,
            screw_lead_m=geometry.screw_lead_m,
            max_screw_speed_rad_s=geometry.max_screw_speed_rad_s,
            screw_handedness=list(geometry.screw_handedness),
            body_length_m=geometry.body_length_m,
            ujoint_length_m=geometry.ujoint_length_m,
            limits={
                "robot": LimitModel.from_range(geometry.robot_limits),
                "doll": LimitModel.from_range(geometry.doll_limits),
            },
            **station,
        )


def _floats(a: np.ndarray | None) -> list[float] | None:
    return None if a is None else [float(x) for x in np.asarray(a, dtype=float).ravel()]


def _opt(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


class JointsModel(BaseModel):
    """Joint angles (radians), head joint first."""

    pitch: list[float]
    yaw: list[float]

    @classmethod
    def from_array(cls, q: np.ndarray) -> JointsModel:
        """From an ``(n - 1, 2)`` ``[pitch, yaw]`` array."""
        q = np.asarray(q, dtype=float)
        return cls(pitch=q[:, 0].tolist(), yaw=q[:, 1].tolist())


class MeasuredJointsModel(JointsModel):
    """Measured joints: angles (rad), rates (rad/s), compliance and faults."""

    pitch_velocity: list[float]
    yaw_velocity: list[float]
    compliant: list[bool]
    faults: list[str | None]


class TargetsModel(JointsModel):
    """The command sent this tick, after the safety filter."""

    compliant: list[bool]
    screws: list[float] = Field(description="screw speed targets, rad/s")
    robot_state: str
    stamp: float
    sent: bool


class ScrewsModel(BaseModel):
    """Measured screws: shell speeds (rad/s), motor currents (A)."""

    velocity: list[float]
    current_a: list[float]


class PoseModel(BaseModel):
    """The head segment centre's planar world pose (m, rad) and every segment centre (m)."""

    x: float
    y: float
    heading: float
    segments: list[list[float]] | None


class PredictionModel(BaseModel):
    """A motion prediction (:func:`kinematics.predict_motion`)."""

    turning_radius_m: float | None = Field(description="signed, + = left; null when straight or still")
    icr: list[float] | None = Field(description="centre of rotation in the head frame (x forward, y left), m")
    icr_world: list[float] | None = Field(description="the same centre in the world frame, m")
    twist: list[float] = Field(description="head twist (forward m/s, left m/s, yaw rate rad/s), head frame")

    @classmethod
    def from_prediction(cls, p: Prediction) -> PredictionModel:
        """From a :class:`app.snapshot.Prediction`."""
        return cls(
            turning_radius_m=_opt(p.turning_radius_m),
            icr=_floats(p.icr_head),
            icr_world=_floats(p.icr_world),
            twist=_floats(p.twist) or [],
        )


class LivePredictionModel(PredictionModel):
    """Prediction from the commanded targets, plus the prediction from the measured state and the fitted path."""

    measured: PredictionModel | None = Field(description="from the measured state (where it goes)")
    fitted_radius_m: float | None = Field(description="radius of a circle fitted to the recent head path")
    fitted_center_world: list[float] | None
    regime: Literal["screw", "wheel"]
    nominal_drive: bool = Field(
        description="screws stopped: the prediction assumes full forward drive with the mode's screw pattern"
    )


class LinkModel(BaseModel):
    """Health of the robot link."""

    connected: bool
    round_trip_ms: float | None
    data_age_s: float
    telemetry_age_s: float | None = Field(description="since the newest telemetry arrived (controller clock)")
    segments_online: list[bool]
    dropped_messages: int


class AlarmModel(BaseModel):
    """An active alarm."""

    code: str
    message: str
    severity: Literal["info", "warning", "error"]


class StateModel(BaseModel):
    """GET /state and each WS /stream message: the latest snapshot."""

    seq: int
    stamp: float = Field(description="controller clock of the tick, s")
    mode: Mode
    mode_params: dict[str, float | str | None]
    estop: bool
    drive_active: bool = Field(description="screws may turn (hold-to-run fresh, no e-stop, no alarm, no transition)")
    transition: bool
    heartbeat_stamp: float | None = Field(description="controller clock of the last drive command, s; null = released")
    joints: MeasuredJointsModel | None
    targets: TargetsModel
    screws: ScrewsModel | None
    pose: PoseModel | None
    prediction: LivePredictionModel
    link: LinkModel | None
    alarms: list[AlarmModel]
    doll: JointsModel | None
    doll_source: str | None
    doll_age_s: float | None = Field(description="since the latest puppet angles arrived (controller clock), s")
    backend: str
    terrain: str | None
    lease_holder: str | None
    rate_hz: float

    @classmethod
    def from_snapshot(cls, s: Snapshot) -> StateModel:
        """Convert a :class:`app.snapshot.Snapshot`."""
        st = s.state
        cmd = s.command
        joints = screws = link = None
        if st is not None:
            comp = st.compliant if st.compliant.shape[0] else np.zeros(st.joint_angles.shape[0], dtype=bool)
            qd = np.asarray(st.joint_velocities, dtype=float)
            joints = MeasuredJointsModel(
                pitch=_floats(st.joint_angles[:, 0]) or [],
                yaw=_floats(st.joint_angles[:, 1]) or [],
                pitch_velocity=_floats(qd[:, 0]) or [],
                yaw_velocity=_floats(qd[:, 1]) or [],
                compliant=[bool(c) for c in comp],
                faults=list(st.joint_faults),
            )
            screws = ScrewsModel(velocity=_floats(st.screw_speeds) or [], current_a=_floats(st.screw_currents_a) or [])
            link = LinkModel(
                connected=st.link.connected,
                round_trip_ms=_opt(st.link.round_trip_ms),
                data_age_s=float(st.link.data_age_s),
                telemetry_age_s=_opt(s.telemetry_age_s),
                segments_online=[bool(x) for x in st.link.segments_online],
                dropped_messages=int(st.link.dropped_messages),
            )
        pose = None
        if s.head_pose is not None:
            segs = None
            if s.segment_positions_world is not None:
                segs = [[float(v) for v in row] for row in np.asarray(s.segment_positions_world, dtype=float)]
            pose = PoseModel(x=s.head_pose.x, y=s.head_pose.y, heading=s.head_pose.heading, segments=segs)
        pred = PredictionModel.from_prediction(s.predicted)
        prediction = LivePredictionModel(
            **pred.model_dump(),
            measured=None if s.measured is None else PredictionModel.from_prediction(s.measured),
            fitted_radius_m=_opt(s.fitted_radius_m),
            fitted_center_world=_floats(s.fitted_center_world),
            regime=regime_for_mode(s.mode),
            nominal_drive=s.predicted.nominal_drive,
        )
        q = np.asarray(cmd.joint_targets, dtype=float)
        return cls(
            seq=s.seq,
            stamp=s.stamp,
            mode=s.mode,
            mode_params=dict(s.mode_params),
            estop=s.estop,
            drive_active=s.drive_active,
            transition=s.transition,
            heartbeat_stamp=_opt(s.heartbeat_stamp),
            joints=joints,
            targets=TargetsModel(
                pitch=q[:, 0].tolist(),
                yaw=q[:, 1].tolist(),
                compliant=[bool(c) for c in cmd.compliant],
                screws=_floats(cmd.screw_speeds) or [],
                robot_state=cmd.robot_state,
                stamp=float(cmd.stamp),
                sent=s.command_sent,
            ),
            screws=screws,
            pose=pose,
            prediction=prediction,
            link=link,
            alarms=[AlarmModel(code=a.code, message=a.message, severity=a.severity) for a in s.alarms],
            doll=None if s.doll_angles is None else JointsModel.from_array(s.doll_angles),
            doll_source=s.doll_source,
            doll_age_s=_opt(s.doll_age_s),
            backend=s.backend,
            terrain=s.terrain,
            lease_holder=s.lease_holder,
            rate_hz=s.rate_hz,
        )
