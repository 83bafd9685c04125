"""The console's colour-tuning panel: live masks with HSV sliders, a suggestion from a click, save as profile.

Endpoints (all under ``/api/tune/``) work on one *working frame*: the latest
raw camera picture (``POST /api/tune/capture``, when the daemon offers
``latest_frame()``) or a picture the operator uploads (``POST
/api/tune/frame``). On it the panel shows the three masks of any HSV boxes
(``POST /api/tune/mask``), asks for a suggestion from a click on the green
disc (``POST /api/tune/suggest``), checks whether the pipeline finds the pad
with the boxes (``POST /api/tune/check``) and saves them as
``[vision.hsv_profiles.NAME]`` (``POST /api/tune/save``), which also hands
it to the running daemon, so it can be selected in flight at once through
``PUT /api/config/vision``.

Profiles are read from ``app.state.config_path`` (else the default
configuration) and saved only into ``app.state.config_path``: a console
started without one refuses to save rather than guess a file. The heavy image work runs in
a thread-pool executor so a slow mask never delays the event loop that also
carries telemetry and the emergency stop.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from fastapi import APIRouter, Request
from fastapi.responses import Response
from pydantic import BaseModel, ConfigDict, Field

from daemon.field.config_edit import write_table
from daemon.settings import Settings, default_config_path, load_settings
from estimation.hsv import HsvProfile, HsvRange, segment, to_hsv
from estimation.tuning import TuningError, profile_table, suggest_profile
from web.errors import ErrorBody, error_response
from web.panels import Panel

MAX_UPLOAD_BYTES = 64 * 1024  # the console's guard refuses larger bodies anyway; the panel sends JPEG
MAX_SIDE_PX = 4096
Colour = Literal["green", "orange", "white"]

router = APIRouter(prefix="/api/tune", tags=["tuning"])
panel = Panel(id="tune", title="Tuning", script="tune.js")


class _Body(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Click(_Body):
    """A pixel of the working frame on the pad's green disc (column, row)."""

    x: int = Field(ge=0, le=MAX_SIDE_PX)
    y: int = Field(ge=0, le=MAX_SIDE_PX)


class MaskRequest(_Body):
    colour: Colour
    range: HsvRange


class ProfileBody(_Body):
    profile: HsvProfile


class SaveRequest(_Body):
    name: str = Field(pattern=r"^[A-Za-z0-9_-]{1,40}$", description="new or existing profile name")
    profile: HsvProfile


class FrameInfo(_Body):
    width: int
    height: int
    source: str


class Suggested(_Body):
    profile: HsvProfile
    samples: dict[str, int]


class CheckResult(_Body):
    detected: bool
    x: float | None = None
    y: float | None = None
    z: float | None = None
    yaw_deg: float | None = None
    note: str = ""


class ProfilesView(_Body):
    active: str | None
    profiles: dict[str, HsvProfile]


class Saved(_Body):
    name: str
    path: str
    note: str


@dataclass
class TuneState:
    """The working frame of one console app."""

    frame: np.ndarray | None = None
    source: str = ""
    hsv: np.ndarray | None = None
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)


def _state(request: Request) -> TuneState:
    state = getattr(request.app.state, "tune", None)
    if state is None:
        state = TuneState()
        request.app.state.tune = state
    return state


def _config_path(request: Request) -> Path:
    path = getattr(request.app.state, "config_path", None)
    return Path(path) if path else default_config_path()


def _settings(request: Request) -> Settings:
    path = _config_path(request)
    # Re-read: a save must show at once. No file yet (nothing saved): the defaults and the environment.
    return load_settings(path if path.is_file() else None)


async def _offload(function, *args):
    return await asyncio.get_running_loop().run_in_executor(None, function, *args)


def _png(image: np.ndarray) -> Response:
    ok, data = cv2.imencode(".png", image)
    if not ok:
        return error_response(500, "encoding failed", "OpenCV could not encode the picture")
    return Response(data.tobytes(), media_type="image/png", headers={"Cache-Control": "no-store"})


def _no_frame() -> Response:
    return error_response(409, "no working frame", "capture the camera picture or upload one first")


def _set_frame(state: TuneState, image: np.ndarray, source: str) -> FrameInfo:
    state.frame, state.source, state.hsv = image, source, to_hsv(image)
    return FrameInfo(width=int(image.shape[1]), height=int(image.shape[0]), source=source)


@router.post("/frame", response_model=FrameInfo, responses={413: {"model": ErrorBody}, 422: {"model": ErrorBody}},
             summary="upload a PNG or JPEG picture to tune on (raw request body)")
async def upload_frame(request: Request):  # noqa: ANN201 - the info or a JSON error
    data = await request.body()
    if len(data) > MAX_UPLOAD_BYTES:
        return error_response(413, "picture too large", f"{len(data)} bytes; at most {MAX_UPLOAD_BYTES}")
    if not data:
        return error_response(422, "empty picture", "send the PNG or JPEG bytes as the request body")
    image = await _offload(lambda: cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR))
    if image is None:
        return error_response(422, "not a picture", "the body is not a PNG or JPEG OpenCV can decode")
    if max(image.shape[:2]) > MAX_SIDE_PX:
        return error_response(422, "picture too large", f"{image.shape[1]}×{image.shape[0]}; at most {MAX_SIDE_PX} px a side")
    state = _state(request)
    async with state.lock:
        return await _offload(_set_frame, state, image, "upload")


@router.post("/capture", response_model=FrameInfo, responses={409: {"model": ErrorBody}},
             summary="take the latest raw camera picture as the working frame")
async def capture(request: Request):  # noqa: ANN201
    daemon = request.app.state.console.daemon
    latest = getattr(daemon, "latest_frame", None)
    if latest is None:
        return error_response(409, "no raw frames", "this daemon does not offer raw camera pictures; upload one instead")
    image = latest()
    if image is None:
        return error_response(409, "no camera picture yet", "the video stream has not delivered a picture yet")
    state = _state(request)
    async with state.lock:
        return await _offload(_set_frame, state, np.ascontiguousarray(image), "camera")


@router.get("/frame.png", summary="the working frame", responses={200: {"content": {"image/png": {}}}, 409: {"model": ErrorBody}})
async def frame_png(request: Request):  # noqa: ANN201
    state = _state(request)
    if state.frame is None:
        return _no_frame()
    return await _offload(_png, state.frame)


@router.post("/mask", summary="the mask of one colour's HSV box on the working frame",
             responses={200: {"content": {"image/png": {}}}, 409: {"model": ErrorBody}})
async def mask(request: Request, body: MaskRequest):  # noqa: ANN201
    state = _state(request)
    if state.hsv is None:
        return _no_frame()
    return await _offload(lambda: _png(segment(state.hsv, body.range)))


@router.post("/suggest", response_model=Suggested, responses={409: {"model": ErrorBody}, 422: {"model": ErrorBody}},
             summary="suggest HSV boxes from a click on the green disc")
async def suggest(request: Request, click: Click):  # noqa: ANN201
    state = _state(request)
    if state.frame is None:
        return _no_frame()
    settings = _settings(request)
    fallback = settings.vision.active_profile
    try:
        result = await _offload(suggest_profile, state.frame, (click.x, click.y), settings.pad, settings.tuning, fallback)
    except TuningError as error:
        return error_response(422, "no suggestion", str(error))
    return Suggested(profile=result.profile, samples=result.samples)


@router.post("/check", response_model=CheckResult, responses={409: {"model": ErrorBody}},
             summary="does the vision pipeline find the pad on the working frame with these boxes?")
async def check(request: Request, body: ProfileBody):  # noqa: ANN201
    state = _state(request)
    if state.frame is None:
        return _no_frame()
    settings = _settings(request)

    def run() -> CheckResult:
        from estimation.pipeline import DefaultPipeline, ThesisPipeline

        vision = settings.vision
        camera = settings.camera(vision.camera)
        if vision.pipeline == "thesis":
            pipeline = ThesisPipeline(settings.pad, camera, body.profile, vision.thesis)
        else:
            pipeline = DefaultPipeline(settings.pad, camera, body.profile, vision.default)
        result = pipeline.process(state.frame)
        e = result.estimate
        if e is None:
            return CheckResult(detected=False, note=result.note)
        return CheckResult(detected=True, x=e.x, y=e.y, z=e.z, yaw_deg=None if e.yaw is None else float(np.degrees(e.yaw)))

    return await _offload(run)


@router.get("/profiles", response_model=ProfilesView, summary="the configured HSV profiles and the one in use")
async def profiles(request: Request) -> ProfilesView:
    settings = _settings(request)
    active = None
    daemon = request.app.state.console.daemon
    try:
        active = daemon.vision_config().profile
    except Exception:  # noqa: BLE001 - the panel works without a daemon answer
        active = settings.vision.profile
    return ProfilesView(active=active, profiles=dict(settings.vision.hsv_profiles))


@router.post("/save", response_model=Saved, responses={409: {"model": ErrorBody}, 422: {"model": ErrorBody}},
             summary="save HSV boxes as [vision.hsv_profiles.NAME] in the configuration")
async def save(request: Request, body: SaveRequest):  # noqa: ANN201 - the result or a JSON error
    configured = getattr(request.app.state, "config_path", None)
    if not configured:
        # Never guess which file to write: a console built without one (a test, a demo) does not save.
        return error_response(409, "nowhere to save", "this console was started without a configuration file (app.state.config_path)")
    path = Path(configured)
    state = _state(request)
    comment = f"tuned in the console on a {state.source or 'picture'}"
    async with state.lock:
        await _offload(lambda: write_table(path, ("vision", "hsv_profiles", body.name), profile_table(body.profile), comment))
    # The file is validated before it is replaced; the running daemon learns the profile now (same schema).
    await request.app.state.console.daemon.save_vision_profile(body.name, body.profile)
    return Saved(name=body.name, path=str(path), note="saved; selectable now (Use in flight, or PUT /api/config/vision)")

