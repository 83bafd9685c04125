"""The operating envelope as data: cells of start × sea × wind × ship × light, each run drawn from its seed.

``envelope.toml`` names the values of five axes, each a set of ranges, and
the cells that combine them. :func:`load_envelope` validates it as strictly
as a scenario (one error naming the key); :func:`draw_run` turns a cell and
a seed into the simulator scenario of one run, drawing every parameter
uniformly inside the cell's ranges; :func:`physical_limits` says, from the
airframe's physics and the configured limits, whether the drone can fly a
cell at all — a cell it cannot is still listed, as *outside the envelope*,
with the computed reason.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import cv2
import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

from daemon.errors import HelideckError, format_validation_error, read_toml
from daemon.settings import Settings
from drivers.simulator.physics import GRAVITY
from drivers.simulator.render import camera_pose
from drivers.simulator.scenario import Scenario, parse_scenario
from drivers.simulator.simulation import ship_motion
from estimation.frames import rot_z

ENVELOPE = Path(__file__).resolve().parent / "envelope.toml"
AXES: tuple[str, ...] = ("start", "sea", "wind", "ship", "light")
_DRAW_ATTEMPTS = 2000  # rejection sampling of a start pose by its view; an impossible constraint fails loudly


class EnvelopeError(HelideckError):
    """The envelope file is missing, not TOML, or has a bad key or value; or a cell cannot be drawn (the message names it)."""


def _ordered(bounds: tuple[float, float]) -> tuple[float, float]:
    if not bounds[0] <= bounds[1]:
        raise ValueError(f"a range [low, high] needs low <= high, got {list(bounds)}")
    return bounds


Range = Annotated[tuple[float, float], AfterValidator(_ordered)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RunLimits(_Strict):
    max_time_s: float = Field(gt=0, le=3600, description="simulated seconds before a run counts as never landed")
    start_after_s: float = Field(ge=0, le=60, description="hover before the landing is asked for")


class Margins(_Strict):
    gust_sigmas: float = Field(ge=0, le=5, description="gusts counted in the apparent wind: mean + this many σ")
    climb_share: float = Field(gt=0, le=1, description="fraction of the climb rate the deck's heave may use")


class StartValue(_Strict):
    """A fixed ``position`` or a drawn one (``height``, ``distance`` at a uniform bearing), constrained by the view."""

    description: str = Field(min_length=1)
    position: tuple[float, float, float] | None = None
    height: Range | None = None
    distance: Range | None = None
    yaw_deg: Range
    view: Literal["any", "pad-whole", "arrow-hidden", "pad-hidden"]

    @model_validator(mode="after")
    def _one_way(self) -> "StartValue":
        drawn = self.height is not None and self.distance is not None
        partial = (self.height is None) != (self.distance is None)
        if partial or drawn == (self.position is not None):
            raise ValueError("give either position, or both height and distance")
        low = self.position[2] if self.position is not None else self.height[0]  # type: ignore[index]
        if low <= 0.2:
            raise ValueError("a start must be above 0.2 m")
        if self.distance is not None and self.distance[0] < 0:
            raise ValueError("distance must be >= 0")
        return self


class SeaValue(_Strict):
    description: str = Field(min_length=1)
    heave_amplitude: Range
    heave_period_s: Range
    roll_amplitude_deg: Range
    roll_period_s: Range
    pitch_amplitude_deg: Range
    pitch_period_s: Range
    wave_contrast: Range


class WindValue(_Strict):
    description: str = Field(min_length=1)
    speed: Range
    gust_std: Range
    gust_time_s: Range


class ShipValue(_Strict):
    description: str = Field(min_length=1)
    speed: Range
    turn_rate_deg_s: Range = Field(description="magnitude; each run turns to port or starboard with equal chance")


class LightValue(_Strict):
    description: str = Field(min_length=1)
    sun_elevation_deg: Range
    exposure: Range
    exposure_swing: Range
    exposure_period_s: Range
    ambient: Range
    glare: Range
    blue_gain: Range = Field(description="the light's colour: blue channel gain (warm light < 1)")
    red_gain: Range = Field(description="red channel gain")
    noise_sigma: Range


class Cell(_Strict):
    name: str = Field(pattern=r"^[a-z0-9][a-z0-9-]*$")
    start: str
    sea: str
    wind: str
    ship: str
    light: str


class Envelope(_Strict):
    name: str = Field(min_length=1)
    description: str
    run: RunLimits
    limits: Margins
    starts: dict[str, StartValue] = Field(min_length=1)
    seas: dict[str, SeaValue] = Field(min_length=1)
    winds: dict[str, WindValue] = Field(min_length=1)
    ships: dict[str, ShipValue] = Field(min_length=1)
    lights: dict[str, LightValue] = Field(min_length=1)
    cells: tuple[Cell, ...] = Field(min_length=1)

    def values(self, axis: str) -> dict[str, BaseModel]:
        return getattr(self, f"{axis}s")

    @model_validator(mode="after")
    def _cells_cover_the_axes(self) -> "Envelope":
        names = [c.name for c in self.cells]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"cell names must be unique: {', '.join(twice)}")
        for index, cell in enumerate(self.cells):
            for axis in AXES:
                value = getattr(cell, axis)
                if value not in self.values(axis):
                    raise ValueError(f"cells[{index}] ({cell.name}).{axis}: {value!r} is not one of {', '.join(self.values(axis))}")
        for axis in AXES:
            unused = [v for v in self.values(axis) if all(getattr(c, axis) != v for c in self.cells)]
            if unused:
                raise ValueError(f"{axis}s.{unused[0]}: no cell uses it (the cells must cover every value)")
        return self

    def cell(self, name: str) -> Cell:
        for cell in self.cells:
            if cell.name == name:
                return cell
        raise EnvelopeError(f"no cell {name!r} in envelope {self.name!r}")


def load_envelope(path: str | Path = ENVELOPE) -> Envelope:
    """Load and validate an envelope file; every failure is a one-line :class:`EnvelopeError`."""
    path = Path(path)
    data = read_toml(path, EnvelopeError, "envelope")
    try:
        return Envelope.model_validate(data)
    except ValidationError as error:
        raise EnvelopeError(format_validation_error(error, str(path))) from None


# --------------------------------------------------------------------------- physics: can the drone fly a cell?


@dataclass(frozen=True)
class Capability:
    """What the configured AR.Drone can do, from [sim.flight], [driver.drone_config] and [control.autonomous]."""

    tilt: float  # rad: the steepest tilt the landing controller commands
    drag_per_s: float
    top_airspeed: float  # m/s: g·tan(tilt)/drag, where thrust's horizontal share equals the drag
    climb_rate: float  # m/s the landing controller commands at most
    yaw_rate: float  # rad/s

    @staticmethod
    def of(settings: Settings) -> "Capability":
        drone, auto = settings.driver.drone_config, settings.control.autonomous
        tilt = drone.euler_angle_max * auto.max_horizontal
        drag = settings.sim.flight.drag_per_s
        return Capability(tilt, drag, GRAVITY * math.tan(tilt) / drag, drone.vz_max * auto.max_vertical, drone.yaw_rate_max * auto.max_yaw_rate)


def physical_limits(envelope: Envelope, cell: Cell, settings: Settings) -> list[str]:
    """Why the drone cannot fly this cell (empty: inside the envelope). Worst case over the cell's ranges:
    wind and ship may point any way, so the apparent wind is up to ship speed + wind + gusts."""
    can = Capability.of(settings)
    wind, ship, sea = envelope.winds[cell.wind], envelope.ships[cell.ship], envelope.seas[cell.sea]
    margins = envelope.limits
    reasons: list[str] = []
    apparent = ship.speed[1] + wind.speed[1] + margins.gust_sigmas * wind.gust_std[1]
    if apparent > can.top_airspeed:
        reasons.append(
            f"apparent wind up to {apparent:.1f} m/s (ship {ship.speed[1]:g} + wind {wind.speed[1]:g} + {margins.gust_sigmas:g}σ gusts "
            f"{wind.gust_std[1]:g}) exceeds the top airspeed {can.top_airspeed:.1f} m/s at {math.degrees(can.tilt):.1f}° tilt "
            f"(g·tan(tilt)/drag, drag {can.drag_per_s:g}/s)"
        )
    heave_rate = sea.heave_amplitude[1] * 2 * math.pi / sea.heave_period_s[0]
    if heave_rate > margins.climb_share * can.climb_rate:
        reasons.append(f"the deck heaves at up to {heave_rate:.2f} m/s, more than {margins.climb_share:g} of the {can.climb_rate:.2f} m/s climb rate")
    turn = math.radians(ship.turn_rate_deg_s[1])
    if turn > can.yaw_rate:
        reasons.append(f"the ship turns at {ship.turn_rate_deg_s[1]:g}°/s, faster than the drone yaws ({math.degrees(can.yaw_rate):.0f}°/s)")
    return reasons


# --------------------------------------------------------------------------- drawing one run


@dataclass(frozen=True)
class RunDraw:
    """One run of a cell: the simulator scenario and the parameters drawn for it (for the report)."""

    cell: str
    seed: int
    scenario: Scenario
    parameters: dict[str, float]


def _rng(cell: str, seed: int) -> np.random.Generator:
    """Independent of every other cell's draws for the same seed, and of the simulator's own generators."""
    return np.random.default_rng([seed, zlib.crc32(cell.encode()), 101])


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1])) if bounds[1] > bounds[0] else float(bounds[0])


def draw_run(envelope: Envelope, cell: Cell, seed: int, settings: Settings) -> RunDraw:
    """The scenario of run ``seed`` of ``cell``: every parameter uniform in the cell's ranges (pure: same seed, same run)."""
    rng = _rng(cell.name, seed)
    sea, wind, ship, light = envelope.seas[cell.sea], envelope.winds[cell.wind], envelope.ships[cell.ship], envelope.lights[cell.light]
    turn = _uniform(rng, ship.turn_rate_deg_s) * (1.0 if rng.random() < 0.5 else -1.0)
    data = {
        "name": f"{cell.name}#{seed}",
        "description": f"envelope {envelope.name}, cell {cell.name}, seed {seed}",
        "ship": {
            "surge_speed": _uniform(rng, ship.speed),
            "heading_deg": _uniform(rng, (-180.0, 180.0)),
            "turn_rate_deg_s": turn,
            "heave_amplitude": _uniform(rng, sea.heave_amplitude),
            "heave_period_s": _uniform(rng, sea.heave_period_s),
            "roll_amplitude_deg": _uniform(rng, sea.roll_amplitude_deg),
            "roll_period_s": _uniform(rng, sea.roll_period_s),
            "pitch_amplitude_deg": _uniform(rng, sea.pitch_amplitude_deg),
            "pitch_period_s": _uniform(rng, sea.pitch_period_s),
            "phase_deg": [_uniform(rng, (0.0, 360.0)) for _ in range(3)],
        },
        "sea": {"wave_contrast": _uniform(rng, sea.wave_contrast)},
        "wind": {
            "speed": _uniform(rng, wind.speed),
            "towards_deg": _uniform(rng, (-180.0, 180.0)),
            "gust_std": _uniform(rng, wind.gust_std),
            "gust_time_s": _uniform(rng, wind.gust_time_s),
        },
        "lighting": {
            "sun_elevation_deg": _uniform(rng, light.sun_elevation_deg),
            "sun_azimuth_deg": _uniform(rng, (-180.0, 180.0)),
            "exposure": _uniform(rng, light.exposure),
            "exposure_swing": _uniform(rng, light.exposure_swing),
            "exposure_period_s": _uniform(rng, light.exposure_period_s),
            "ambient": _uniform(rng, light.ambient),
            "glare": _uniform(rng, light.glare),
            "tint_bgr": [_uniform(rng, light.blue_gain), 1.0, _uniform(rng, light.red_gain)],
        },
        "camera": {"noise_sigma": _uniform(rng, light.noise_sigma)},
    }
    start = envelope.starts[cell.start]
    scenario = _with_start(data, start, rng, settings, cell)
    parameters = {
        "start_x": scenario.start.position[0],
        "start_y": scenario.start.position[1],
        "start_z": scenario.start.position[2],
        "start_yaw_deg": scenario.start.yaw_deg,
        "ship_speed": scenario.ship.surge_speed,
        "ship_turn_rate_deg_s": scenario.ship.turn_rate_deg_s,
        "heave_amplitude": scenario.ship.heave_amplitude,
        "roll_amplitude_deg": scenario.ship.roll_amplitude_deg,
        "pitch_amplitude_deg": scenario.ship.pitch_amplitude_deg,
        "wind_speed": scenario.wind.speed,
        "wind_towards_deg": scenario.wind.towards_deg,
        "gust_std": scenario.wind.gust_std,
        "sun_elevation_deg": scenario.lighting.sun_elevation_deg,
        "exposure_swing": scenario.lighting.exposure_swing,
        "glare": scenario.lighting.glare,
    }
    return RunDraw(cell.name, seed, scenario, {k: round(float(v), 4) for k, v in parameters.items()})


def _with_start(data: dict, start: StartValue, rng: np.random.Generator, settings: Settings, cell: Cell) -> Scenario:
    """Draw the start until the camera's view at t = 0 meets the start's constraint (rejection sampling)."""
    for _ in range(_DRAW_ATTEMPTS):
        if start.position is not None:
            position = tuple(float(v) for v in start.position)
        else:
            height = _uniform(rng, start.height)  # type: ignore[arg-type]
            distance = _uniform(rng, start.distance)  # type: ignore[arg-type]
            bearing = _uniform(rng, (-math.pi, math.pi))
            position = (distance * math.cos(bearing), distance * math.sin(bearing), height)
        yaw_deg = _uniform(rng, start.yaw_deg)
        try:
            scenario = parse_scenario({**data, "start": {"position": list(position), "yaw_deg": yaw_deg, "flying": True}}, f"cell {cell.name}")
        except HelideckError as error:
            raise EnvelopeError(str(error)) from None
        if start.view == "any" or view_at_start(scenario, settings) == start.view:
            return scenario
        if start.position is not None:
            break
    raise EnvelopeError(f"cell {cell.name}: start {cell.start!r} cannot meet its view {start.view!r} (no pose found in {_DRAW_ATTEMPTS} draws)")


def view_at_start(scenario: Scenario, settings: Settings) -> str:
    """What the bottom camera sees of the pad at t = 0: ``pad-whole``, ``arrow-hidden`` (part of the disc, none of
    the arrow), ``arrow-visible`` (part of the disc with some of the arrow) or ``pad-hidden``.

    The pose is the simulator's: the drone hovers level in the sea frame at the start position in the pad frame,
    over the deck as the ship's motion has it at t = 0 (so a rolled deck shifts the view).
    """
    camera = settings.camera(settings.sim.camera.profile)
    deck = ship_motion(scenario).pose(0.0)
    r_lb = deck.rotation.T @ rot_z(deck.yaw + scenario.start_yaw)
    r_lc, centre = camera_pose(camera, np.asarray(scenario.start.position, dtype=float), r_lb)
    pad = settings.pad
    angles = np.linspace(0.0, 2 * math.pi, 48, endpoint=False)
    radii = (0.0, 0.5 * pad.disc_radius, pad.disc_radius)
    disc = np.array([[r * math.cos(a), r * math.sin(a), 0.0] for r in radii for a in (angles if r else [0.0])])
    arrow = np.vstack([pad.arrow_triangle, pad.arrow_triangle.mean(axis=0)])
    arrow = np.column_stack((arrow, np.zeros(len(arrow))))
    disc_in, arrow_in = _in_image(camera, r_lc, centre, disc), _in_image(camera, r_lc, centre, arrow)
    if disc_in.all():
        return "pad-whole"
    if not disc_in.any():
        return "pad-hidden"
    return "arrow-visible" if arrow_in.any() else "arrow-hidden"


def _in_image(camera, r_lc: np.ndarray, centre: np.ndarray, points_l: np.ndarray) -> np.ndarray:  # noqa: ANN001 - CameraModel
    in_camera = (points_l - centre) @ r_lc
    ahead = in_camera[:, 2] > 1e-3
    inside = np.zeros(len(points_l), dtype=bool)
    if ahead.any():
        pixels, _ = cv2.projectPoints(in_camera[ahead], np.zeros(3), np.zeros(3), camera.matrix, camera.dist_coeffs)
        pixels = pixels.reshape(-1, 2)
        inside[ahead] = (pixels[:, 0] >= 0) & (pixels[:, 0] <= camera.width - 1) & (pixels[:, 1] >= 0) & (pixels[:, 1] <= camera.height - 1)
    return inside
