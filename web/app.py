"""Build the console's ASGI app around any object that speaks :class:`FlightDaemonApi`.

The app holds no flight state of its own: everything it shows comes from
the daemon, everything it does goes through the daemon's commands, so the
same app fronts the real drone, the simulator or a test double.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from daemon.interface import FlightDaemonApi
from estimation.geometry import PadGeometry
from web import api, live
from web.context import ConsoleContext
from web.errors import error_response, install_error_handlers
from web.headers import SecurityHeadersMiddleware
from web.panels import PANEL_MODULES, install_panels
from web.security import GuardMiddleware, check_bind
from web.settings import WebSettings

STATIC = Path(__file__).resolve().parent / "static"


def create_app(
    daemon: FlightDaemonApi,
    settings: WebSettings,
    *,
    token: str | None,
    pad: PadGeometry | None = None,
    panel_modules: tuple[str, ...] = PANEL_MODULES,
    console_page: bool = True,
) -> FastAPI:
    """The console for ``daemon``; ``token`` (None on loopback) guards every /api call.

    ``pad`` (the configured geometry) lets the map draw the helipad to scale.
    ``console_page=False`` (``helideck run --headless``) serves the REST API and
    the WebSockets only: no page at ``/``, no ``/static`` files.

    Raises ConfigError when ``settings.host`` is off loopback without a token.
    """
    check_bind(settings, token)
    app = FastAPI(
        title="helideck operator console",
        version="1",
        description="Command and watch a helideck flight: state, commands, live telemetry and annotated video. "
        "Angles are degrees at this edge (named *_deg), everything else SI.",
        docs_url=None,  # Swagger UI would load scripts from a CDN, which the console's CSP (rightly) forbids
        redoc_url=None,
        openapi_url="/api/openapi.json",
    )
    app.state.pad = pad
    app.state.console = ConsoleContext(daemon=daemon, settings=settings, token=token)
    install_error_handlers(app)
    app.include_router(api.router)
    app.include_router(live.router)
    app.state.panels = install_panels(app, panel_modules)
    if console_page:
        app.mount("/static", StaticFiles(directory=STATIC), name="static")

        @app.get("/", include_in_schema=False)
        async def index(_: Request) -> FileResponse:
            return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})
    else:

        @app.get("/", include_in_schema=False)
        async def no_page(_: Request) -> JSONResponse:
            return error_response(404, "no console page", "this daemon runs headless (--headless): the REST API is under /api, its spec at /api/openapi.json")

    app.add_middleware(GuardMiddleware, settings=settings, token=token)
    app.add_middleware(SecurityHeadersMiddleware)
    return app
