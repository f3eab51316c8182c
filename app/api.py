"""The REST/WebSocket API of the operator station (FastAPI, served by uvicorn), versioned under ``/api/v1``.

Every endpoint is a thin shell over :class:`app.controller.Controller`: requests are validated by the models of
:mod:`app.api_models` (generated from the controller's own parameter tables) and by the controller itself, which
raises :class:`app.leases.ControlError` with a message for people; every refusal is a 4xx JSON body
``{"detail": "...", "code": "..."}`` and changes nothing. Reading needs no lease; commands need
``Authorization: Bearer <token>`` from ``POST /control``, except ``POST /estop`` which anybody may press.

``WS /stream`` sends each published snapshot as :class:`app.api_models.StateModel` JSON. The controller's tick
only hands the snapshot to a latest-only slot and wakes the event loop; each client's coroutine sends the newest
snapshot when it is ready for one, so a slow client skips snapshots and never slows the tick or other clients.

``WS /doll`` takes the physical doll's stream (:mod:`voodoo.stream`): every message goes through
:meth:`Controller.submit_doll_frame`; a bad one is answered ``{"error": "..."}`` and the connection stays open.
Where the station requires an operator secret it must be given as ``?secret=...``.

See ``docs/api.md`` for a walk-through.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import logging
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Annotated, Any, Protocol

from fastapi import APIRouter, Depends, FastAPI, Header, Request, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from kinematics import SnakeGeometry

from .api_models import (
    Ack,
    ControlRequest,
    DriveRequest,
    ErrorModel,
    JointsRequest,
    LeaseModel,
    ModeRequest,
    RobotModel,
    StateModel,
    TerrainRequest,
)
from .controller import KEEP, Controller
from .leases import ControlError
from .modes import gait_names
from .snapshot import MODES, Snapshot

log = logging.getLogger(__name__)

DOLL_IDLE_TIMEOUT_S = 2.0
"""``WS /doll`` closes a stream that has sent nothing for this long (the robot holds after 250 ms anyway)."""

API_PREFIX = "/api/v1"


class StationLike(Protocol):
    """What :func:`create_app` needs of the station."""

    controller: Controller
    geometry: SnakeGeometry


class SnapshotHub:
    """Hands snapshots from the tick thread to the event loop: latest-only, one JSON encoding per snapshot.

    :meth:`publish` runs on the tick thread and costs a store plus, at most once per loop turn, a
    ``call_soon_threadsafe``; waiters in the loop wake on the newest snapshot.
    """

    def __init__(self) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None
        self._snapshot: Snapshot | None = None
        self._event: asyncio.Event | None = None
        self._wake_pending = False
        self._json: tuple[int, str] | None = None

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """Bind to the serving event loop (at startup)."""
        self._loop = loop
        self._event = asyncio.Event()

    def publish(self, snapshot: Snapshot) -> None:
        """Controller listener (tick thread): keep the newest snapshot and wake the loop once."""
        self._snapshot = snapshot
        loop = self._loop
        if loop is not None and not self._wake_pending:
            self._wake_pending = True
            with contextlib.suppress(RuntimeError):  # the loop is closing
                loop.call_soon_threadsafe(self._wake)

    def _wake(self) -> None:
        self._wake_pending = False
        event, self._event = self._event, asyncio.Event()
        if event is not None:
            event.set()

    async def next_after(self, seq: int) -> Snapshot:
        """The newest snapshot with ``seq`` above ``seq`` (waits for one)."""
        while True:
            event = self._event
            snap = self._snapshot
            if snap is not None and snap.seq > seq:
                return snap
            assert event is not None, "SnapshotHub.attach was not called"
            await event.wait()

    def json_of(self, snapshot: Snapshot) -> str:
        """``StateModel`` JSON of a snapshot, encoded once however many clients read it."""
        cached = self._json
        if cached is not None and cached[0] == snapshot.seq:
            return cached[1]
        text = StateModel.from_snapshot(snapshot).model_dump_json()
        self._json = (snapshot.seq, text)
        return text


def _error(status: int, detail: str, code: str, errors: list[dict[str, Any]] | None = None) -> JSONResponse:
    body: dict[str, Any] = {"detail": detail, "code": code}
    if errors is not None:
        body["errors"] = errors
    return JSONResponse(status_code=status, content=body)


def _describe_validation(exc: RequestValidationError) -> tuple[int, str, list[dict[str, Any]]]:
    """A 4xx status and one readable sentence for pydantic's errors (400 for malformed JSON, else 422)."""
    parts: list[str] = []
    clean: list[dict[str, Any]] = []
    status = 422
    for err in exc.errors():
        loc = [str(x) for x in err.get("loc", ()) if x != "body"]
        where = ".".join(loc) or "body"
        kind = err.get("type", "")
        if kind == "json_invalid":
            status = 400
            parts.append(f"the body is not valid JSON ({err.get('ctx', {}).get('error', 'parse error')})")
        elif kind == "missing":
            parts.append(f"{where}: missing (required)")
        elif kind == "extra_forbidden":
            parts.append(f"{where}: unknown key")
        elif kind == "model_attributes_type" and isinstance(err.get("input"), bytes | str):
            status = 400  # the body reached us as text: it was not sent as JSON
            parts.append("the body must be a JSON object, sent with 'Content-Type: application/json'")
        else:
            got = err.get("input")
            shown = json.dumps(got) if isinstance(got, int | float | str | bool | None) else type(got).__name__
            parts.append(f"{where}: {err.get('msg', 'invalid')} (got {shown})")
        clean.append({"loc": loc, "type": kind, "msg": err.get("msg", "")})
    if not parts:
        parts.append("invalid request")
    return status, "; ".join(parts), clean


def _bearer(
    authorization: Annotated[str | None, Header(description="'Bearer <token>' from POST /control")] = None,
) -> str | None:
    """The lease token from the ``Authorization`` header (``None`` when absent or not a Bearer token)."""
    if not authorization:
        return None
    scheme, _, token = authorization.partition(" ")
    return token.strip() or None if scheme.lower() == "bearer" else None


_ERRORS: dict[int | str, dict[str, Any]] = {
    400: {"model": ErrorModel, "description": "malformed JSON"},
    401: {"model": ErrorModel, "description": "no lease (or a wrong or lapsed token)"},
    409: {"model": ErrorModel, "description": "conflicts with the current state"},
    422: {"model": ErrorModel, "description": "a value of the wrong type or out of range"},
}


def create_app(station: StationLike) -> FastAPI:
    """The FastAPI application for a station (its controller and geometry).

    The app subscribes to the controller's snapshots for its lifetime (startup to shutdown).
    """
    controller = station.controller
    geometry = station.geometry
    hub = SnapshotHub()

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        hub.attach(asyncio.get_running_loop())
        latest = controller.latest_snapshot()
        if latest is not None:
            hub.publish(latest)
        unsubscribe = controller.subscribe(hub.publish)
        try:
            yield
        finally:
            unsubscribe()

    app = FastAPI(
        title="ARCSnake operator station",
        version="1",
        description="Teleoperation of ARCSnake-class screw snake robots. SI units and radians unless a key says "
        "_deg. Commands need a lease: POST /api/v1/control, then 'Authorization: Bearer <token>'.",
        lifespan=lifespan,
    )
    app.state.hub = hub

    @app.exception_handler(ControlError)
    async def _control_error(_request: Request, exc: ControlError) -> JSONResponse:
        return _error(exc.status, str(exc), exc.code)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        status, detail, errors = _describe_validation(exc)
        return _error(status, detail, "malformed_json" if status == 400 else "invalid", errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail)
        if exc.status_code == 404:
            detail = f"{detail}: no such endpoint; see /docs for the API under {API_PREFIX}"
        elif exc.status_code == 405:
            detail = f"{detail}: this endpoint does not take that HTTP method; see /docs"
        return _error(exc.status_code, detail, "http")

    api = APIRouter(prefix=API_PREFIX, responses=_ERRORS)

    def latest() -> Snapshot:
        snap = controller.latest_snapshot()
        if snap is None:
            raise ControlError("the controller has not ticked yet; try again in a moment", status=409, code="starting")
        return snap

    @api.get("/robot", response_model=RobotModel, summary="Geometry, limits and what this station offers")
    def get_robot() -> RobotModel:
        cfg = controller.config
        return RobotModel.from_geometry(
            geometry,
            backend=getattr(controller.bridge, "name", "?"),
            modes=list(MODES),
            gaits=list(gait_names()),
            terrains=list(controller.terrains()),
            rate_hz=controller.rate_hz,
            heartbeat_timeout_s=cfg.heartbeat_timeout_s,
            lease_timeout_s=cfg.lease_timeout_s,
        )

    @api.get("/state", response_model=StateModel, summary="The latest snapshot")
    def get_state() -> StateModel:
        return StateModel.from_snapshot(latest())

    @api.post("/control", response_model=LeaseModel, summary="Obtain the operator lease (409 while held)")
    def post_control(request: Request, body: ControlRequest | None = None) -> LeaseModel:
        body = body or ControlRequest()
        client = request.client
        client_id = body.client_id if body.client_id != "api" or client is None else f"api@{client.host}"
        token = controller.acquire_lease(client_id, body.secret)
        cfg = controller.config
        return LeaseModel(
            token=token,
            client_id=client_id,
            lease_timeout_s=cfg.lease_timeout_s,
            heartbeat_timeout_s=cfg.heartbeat_timeout_s,
        )

    @api.delete("/control", response_model=Ack, summary="Release the lease")
    def delete_control(token: Annotated[str | None, Depends(_bearer)]) -> Ack:
        controller.release_lease(token)
        return Ack(message="control released")

    @api.put("/mode", response_model=Ack, summary="Switch mode (joints move there rate-limited)")
    def put_mode(body: ModeRequest, token: Annotated[str | None, Depends(_bearer)]) -> Ack:  # type: ignore[valid-type]
        params = body.model_dump(exclude={"mode"}, exclude_unset=True)
        controller.set_mode(body.mode, params, token)
        return Ack(message=f"mode {body.mode}")

    @api.put("/drive", response_model=Ack, summary="Drive; also the hold-to-run heartbeat")
    def put_drive(body: DriveRequest, token: Annotated[str | None, Depends(_bearer)]) -> Ack:  # type: ignore[valid-type]
        given = body.model_dump(exclude_unset=True)
        controller.set_drive(
            given["speed"],
            given.get("turning_radius_m", KEEP),
            given.get("theta_m_deg", KEEP),
            given.get("steering", KEEP),
            token=token,
        )
        return Ack(message=f"repeat within {controller.config.heartbeat_timeout_s} s to keep driving")

    @api.delete("/drive", response_model=Ack, summary="Release the drive (screws stop)")
    def delete_drive(token: Annotated[str | None, Depends(_bearer)]) -> Ack:
        controller.release_drive(token)
        return Ack(message="drive released")

    @api.put("/joints", response_model=Ack, summary="Puppet joint angles from a client (radians)")
    def put_joints(body: JointsRequest, token: Annotated[str | None, Depends(_bearer)]) -> Ack:
        n_j = geometry.joints
        if len(body.pitch) != n_j or len(body.yaw) != n_j:
            raise ControlError(
                f"pitch and yaw: expected {n_j} numbers each (one per joint), got {len(body.pitch)} and {len(body.yaw)}"
            )
        angles = [[p, y] for p, y in zip(body.pitch, body.yaw, strict=True)]
        controller.set_puppet_joints(angles, body.mask, "api", token)
        mode = controller.latest_snapshot().mode if controller.latest_snapshot() else "hold"
        note = "" if mode == "puppet" else f" (recorded; they drive the joints in puppet mode, now {mode})"
        return Ack(message="joint angles accepted" + note)

    @api.post("/estop", response_model=Ack, summary="E-stop (no lease needed): screws stop, joints hold")
    def post_estop() -> Ack:
        controller.estop()
        return Ack(message="e-stop latched; POST /estop/reset with the lease to clear it")

    @api.post("/estop/reset", response_model=Ack, summary="Clear the e-stop (lease needed)")
    def post_estop_reset(token: Annotated[str | None, Depends(_bearer)]) -> Ack:
        controller.reset_estop(token)
        return Ack(message="e-stop cleared; the drive is released")

    @api.post("/sim/reset", response_model=Ack, summary="Simulator: back to the start (mode becomes hold)")
    def post_sim_reset(token: Annotated[str | None, Depends(_bearer)]) -> Ack:
        controller.sim_reset(token)
        return Ack(message="simulator reset at the next tick")

    @api.put("/sim/terrain", response_model=Ack, summary="Simulator: change the terrain")
    def put_sim_terrain(body: TerrainRequest, token: Annotated[str | None, Depends(_bearer)]) -> Ack:
        controller.set_terrain(body.name, token)
        return Ack(message=f"terrain {body.name}")

    @api.websocket("/stream")
    async def ws_stream(ws: WebSocket) -> None:
        await ws.accept()
        seq = -1
        try:
            while True:
                snap = await hub.next_after(seq)
                seq = snap.seq
                await ws.send_text(hub.json_of(snap))
        except (WebSocketDisconnect, RuntimeError):
            pass  # client went away (RuntimeError: send after close)

    doll_streams: list[WebSocket] = []  # at most one: two dolls interleaving would fight over the joints

    @api.websocket("/doll")
    async def ws_doll(ws: WebSocket) -> None:
        secret = controller.config.operator_secret
        given = ws.query_params.get("secret")
        # Accept first, then close with a code and a reason: a refusal before the handshake reaches the client as
        # a bare HTTP 403 without the reason.
        await ws.accept()
        if secret is not None and not (given and hmac.compare_digest(given.encode(), secret.encode())):
            await ws.close(code=1008, reason="this station needs ?secret=<operator secret> for the doll stream")
            return
        if doll_streams or getattr(station, "doll_feeder", None) is not None:
            await ws.close(code=1013, reason="another doll already drives this station; stop it first")
            return
        doll_streams.append(ws)
        last_error: tuple[str, float] | None = None
        try:
            while True:
                try:
                    # A doll streams at tens to hundreds of Hz: silence means a dead link (power, Wi-Fi) that TCP
                    # may not report for minutes; free the one doll slot so the doll can reconnect.
                    message = await asyncio.wait_for(ws.receive(), timeout=DOLL_IDLE_TIMEOUT_S)
                except TimeoutError:
                    await ws.close(code=1001, reason=f"no doll message for {DOLL_IDLE_TIMEOUT_S:g} s")
                    break
                if message.get("type") == "websocket.disconnect":
                    break
                data = message.get("text")
                if data is None:
                    data = message.get("bytes")
                try:
                    controller.submit_doll_frame(data)
                except ControlError as exc:
                    # Answer every malformed message; a state the doll keeps hitting at its frame rate (too far from
                    # the robot, late, out of order) is answered once a second.
                    now = time.monotonic()
                    repeat = last_error is not None and last_error[0] == exc.code and now - last_error[1] <= 1.0
                    if exc.code == "invalid" or not repeat:
                        last_error = (exc.code, now)
                        await ws.send_text(json.dumps({"error": str(exc), "code": exc.code}))
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            doll_streams.remove(ws)

    app.include_router(api)
    return app
