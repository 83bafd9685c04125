"""Shared fixtures: where the repository, the configuration and the real captures are."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from daemon.settings import Settings, load_settings

REPO = Path(__file__).resolve().parent.parent
# ../shared beside the checkout (as CI lays it); HELIDECK_SHARED overrides.
SHARED = Path(os.environ.get("HELIDECK_SHARED", REPO.parent / "shared"))
FIXTURES = SHARED / "fixtures" / "ardrone2"


@pytest.fixture(scope="session")
def settings() -> Settings:
    return load_settings(REPO / "config.toml")


@pytest.fixture(scope="session")
def fixtures_dir() -> Path:
    if not FIXTURES.is_dir():
        pytest.fail(f"real AR.Drone captures not found at {FIXTURES} (set HELIDECK_SHARED)")
    return FIXTURES
