"""Scenarios: one TOML file per rehearsal (start pose, ship motion, wind, lighting, scripted events).

A scenario is validated as strictly as ``config.toml``: an unknown key or a
bad value raises :class:`ScenarioError` naming the key and the file, never a
traceback and never a silently ignored typo. Angles are in degrees here
(``*_deg``) because people write these files; the simulator converts once.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from estimation.errors import HelideckError, format_validation_error, read_toml

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


class ScenarioError(HelideckError):
    """A scenario file is missing, not TOML, or has a bad key or value (the message names it)."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class StartSpec(_Section):
    """Where the drone is at t = 0, in the pad frame L."""

    position: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="body position in L (m); z is ignored when landed")
    yaw_deg: float = Field(0.0, ge=-360, le=360)
    flying: bool = Field(False, description="false: standing on the deck; true: hovering at position")
    battery_percent: float = Field(100.0, ge=0, le=100)


class ShipSpec(_Section):
    """Ship motion: steady surge (straight or turning at a constant rate) plus sinusoidal heave, roll and pitch about the waterline below the pad."""

    surge_speed: float = Field(0.0, ge=-15, le=15, description="m/s along the ship's heading")
    heading_deg: float = Field(0.0, ge=-360, le=360, description="bow direction in the world frame at t = 0")
    turn_rate_deg_s: float = Field(0.0, ge=-10, le=10, description="constant rate of turn (deg/s), positive to port; the ship sails a circle")
    freeboard: float = Field(3.0, gt=0.2, le=30, description="deck height above the calm sea (m)")
    heave_amplitude: float = Field(0.0, ge=0, le=5)
    heave_period_s: float = Field(8.0, gt=0.5)
    roll_amplitude_deg: float = Field(0.0, ge=0, le=30)
    roll_period_s: float = Field(10.0, gt=0.5)
    pitch_amplitude_deg: float = Field(0.0, ge=0, le=20)
    pitch_period_s: float = Field(7.0, gt=0.5)
    phase_deg: tuple[float, float, float] = Field((0.0, 90.0, 45.0), description="phases of heave, roll, pitch")


class DeckSpecModel(_Section):
    length: float = Field(14.0, gt=1, le=200, description="along the ship's x (m)")
    width: float = Field(9.0, gt=1, le=100)
    pad_offset: tuple[float, float] = Field((0.0, 0.0), description="pad centre relative to the deck centre (m)")


class SeaSpecModel(_Section):
    drift_velocity: tuple[float, float] = Field((0.6, 0.25), description="m/s of the wave pattern")
    wave_contrast: float = Field(28.0, ge=0, le=120)


class WindSpec(_Section):
    speed: float = Field(0.0, ge=0, le=30, description="mean wind (m/s) in the world frame")
    towards_deg: float = Field(0.0, ge=-360, le=360, description="direction the air moves to, in the world frame")
    gust_std: float = Field(0.0, ge=0, le=15, description="m/s, 1σ of the gusts")
    gust_time_s: float = Field(3.0, gt=0.05, le=120, description="correlation time of the gusts")


class LightingSpec(_Section):
    sun_elevation_deg: float = Field(60.0, ge=0, le=90)
    sun_azimuth_deg: float = Field(0.0, ge=-360, le=360)
    exposure: float = Field(1.0, gt=0, le=4)
    exposure_swing: float = Field(0.0, ge=0, le=0.9, description="relative amplitude of slow auto-exposure changes")
    exposure_period_s: float = Field(6.0, gt=0.1)
    ambient: float = Field(0.55, ge=0, le=1)
    glare: float = Field(0.0, ge=0, le=255, description="peak DN of the sun's reflection")
    tint_bgr: tuple[float, float, float] = Field((1.0, 1.0, 1.0), description="colour of the light as B, G, R gains in (0, 2]: warm dusk light has less blue")
    glare_radius_px: float = Field(60.0, gt=0, le=400, description="1σ radius of the sun's reflection in the image")
    gamma: float = Field(1.0, ge=0.3, le=3.0, description="camera tone curve: below 1 washes the picture out (over-exposure), above 1 darkens it (dusk)")
    shadows: tuple[tuple[tuple[float, float], ...], ...] = Field(
        (), description="hard-edged shadows on the deck: polygons in the pad frame (m), at least 3 points each"
    )

    @model_validator(mode="after")
    def _tint(self) -> "LightingSpec":
        if not all(0.0 < gain <= 2.0 for gain in self.tint_bgr):
            raise ValueError("tint_bgr gains must lie in (0, 2]")
        if any(len(polygon) < 3 for polygon in self.shadows):
            raise ValueError("shadows: every polygon needs at least 3 points")
        return self


class CameraSpec(_Section):
    noise_sigma: float | None = Field(None, ge=0, le=30, description="override [sim.camera] noise_sigma")
    motion_blur: bool = True
    blur_px: tuple[float, float] = Field((0.0, 0.0), description="extra image motion during the exposure (dx, dy px; vibration), added to the motion's own")


class LinkSpec(_Section):
    """A lossy Wi-Fi link: each navdata packet and each AT datagram is lost with these odds (seeded, independent)."""

    navdata_loss: float = Field(0.0, ge=0, le=0.9, description="share of navdata packets (UDP 5554) that never arrive")
    at_loss: float = Field(0.0, ge=0, le=0.9, description="share of AT datagrams (UDP 5556) the drone never receives")


class EventSpec(_Section):
    """A scripted disturbance active during [start_s, start_s + duration_s)."""

    kind: Literal["video_dropout", "navdata_loss", "occlusion"]
    start_s: float = Field(ge=0)
    duration_s: float = Field(gt=0)
    polygon: tuple[tuple[float, float], ...] = Field((), description="occlusion: polygon on the deck in L (m)")
    colour_bgr: tuple[int, int, int] = Field((30, 30, 30), description="occlusion: its colour (a tarp, a rope, a boot)")

    @model_validator(mode="after")
    def _polygon(self) -> "EventSpec":
        if self.kind == "occlusion" and len(self.polygon) < 3:
            raise ValueError("an occlusion needs a polygon of at least 3 points")
        return self

    def active(self, time_s: float) -> bool:
        return self.start_s <= time_s < self.start_s + self.duration_s


class Scenario(_Section):
    name: str = Field(min_length=1)
    description: str = ""
    start: StartSpec = StartSpec()
    ship: ShipSpec = ShipSpec()
    deck: DeckSpecModel = DeckSpecModel()
    sea: SeaSpecModel = SeaSpecModel()
    wind: WindSpec = WindSpec()
    lighting: LightingSpec = LightingSpec()
    camera: CameraSpec = CameraSpec()
    link: LinkSpec = LinkSpec()
    drone_config: dict[str, str] = Field(default_factory=dict, description="AT*CONFIG key → value applied at start")
    events: tuple[EventSpec, ...] = ()

    @model_validator(mode="after")
    def _start_inside_deck(self) -> "Scenario":
        if not self.start.flying:
            half_l, half_w = self.deck.length / 2, self.deck.width / 2
            x = self.start.position[0] + self.deck.pad_offset[0]
            y = self.start.position[1] + self.deck.pad_offset[1]
            if abs(x) > half_l or abs(y) > half_w:
                raise ValueError("a landed start must lie on the deck")
        elif self.start.position[2] <= 0.1:
            raise ValueError("a flying start needs position z > 0.1 m")
        return self

    @property
    def start_yaw(self) -> float:
        return math.radians(self.start.yaw_deg)


def scenario_path(name_or_path: str | Path) -> Path:
    """A bundled scenario by name (``default``, ``wind``...) or a file path."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or candidate.exists() or len(candidate.parts) > 1:
        return candidate
    return SCENARIO_DIR / f"{name_or_path}.toml"


def bundled_scenarios() -> list[str]:
    return sorted(path.stem for path in SCENARIO_DIR.glob("*.toml"))


def parse_scenario(data: dict, source: str = "scenario") -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as error:
        raise ScenarioError(format_validation_error(error, source)) from None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario; every failure is a one-line :class:`ScenarioError`."""
    path = scenario_path(name_or_path)
    data = read_toml(path, ScenarioError, "scenario", f" (bundled: {', '.join(bundled_scenarios())})")
    return parse_scenario(data, str(path))
