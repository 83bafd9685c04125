"""Every failure leaves the console as JSON ``{"error": ..., "detail": ...}``, never as a traceback.

Status codes say whose fault it is: 4xx for the request (422 malformed or
out of range, 409 refused by the flight state, 429 too fast), 5xx only for
the daemon's own faults, which are logged and never crash it.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException

from daemon.errors import HelideckError
from daemon.interface import CommandRejected, SetPointOutOfRange
from web.security import RateLimited

log = logging.getLogger(__name__)


class ErrorBody(BaseModel):
    """The shape of every error response (documented in the OpenAPI spec)."""

    error: str
    detail: Any = None


def error_response(status: int, error: str, detail: Any = None, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(status_code=status, content={"error": error, "detail": detail}, headers=headers)


def _validation_detail(error: RequestValidationError) -> list[dict[str, Any]]:
    """Location and message of each problem; raw inputs and exception objects stay out (not JSON, may be huge)."""
    return [{"loc": [str(part) for part in item.get("loc", ())], "msg": str(item.get("msg", "")), "type": str(item.get("type", ""))} for item in error.errors()]


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, error: RequestValidationError) -> JSONResponse:
        return error_response(422, "invalid request", _validation_detail(error))

    @app.exception_handler(SetPointOutOfRange)
    async def _out_of_range(_: Request, error: SetPointOutOfRange) -> JSONResponse:
        return error_response(422, "out of range", {"field": error.field, "value": error.value, "low": error.low, "high": error.high, "message": str(error)})

    @app.exception_handler(CommandRejected)
    async def _rejected(_: Request, error: CommandRejected) -> JSONResponse:
        return error_response(409, "command rejected", error.reason)

    @app.exception_handler(HelideckError)
    async def _helideck(_: Request, error: HelideckError) -> JSONResponse:
        return error_response(409, "command failed", str(error))

    @app.exception_handler(RateLimited)
    async def _too_fast(_: Request, error: RateLimited) -> JSONResponse:
        return error_response(429, "rate limited", str(error), headers={"Retry-After": str(max(1, round(error.retry_after_s + 0.5)))})

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, error: StarletteHTTPException) -> JSONResponse:
        messages = {404: "not found", 405: "method not allowed"}
        return error_response(error.status_code, messages.get(error.status_code, str(error.detail)), error.detail, headers=getattr(error, "headers", None))

    @app.exception_handler(Exception)
    async def _fault(request: Request, error: Exception) -> JSONResponse:
        log.exception("console: %s %s failed", request.method, request.url.path)
        return error_response(500, "internal error", f"{type(error).__name__}: {error}")
