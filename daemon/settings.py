"""Load the configuration once into typed, validated settings.

Each layer owns the schema of its own tunables (the pad and cameras in
``estimation``, the link in ``drivers``...); this module composes them.
Every default value lives in one place, the shipped ``config.toml`` (package
data of ``daemon``, the repository's top-level file): schemas hold only
types, bounds and descriptions. On top of it, each overriding the one below
(:mod:`daemon.config_layers`): the user's file, holding only what it changes
(``--config FILE``, else ``$HELIDECK_CONFIG``, else ``./config.toml`` if
there is one), ``HELIDECK_SECTION__KEY=value`` environment variables, and
``--set section.key=value`` on the command line. Any failure is a
:class:`ConfigError` naming the key and where its value came from.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from daemon.config_layers import DEFAULT_SOURCE, Key, Layer, Merged, check_known, command_line_layers, environment_layers, merge, parse_toml
from daemon.control.settings import ControlSettings, LandingSettings, PlannerSettings, SafetySettings
from daemon.errors import ConfigError, format_validation_error
from daemon.gamepad import GamepadSettings
from daemon.preflight.settings import PreflightSettings
from daemon.recorder import RecorderSettings
from daemon.runtime_settings import DaemonSettings
from drivers.ardrone2.settings import DriverSettings
from drivers.simulator.settings import SimSettings
from estimation.baseline import BaselineSettings
from estimation.camera import CameraModel
from estimation.deck import DeckGeometry
from estimation.ekf import EkfSettings
from estimation.errors import read_toml
from estimation.geometry import PadGeometry
from estimation.tuning import TuningSettings
from estimation.vision_settings import VisionSettings
from web.settings import WebSettings

CONFIG_ENV = "HELIDECK_CONFIG"
# The repository's top-level config.toml, shipped as package data through a link beside this module.
SHIPPED_CONFIG = resources.files("daemon").joinpath("config.toml")
SHIPPED_LABEL = "the shipped config.toml"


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
    preflight: PreflightSettings

    def camera(self, name: str) -> CameraModel:
        try:
            return self.cameras[name]
        except KeyError:
            raise ConfigError(f"unknown camera profile {name!r}; configured: {', '.join(sorted(self.cameras))}") from None


def shipped_config_text() -> str:
    """The shipped defaults, comments and all (what ``helideck config defaults`` prints)."""
    return SHIPPED_CONFIG.read_text(encoding="utf-8")


def default_config_path(environ: Mapping[str, str] | None = None) -> Path:
    """The user's file by default, and where field tools save: $HELIDECK_CONFIG, else ./config.toml (may not exist yet)."""
    env = (os.environ if environ is None else environ).get(CONFIG_ENV)
    return Path(env) if env else Path.cwd() / "config.toml"


def _is_shipped(path: Path) -> bool:
    try:
        return isinstance(SHIPPED_CONFIG, Path) and path.samefile(SHIPPED_CONFIG)
    except OSError:
        return False


def user_config_path(path: str | os.PathLike[str] | None = None, environ: Mapping[str, str] | None = None) -> Path | None:
    """The user's file: ``path``, else $HELIDECK_CONFIG, else ./config.toml if present; None when it is the shipped file.

    A named file must exist (reading it fails loudly); only the implicit ./config.toml is optional.
    """
    chosen = Path(path) if path is not None else default_config_path(environ)
    implicit = path is None and not (os.environ if environ is None else environ).get(CONFIG_ENV)
    if (implicit and not chosen.is_file()) or _is_shipped(chosen):
        return None
    return chosen


_command_line: tuple[str, ...] = ()


def command_line_overrides() -> tuple[str, ...]:
    """This process's ``--set KEY=VALUE`` assignments (the command line is the top layer of every load)."""
    return _command_line


@contextlib.contextmanager
def using_command_line(assignments: Sequence[str]) -> Iterator[None]:
    """Make ``assignments`` the command-line layer while a command runs (restored after, for in-process callers)."""
    global _command_line
    previous, _command_line = _command_line, tuple(assignments)
    try:
        yield
    finally:
        _command_line = previous


@dataclass(frozen=True, slots=True)
class ResolvedSettings:
    """The validated settings with the source of every value (``default``, a file, a variable, ``command line``)."""

    settings: Settings
    sources: Mapping[Key, str]
    layers: tuple[str, ...]


def _validate(merged: Merged) -> Settings:
    def origin(location: tuple) -> str:
        source = merged.source_of(location)
        return SHIPPED_LABEL if source == DEFAULT_SOURCE else source

    try:
        return Settings.model_validate(merged.data)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, origin)) from None


def _resolve(upper: Sequence[Layer]) -> ResolvedSettings:
    for layer in upper:
        check_known(layer, Settings)
    merged = merge([Layer(DEFAULT_SOURCE, parse_toml(shipped_config_text(), SHIPPED_LABEL)), *upper])
    return ResolvedSettings(_validate(merged), merged.sources, merged.order)


def resolve_settings(path: str | os.PathLike[str] | None = None, *, environ: Mapping[str, str] | None = None,
                     overrides: Sequence[str] | None = None) -> ResolvedSettings:
    """Defaults ← the user's file ← ``HELIDECK_*`` variables (``environ``, default os.environ) ← ``--set`` overrides."""
    environ = os.environ if environ is None else environ
    upper: list[Layer] = []
    user = user_config_path(path, environ)
    if user is not None:
        upper.append(Layer(str(user), read_toml(user, ConfigError, "configuration")))
    upper += environment_layers(environ, Settings)
    upper += command_line_layers(command_line_overrides() if overrides is None else overrides, Settings)
    return _resolve(upper)


def load_settings(path: str | os.PathLike[str] | None = None, *, environ: Mapping[str, str] | None = None,
                  overrides: Sequence[str] | None = None) -> Settings:
    """The validated settings of every layer (see :func:`resolve_settings`); a ConfigError names any bad key."""
    return resolve_settings(path, environ=environ, overrides=overrides).settings


def settings_from_text(text: str, source: str) -> Settings:
    """The shipped defaults under one user file's text (no environment, no command line): how a saved file will load."""
    return _resolve([Layer(source, parse_toml(text, source))]).settings


def parse_settings(data: dict[str, Any], source: str = "config") -> Settings:
    """Validate one complete configuration as it is, without layers."""
    try:
        return Settings.model_validate(data)
    except ValidationError as error:
        raise ConfigError(format_validation_error(error, source)) from None
