"""Load ``config.toml`` once into typed, validated settings.

Each layer owns the schema of its own tunables (the pad and cameras in
``estimation``, the link in ``drivers``...); this module composes them and
turns any validation failure into a :class:`ConfigError` naming the key.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from daemon.control.settings import ControlSettings, LandingSettings, PlannerSettings, SafetySettings
from daemon.errors import ConfigError, format_validation_error
from daemon.gamepad import GamepadSettings
from daemon.recorder import RecorderSettings
from daemon.runtime_settings import DaemonSettings
from drivers.ardrone2.settings import DriverSettings
from drivers.simulator.settings import SimSettings
from estimation.baseline import BaselineSettings
from estimation.camera import CameraModel
from estimation.deck import DeckGeometry
from estimation.ekf import EkfSettings
from estimation.geometry import PadGeometry
from estimation.tuning import TuningSettings
from estimation.vision_settings import VisionSettings
from web.settings import WebSettings

CONFIG_ENV = "HELIDECK_CONFIG"
REPO_CONFIG = Path(__file__).resolve().parent.parent / "config.toml"


class Settings(BaseModel):
    """The whole configuration; unknown keys are errors, not silently ignored."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)
    pad: PadGeometry
    cameras: dict[str, CameraModel]
    vision: VisionSettings
    driver: DriverSettings
    web: WebSettings
    filter: BaselineSettings
    ekf: EkfSettings
    deck: DeckGeometry
    control: ControlSettings
    planner: PlannerSettings
    landing: LandingSettings
    safety: SafetySettings
    daemon: DaemonSettings
    gamepad: GamepadSettings
    recorder: RecorderSettings
    sim: SimSettings
    tuning: TuningSettings

    def camera(self, name: str) -> CameraModel:
        try:
            return self.cameras[name]
        except KeyError:
            raise ConfigError(f"unknown camera profile {name!r}; configured: {', '.join(sorted(self.cameras))}") from None


def default_config_path() -> Path:
    """$HELIDECK_CONFIG, else ./config.toml, else the repository's own config.toml."""
    env = os.environ.get(CONFIG_ENV)
    if env:
        return Path(env)
    local = Path.cwd() / "config.toml"
    return local if local.is_file() else REPO_CONFIG


def parse_settings(data: dict[str, Any], source: str = "config") -> Settings:
    try:
        return Settings.model_validate(data)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, source)) from None


def load_settings(path: str | os.PathLike[str] | None = None) -> Settings:
    config_path = Path(path) if path is not None else default_config_path()
    try:
        text = config_path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigError(f"cannot read configuration {config_path}: {error.strerror or error}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{config_path}: not valid TOML: {error}") from None
    return parse_settings(data, str(config_path))
