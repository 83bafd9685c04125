"""Extra console panels (e.g. the colour-tuning panel of ``web/tune.py``) plug in here.

Each module named in :data:`PANEL_MODULES` exposes ``router`` (a FastAPI
``APIRouter`` whose paths start with ``/api/<id>/``, e.g. ``/api/tune/...``)
and ``panel`` (a :class:`Panel`). The page lists ``GET /api/panels`` and
imports each panel's ES module from ``web/static/panels/``, calling its
``mount(container, api)``; so adding a panel touches no existing page code.
"""

from __future__ import annotations

import importlib

from fastapi import FastAPI
from pydantic import BaseModel, ConfigDict, Field

# Modules adding panels, e.g. "web.tune".
PANEL_MODULES: tuple[str, ...] = ("web.tune",)


class Panel(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")
    id: str = Field(pattern=r"^[a-z][a-z0-9-]*$")
    title: str
    script: str = Field(description="ES module under /static/panels/ exporting mount(container, api)")


def install_panels(app: FastAPI, modules: tuple[str, ...] = PANEL_MODULES) -> list[Panel]:
    panels = []
    for name in modules:
        module = importlib.import_module(name)
        app.include_router(module.router)
        panels.append(module.panel)
    return panels
