"""Live streams: telemetry and external-controller WebSockets, and the annotated MJPEG video.

Each connection is one coroutine pulling the newest value from a
:class:`~web.streams.LatestHub`; its sends are bounded by
``send_timeout_s`` so a stalled browser is dropped instead of buffered.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator, Awaitable, Callable

from fastapi import APIRouter, Request, WebSocket
from pydantic import ValidationError
from starlette.responses import Response
from starlette.websockets import WebSocketDisconnect

from daemon.errors import HelideckError
from daemon.interface import SetPointOutOfRange, VelocityCommand
from web.context import ConsoleContext, TooManyViewers, console
from web.errors import ErrorBody, error_response
from web.security import RateLimited, send_json_error
from web.streams import StreamClosed, paced

log = logging.getLogger(__name__)

BOUNDARY = "helideck-frame"
TRY_AGAIN_LATER = 1013  # WebSocket close code: server overloaded


async def _until_disconnect(ws: WebSocket, on_message: Callable[[str], Awaitable[None]] | None = None) -> None:
    """Read the client's side until it leaves; messages go to ``on_message`` (others are ignored)."""
    while True:
        message = await ws.receive()
        if message["type"] == "websocket.disconnect":
            return
        if on_message is not None and message.get("text") is not None:
            await on_message(message["text"])


async def _serve_socket(ws: WebSocket, ctx: ConsoleContext, pusher: Callable[[], Awaitable[None]], on_message: Callable[[str], Awaitable[None]] | None = None) -> None:
    """Accept, then push and listen concurrently; whichever ends first (leave, stall, shutdown) ends both."""
    try:
        with ctx.stream_slot():
            await ws.accept()
            tasks = {asyncio.create_task(pusher()), asyncio.create_task(_until_disconnect(ws, on_message))}
            try:
                done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for task in tasks:
                    task.cancel()
                for task in tasks:
                    with contextlib.suppress(asyncio.CancelledError, Exception):
                        await task
            stalled = any(not task.cancelled() and isinstance(task.exception(), TimeoutError) for task in done)
            if stalled:
                log.info("console: dropped a stalled WebSocket client")
            with contextlib.suppress(Exception):
                async with asyncio.timeout(0.5):
                    await (ws.close(code=TRY_AGAIN_LATER, reason="client too slow") if stalled else ws.close())
    except TooManyViewers as error:
        # Accept first so the client sees "try again later" (1013), not a bare 403 handshake refusal.
        with contextlib.suppress(Exception):
            await ws.accept()
            await ws.close(code=TRY_AGAIN_LATER, reason=str(error))
    except (WebSocketDisconnect, RuntimeError):
        pass


async def _push(ws: WebSocket, values: AsyncIterator[str], timeout_s: float) -> None:
    async with contextlib.aclosing(values):
        try:
            async for text in values:
                async with asyncio.timeout(timeout_s):
                    await ws.send_text(text)
        except StreamClosed:
            return


router = APIRouter()


@router.websocket("/api/telemetry")
async def telemetry(ws: WebSocket) -> None:
    """The full state snapshot (JSON, as ``GET /api/state``) at ``web.telemetry_hz``."""
    ctx = console(ws)
    await _serve_socket(ws, ctx, lambda: _push(ws, paced(ctx.telemetry, ctx.settings.telemetry_hz), ctx.settings.send_timeout_s))


def _external_view(snapshot_json: str) -> str:
    """What an external controller needs: the fused estimate, navdata, mode and phase."""
    snap = json.loads(snapshot_json)
    return json.dumps({key: snap.get(key) for key in ("t", "mode", "phase", "flying", "fused", "navdata", "setpoint")})


@router.websocket("/api/external")
async def external(ws: WebSocket) -> None:
    """Subscribe to the fused estimate + navdata; send ``VelocityCommand`` JSON to fly (thesis §4.7's DDPG node).

    Each bad or refused command is answered with ``{"error", "detail"}`` on
    the socket; the connection and the daemon carry on.
    """
    ctx = console(ws)
    client = ws.client.host if ws.client else "unknown"

    async def on_message(text: str) -> None:
        try:
            ctx.limiter.check("external", client)
            await ctx.daemon.external_velocity(VelocityCommand.model_validate_json(text))
        except ValidationError as error:
            reply = ErrorBody(error="invalid request", detail=[{"loc": [str(p) for p in e["loc"]], "msg": e["msg"]} for e in error.errors()])
        except SetPointOutOfRange as error:
            reply = ErrorBody(error="out of range", detail=str(error))
        except RateLimited as error:
            reply = ErrorBody(error="rate limited", detail=str(error))
        except HelideckError as error:
            reply = ErrorBody(error="command rejected", detail=str(error))
        except Exception as error:  # a daemon bug: report it, keep the socket and the daemon alive
            log.exception("console: external velocity command failed")
            reply = ErrorBody(error="internal error", detail=f"{type(error).__name__}: {error}")
        else:
            return
        async with asyncio.timeout(ctx.settings.send_timeout_s):
            await ws.send_text(reply.model_dump_json())

    async def views() -> AsyncIterator[str]:
        async with contextlib.aclosing(paced(ctx.telemetry, ctx.settings.telemetry_hz)) as snapshots:
            async for text in snapshots:
                yield _external_view(text)

    await _serve_socket(ws, ctx, lambda: _push(ws, views(), ctx.settings.send_timeout_s), on_message)


class MjpegResponse(Response):
    """``multipart/x-mixed-replace`` of the newest JPEGs, paced, dropping a client that stalls."""

    media_type = f"multipart/x-mixed-replace; boundary={BOUNDARY}"

    def __init__(self, ctx: ConsoleContext) -> None:
        super().__init__(media_type=self.media_type, headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"})
        # An endless body: no Content-Length (the base class would announce 0).
        self.raw_headers = [(k, v) for k, v in self.raw_headers if k != b"content-length"]
        self.ctx = ctx

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001 - ASGI
        try:
            with self.ctx.stream_slot():
                await self._stream(receive, send)
        except TooManyViewers as error:
            await send_json_error(send, 503, "too many viewers", str(error))

    async def _stream(self, receive, send) -> None:  # noqa: ANN001 - ASGI
        settings = self.ctx.settings
        await send({"type": "http.response.start", "status": 200, "headers": self.raw_headers})

        async def stream() -> None:
            async with contextlib.aclosing(paced(self.ctx.video, settings.mjpeg_fps)) as frames:
                async for jpeg in frames:
                    head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n".encode()
                    async with asyncio.timeout(settings.send_timeout_s):
                        await send({"type": "http.response.body", "body": head + jpeg + b"\r\n", "more_body": True})

        async def disconnected() -> None:
            while (await receive())["type"] != "http.disconnect":
                pass

        tasks = {asyncio.create_task(stream()), asyncio.create_task(disconnected())}
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            for task in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await task
        with contextlib.suppress(Exception):
            async with asyncio.timeout(0.2):
                await send({"type": "http.response.body", "body": b"", "more_body": False})


@router.get(
    "/api/video.mjpeg",
    summary="the annotated camera image as MJPEG",
    response_class=MjpegResponse,
    status_code=200,
    responses={200: {"content": {MjpegResponse.media_type: {}}}, 503: {"model": ErrorBody}},
)
async def video(request: Request) -> Response:
    ctx = console(request)
    if ctx.stream_clients >= ctx.settings.max_stream_clients:
        return error_response(503, "too many viewers", f"all {ctx.settings.max_stream_clients} stream slots are in use")
    return MjpegResponse(ctx)
