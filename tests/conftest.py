"""Shared fixtures: where the repository, the configuration and the real captures are."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TypeVar

import pytest
from hypothesis import settings as hypothesis_settings
from pydantic import BaseModel

from daemon.settings import Settings, load_settings

# Property tests draw the same examples on every run and have no per-example deadline, so one fails on every machine
# or on none, never by chance or load (speed is the benchmarks' job). HYPOTHESIS_PROFILE=explore draws new examples.
hypothesis_settings.register_profile("repeatable", derandomize=True, database=None, deadline=None)
hypothesis_settings.register_profile("explore", deadline=None)
hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

REPO = Path(__file__).resolve().parent.parent
# ../shared beside the checkout (as CI lays it); HELIDECK_SHARED overrides.
SHARED = Path(os.environ.get("HELIDECK_SHARED", REPO.parent / "shared"))
FIXTURES = SHARED / "fixtures" / "ardrone2"
SectionT = TypeVar("SectionT", bound=BaseModel)


def shipped_settings() -> Settings:
    """The shipped defaults alone (no user file, no HELIDECK_* variables): tests build their settings from these."""
    return load_settings(REPO / "config.toml", environ={}, overrides=())


def changed(section: SectionT, **update: object) -> SectionT:
    """``section`` with some values changed, validated as the loader validates (a bad value still raises)."""
    return type(section).model_validate({**section.model_dump(), **update})


@pytest.fixture(scope="session")
def settings() -> Settings:
    return shipped_settings()


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    if not FIXTURES.is_dir():
        pytest.fail(f"real AR.Drone captures not found at {FIXTURES} (set HELIDECK_SHARED)")
    return FIXTURES
