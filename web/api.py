"""REST calls: read the state, command the flight, tune vision, fetch the recording.

Bodies are the daemon's own pydantic inputs (``extra="forbid"``), so an
unknown field or a malformed value is a 422 before the daemon is touched.
Every state-changing call except EMERGENCY spends a rate-limit token.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import FileResponse
from pydantic import BaseModel, ConfigDict, Field

from daemon.interface import LandingRequest, Mode, PreflightReport, PreflightVerdict, SetPoint, StateSnapshot, VelocityCommand, VisionConfig, VisionProfileUpdate
from estimation.geometry import PadGeometry
from web.context import client_key, console
from web.errors import ErrorBody, error_response
from web.panels import Panel

ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorBody, "description": "token missing or wrong (console bound off loopback)"},
    403: {"model": ErrorBody, "description": "cross-origin request"},
    409: {"model": ErrorBody, "description": "refused by the current flight state"},
    422: {"model": ErrorBody, "description": "malformed, unknown field or out of range; nothing changed"},
    429: {"model": ErrorBody, "description": "rate limited; see Retry-After"},
}


class CommandAccepted(BaseModel):
    """The command is queued to the drone; mode and phase as they are right after it."""

    command: str
    mode: Mode
    phase: str
    preflight: PreflightVerdict | None = Field(None, description="take-off only: the latest preflight's verdict; a no-go does not refuse the take-off, it is reported here")


class ModeRequest(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    mode: Mode


def _limited(kind: str):  # noqa: ANN202 - a FastAPI dependency
    async def spend(request: Request) -> None:
        console(request).limiter.check(kind, client_key(request))

    return Depends(spend)


def _accepted(request: Request, command: str) -> CommandAccepted:
    snap = console(request).daemon.snapshot()
    return CommandAccepted(command=command, mode=snap.mode, phase=snap.phase)


router = APIRouter(prefix="/api", responses=ERRORS)


@router.get("/state", response_model=StateSnapshot, summary="everything the console shows, now")
async def state(request: Request) -> StateSnapshot:
    return console(request).daemon.snapshot()


@router.post("/takeoff", response_model=CommandAccepted, dependencies=[_limited("command")],
             summary="take off (on a preflight no-go too: the console asks the operator first; the response names the failed checks)")
async def takeoff(request: Request) -> CommandAccepted:
    daemon = console(request).daemon
    await daemon.takeoff()
    snap = daemon.snapshot()
    return CommandAccepted(command="takeoff", mode=snap.mode, phase=snap.phase, preflight=snap.preflight)


@router.get("/preflight", response_model=PreflightReport, summary="run the preflight checks on the live link now: go/no-go and every check")
async def preflight(request: Request) -> PreflightReport:
    return await console(request).daemon.preflight()


@router.post("/land", response_model=CommandAccepted, dependencies=[_limited("command")], summary="land where the drone is (the drone's own landing)")
async def land(request: Request) -> CommandAccepted:
    await console(request).daemon.land()
    return _accepted(request, "land")


@router.post("/landing", response_model=CommandAccepted, dependencies=[_limited("command")], summary="start the autonomous landing on the pad")
async def start_landing(request: Request, body: LandingRequest | None = None) -> CommandAccepted:
    await console(request).daemon.start_landing(body or LandingRequest())
    return _accepted(request, "landing")


@router.post("/landing/abort", response_model=CommandAccepted, dependencies=[_limited("command")])
async def abort_landing(request: Request) -> CommandAccepted:
    await console(request).daemon.abort_landing()
    return _accepted(request, "landing/abort")


@router.post("/emergency", response_model=CommandAccepted, summary="cut the motors now (never rate-limited)")
async def emergency(request: Request) -> CommandAccepted:
    await console(request).daemon.emergency()
    return _accepted(request, "emergency")


@router.put("/setpoint", response_model=CommandAccepted, dependencies=[_limited("command")], summary="hold a pad-frame position and yaw")
async def set_setpoint(request: Request, body: SetPoint) -> CommandAccepted:
    await console(request).daemon.set_setpoint(body)
    return _accepted(request, "setpoint")


@router.put("/mode", response_model=CommandAccepted, dependencies=[_limited("command")])
async def set_mode(request: Request, body: ModeRequest) -> CommandAccepted:
    await console(request).daemon.set_mode(body.mode)
    return _accepted(request, "mode")


@router.get("/config/vision", response_model=VisionConfig)
async def vision_config(request: Request) -> VisionConfig:
    return console(request).daemon.vision_config()


@router.put("/config/vision", response_model=VisionConfig, dependencies=[_limited("command")], summary="switch the vision pipeline or thresholds profile")
async def set_vision_config(request: Request, body: VisionProfileUpdate) -> VisionConfig:
    return await console(request).daemon.set_vision_config(body)


@router.post("/external/velocity", response_model=CommandAccepted, dependencies=[_limited("external")], summary="an external controller's velocity command")
async def external_velocity(request: Request, body: VelocityCommand) -> CommandAccepted:
    await console(request).daemon.external_velocity(body)
    return _accepted(request, "external/velocity")


@router.get("/recording", summary="download the flight recording (MCAP)", responses={200: {"content": {"application/octet-stream": {}}}, 404: {"model": ErrorBody}, 409: {"model": ErrorBody}})
async def recording(request: Request):  # noqa: ANN201 - a file or a JSON error
    path = console(request).daemon.recording_path()
    if path is None or not path.is_file():
        return error_response(404, "no recording", "the daemon is not recording (or the file is gone)")
    if path.stat().st_size == 0:
        return error_response(409, "recording not written yet", "the recorder has not flushed its first chunk; try again in a few seconds")
    return FileResponse(path, media_type="application/octet-stream", filename=path.name)


@router.get("/panels", response_model=list[Panel], summary="extra console panels to load")
async def panels(request: Request) -> list[Panel]:
    return request.app.state.panels


@router.get("/pad", response_model=PadGeometry, responses={404: {"model": ErrorBody}}, summary="the configured helipad geometry (for the map)")
async def pad(request: Request):  # noqa: ANN201 - the geometry or a JSON error
    geometry = request.app.state.pad
    if geometry is None:
        return error_response(404, "no pad geometry", "the console was started without the pad configuration")
    return geometry
