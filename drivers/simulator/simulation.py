"""The simulated AR.Drone 2.0 and its world, in process: commands in, navdata and camera frames out.

This is the one place that knows how the drone reacts to AT commands; the
socket server (``server.py``) only moves bytes, and evaluation code drives
the same object directly, many times faster than real time::

    sim = Simulation(settings, "thesis-landing", seed=3)   # deterministic
    sim.apply(parse_at_datagram(datagram))                 # what the server gets
    due = sim.tick()                                       # one physics step (sim.step(dt) for many)
    packet = sim.navdata_packet()                          # bytes the drone would send now
    image = sim.render_frame()                             # bottom camera now (BGR, before H.264)
    sim.truth                                              # GroundTruth: poses in L and W, ...

Drone rules implemented here (SDK 2.0, SPEC §4): sequence numbers must
increase (1 restarts the count, older ones are dropped); without any
command for more than 2 s the watchdog trips and the drone hovers; REF's
take-off bit is read as a level, its emergency bit as a toggle on each
rising edge; PCMD flag 0 is hover; CONFIG sets the command-ack bit until
``CTRL 5``; ``CTRL 4`` asks for the configuration file on TCP 5559; the drone
boots into navdata *bootstrap* mode until ``general:navdata_demo`` is set.

Randomness comes from three generators derived from the seed (wind,
sensors, per-frame camera noise), each drawing a fixed amount per tick or
frame, so same seed + same commands → byte-identical navdata and frames.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from drivers.ardrone2 import at
from drivers.ardrone2.navdata import CtrlState, DroneState as StateBits, FluState
from drivers.simulator import packets
from drivers.simulator.physics import HOVER, DeckArea, DroneState, FlightModel, Limits, PilotInput
from drivers.simulator.render import CameraEffects, DeckSpec, Lighting, Occluder, PlanePose, Scene, SeaSpec, camera_pose
from drivers.simulator.scenario import Scenario, ScenarioError, load_scenario
from drivers.simulator.sensors import Readings, Sensors
from drivers.simulator.ship import DeckPose, ShipMotion, ShipMotionSpec
from drivers.simulator.truth import GroundTruth
from estimation.camera import CameraModel
from estimation.errors import HelideckError
from estimation.frames import euler_from_rotation, rot_z
from estimation.geometry import PadGeometry

_ALWAYS = (
    StateBits.PIC_VERSION_OK
    | StateBits.AT_CODEC_THREAD
    | StateBits.NAVDATA_THREAD
    | StateBits.VIDEO_THREAD
    | StateBits.ACQUISITION_THREAD
    | StateBits.CAMERA_READY
    | StateBits.ALTITUDE_CONTROL
)

# CONFIG keys that change the flight model: key → (unit factor to SI, lowest, highest) as the firmware accepts them.
_LIMIT_KEYS = {
    "control:euler_angle_max": (1.0, 0.0, 0.52),  # rad
    "control:control_vz_max": (0.001, 0.2, 2.0),  # mm/s → m/s
    "control:control_yaw": (1.0, 0.7, 6.11),  # rad/s
    "control:altitude_max": (0.001, 0.5, 100.0),  # mm → m
}


class SimulationError(HelideckError):
    """The simulation was asked for something impossible (e.g. a step that is not a whole number of ticks)."""


@dataclass
class CommandStats:
    """What happened to the commands received (the drone ignores bad ones silently; we count them)."""

    accepted: int = 0
    dropped_old: int = 0
    malformed: int = 0
    bad_config: int = 0
    last_bad: str = ""


@dataclass(frozen=True, slots=True)
class TickDue:
    """What the drone emits at the end of this tick (the caller builds and sends it)."""

    navdata: bool
    frame: bool
    truth: bool


@dataclass(frozen=True, slots=True)
class FrameRequest:
    """A snapshot of everything one camera frame depends on, so it can be rendered off the control loop."""

    index: int
    time_s: float
    channel: int
    body_position_l: np.ndarray
    r_lb: np.ndarray
    r_wb: np.ndarray
    sea_plane: PlanePose
    lighting: Lighting
    effects: CameraEffects
    occluders: tuple[Occluder, ...]
    seed: int


@lru_cache(maxsize=4)
def _deck_scene(pad_json: str, deck: DeckSpec, pad_texel: float) -> Scene:
    """The pad and deck textures are shared by every simulation of the same deck (building them takes about a second)."""
    return Scene.build(PadGeometry.model_validate_json(pad_json), deck, pad_texel_size=pad_texel)


@lru_cache(maxsize=4)
def _scene(pad_json: str, deck: DeckSpec, sea: SeaSpec, pad_texel: float) -> Scene:
    """The world of a run: its deck's shared textures under its own sea (a study draws the sea's contrast per run)."""
    return _deck_scene(pad_json, deck, pad_texel).with_sea(sea)


@dataclass
class _Link:
    """Protocol-level state of the drone (what the AT commands have set)."""

    last_sequence: int = 0
    last_command_time: float | None = None
    pilot: PilotInput = HOVER
    takeoff: bool = False
    emergency_bit: bool = False
    reset_pending: bool = False  # an emergency reset asked for while still falling
    command_ack: bool = False
    config_requested: bool = False
    navdata_mode: str = "bootstrap"  # "bootstrap", "demo" or "full"
    video_channel: int = 0
    config: dict[str, str] = field(default_factory=dict)


def ship_motion(scenario: Scenario) -> ShipMotion:
    """The scenario's ``[ship]`` in SI: where the deck is at any time (pure, so others can ask before a run)."""
    ship = scenario.ship
    return ShipMotion(
        ShipMotionSpec(
            surge_speed=ship.surge_speed,
            heading=math.radians(ship.heading_deg),
            turn_rate=math.radians(ship.turn_rate_deg_s),
            freeboard=ship.freeboard,
            heave_amplitude=ship.heave_amplitude,
            heave_period_s=ship.heave_period_s,
            roll_amplitude=math.radians(ship.roll_amplitude_deg),
            roll_period_s=ship.roll_period_s,
            pitch_amplitude=math.radians(ship.pitch_amplitude_deg),
            pitch_period_s=ship.pitch_period_s,
            phases=tuple(math.radians(p) for p in ship.phase_deg),
        )
    )


class Simulation:
    """One simulated flight. Deterministic for a given settings, scenario, seed and command sequence."""

    def __init__(self, settings, scenario: Scenario | str | Path | None = None, seed: int | None = None) -> None:
        self.settings = settings
        self.sim = settings.sim
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario or self.sim.scenario)
        self.seed = self.sim.seed if seed is None else int(seed)
        self.camera: CameraModel = settings.camera(self.sim.camera.profile)
        self.dt = self.sim.flight.physics_dt_s
        self.ticks = 0
        self.stats = CommandStats()
        sc = self.scenario
        self.ship = ship_motion(sc)
        deck_centre = (-sc.deck.pad_offset[0], -sc.deck.pad_offset[1])
        self.flight = FlightModel(self.sim.flight, DeckArea(deck_centre, sc.deck.length / 2, sc.deck.width / 2))
        self.deck_spec = DeckSpec(length=sc.deck.length, width=sc.deck.width, pad_offset=sc.deck.pad_offset, freeboard=sc.ship.freeboard)
        self.sea_spec = SeaSpec(drift_velocity=sc.sea.drift_velocity, wave_contrast=sc.sea.wave_contrast)
        self._pad_json: str | None = None
        self._wind_rng = np.random.default_rng([self.seed, 0])
        self.sensors = Sensors(self.sim.sensors, np.random.default_rng([self.seed, 1]), self.sim.flight.rest_height)
        self._navdata_loss_rng = np.random.default_rng([self.seed, 3])
        self._at_loss_rng = np.random.default_rng([self.seed, 4])
        self.link = _Link(video_channel=self.sim.drone.video_channel)
        self.link.navdata_mode = "demo" if self.sim.drone.navdata_demo else "bootstrap"
        self.link.config = self._default_config()
        self.limits = self._limits()
        self.navdata_sequence = 0
        self.frame_index = 0
        self._next_navdata = 0.0
        self._next_frame = 0.0
        self._next_truth = 0.0
        self._gust = np.zeros(2)
        self.wind = np.zeros(3)
        self.deck: DeckPose = self.ship.pose(0.0)
        self.state = DroneState(position=np.zeros(3), velocity=np.zeros(3), battery_percent=sc.start.battery_percent)
        start = np.array(sc.start.position, dtype=float)
        if sc.start.flying:
            self.flight.place_flying(self.state, self.deck.to_world(start), self.deck.yaw + sc.start_yaw, self.deck)
            self.link.takeoff = True  # it is flying: as if a client had been sending the take-off REF
        else:
            self.flight.place_on_deck(self.state, start, sc.start_yaw, self.deck)
        for key, value in sc.drone_config.items():
            self._set_config(key, value)
            if self.stats.bad_config:
                raise ScenarioError(f"scenario {sc.name!r}: key 'drone_config.{key}': {self.stats.last_bad}")
        self.link.command_ack = False
        self.readings: Readings = self.sensors.step(self.state, self.flight.surface_below(self.state.position, self.deck), self.deck.position[2], self.dt)

    # ------------------------------------------------------------------ commands

    def _default_config(self) -> dict[str, str]:
        drone = self.sim.drone
        return {
            "general:num_version_config": "1",
            "general:num_version_mb": "34",
            "general:num_version_soft": "2.4.8",
            "general:drone_serial": "HELIDECKSIM00001",
            "general:navdata_demo": "TRUE" if drone.navdata_demo else "FALSE",
            "general:navdata_options": "65537",
            "control:euler_angle_max": f"{math.radians(drone.euler_angle_max_deg):.6f}",
            "control:control_vz_max": f"{drone.control_vz_max_mm:.6f}",
            "control:control_yaw": f"{math.radians(drone.control_yaw_deg):.6f}",
            "control:altitude_max": f"{int(round(drone.altitude_max_mm))}",
            "control:outdoor": "FALSE",
            "control:flight_without_shell": "FALSE",
            "video:video_codec": "129",
            "video:video_channel": str(drone.video_channel),
            "video:codec_fps": f"{int(round(self.sim.video.fps))}",
            "detect:detect_type": "3",
        }

    def _limits(self) -> Limits:
        cfg = self.link.config
        return Limits(
            euler_angle_max=float(cfg["control:euler_angle_max"]),
            vz_max=float(cfg["control:control_vz_max"]) / 1000.0,
            yaw_rate_max=float(cfg["control:control_yaw"]),
            altitude_max=float(cfg["control:altitude_max"]) / 1000.0,
        )

    def _set_config(self, key: str, value: str) -> None:
        if key in _LIMIT_KEYS:
            factor, low, high = _LIMIT_KEYS[key]
            try:
                number = float(value)
            except ValueError:
                number = math.nan
            if not math.isfinite(number) or not low <= number * factor <= high:
                self.stats.bad_config += 1
                self.stats.last_bad = f"CONFIG {key}={value!r}: not a number in the drone's range"
                return
        elif key == "general:navdata_demo":
            if value.upper() not in ("TRUE", "FALSE"):
                self.stats.bad_config += 1
                self.stats.last_bad = f"CONFIG {key}={value!r}: expected TRUE or FALSE"
                return
            value = value.upper()
            self.link.navdata_mode = "demo" if value == "TRUE" else "full"
        elif key == "video:video_channel":
            if value not in ("0", "1"):
                self.stats.bad_config += 1
                self.stats.last_bad = f"CONFIG {key}={value!r}: expected 0 or 1"
                return
            self.link.video_channel = int(value)
        self.link.config[key] = value
        self.link.command_ack = True
        self.limits = self._limits()

    def apply_datagram(self, datagram: bytes) -> None:
        """Parse one UDP 5556 datagram as the drone does and apply its commands."""
        self.apply(at.parse_at_datagram(datagram))

    def apply(self, commands: Iterable[at.AtCommand]) -> None:
        """Apply parsed AT commands in order, at the current simulated time."""
        for command in commands:
            if isinstance(command, at.BadAtCommand):
                self.stats.malformed += 1
                self.stats.last_bad = f"{command.text[:60]!r}: {command.reason}"
                continue
            sequence = command.sequence
            if sequence == at.FIRST_SEQUENCE:
                self.link.last_sequence = 0  # a client (re)starting its count
            if sequence <= self.link.last_sequence:
                self.stats.dropped_old += 1
                continue
            self.link.last_sequence = sequence
            self.link.last_command_time = self.time_s
            self.stats.accepted += 1
            self._apply_one(command)

    def _apply_one(self, command: at.AtCommand) -> None:
        link = self.link
        if isinstance(command, at.Ref):
            link.takeoff = command.takeoff
            if command.emergency and not link.emergency_bit:
                self._toggle_emergency()
            link.emergency_bit = command.emergency
            if not command.emergency:
                link.reset_pending = False
        elif isinstance(command, (at.Pcmd, at.PcmdMag)):
            if command.hover:
                link.pilot = HOVER
            else:
                roll, pitch, gaz, yaw = at.flu_from_pcmd(command.roll, command.pitch, command.gaz, command.yaw)
                link.pilot = PilotInput(True, roll, pitch, gaz, yaw)
        elif isinstance(command, at.Ftrim):
            if not self.state.flying:
                self.sensors.ftrim()
        elif isinstance(command, at.Config):
            self._set_config(command.key, command.value)
        elif isinstance(command, at.ConfigIds):
            link.config["custom:session_id"] = command.session
            link.config["custom:profile_id"] = command.user
            link.config["custom:application_id"] = command.application
        elif isinstance(command, at.Ctrl):
            if command.mode == at.CTRL_MODE_ACK:
                link.command_ack = False
            elif command.mode == at.CTRL_MODE_GET_CONFIG:
                link.config_requested = True
        # CALIB (magnetometer) and COMWDG need nothing beyond resetting the watchdog, done by every command.

    def _toggle_emergency(self) -> None:
        state = self.state
        if not state.emergency:
            state.emergency = True
            state.user_emergency = True
            state.motors_on = False
            if not state.flying:
                state.ctrl = CtrlState.DEFAULT
        elif not state.flying:  # the drone only leaves emergency standing on something
            self._leave_emergency()
        else:  # still falling: done once it lands, if the client still holds the bit
            self.link.reset_pending = True

    def _leave_emergency(self) -> None:
        self.state.emergency = False
        self.state.user_emergency = False
        self.state.ctrl = CtrlState.LANDED
        self.link.reset_pending = False

    def take_config_request(self) -> bool:
        """True once after each ``CTRL 4``: the server then sends :meth:`config_text` on TCP 5559."""
        requested, self.link.config_requested = self.link.config_requested, False
        return requested

    def config_text(self) -> str:
        """The configuration file as the drone sends it: ``key = value`` lines."""
        return "".join(f"{key} = {value}\n" for key, value in self.link.config.items())

    # ------------------------------------------------------------------ time

    @property
    def time_s(self) -> float:
        return self.ticks * self.dt

    @property
    def watchdog_tripped(self) -> bool:
        last = self.link.last_command_time
        return last is None or self.time_s - last > at.WATCHDOG_TIMEOUT_S

    def _event_active(self, kind: str) -> bool:
        t = self.time_s
        return any(e.kind == kind and e.active(t) for e in self.scenario.events)

    @property
    def navdata_lost(self) -> bool:
        """A scripted navdata loss is on: the server sends nothing on UDP 5554."""
        return self._event_active("navdata_loss")

    @property
    def video_lost(self) -> bool:
        return self._event_active("video_dropout")

    def lose_navdata_packet(self) -> bool:
        """Whether the packet just built is lost on the way ([link] navdata_loss); one draw per packet, clients or not."""
        return self._lose(self._navdata_loss_rng, self.scenario.link.navdata_loss)

    def lose_at_datagram(self) -> bool:
        """Whether an AT datagram arriving now is lost on the way ([link] at_loss); one draw per datagram."""
        return self._lose(self._at_loss_rng, self.scenario.link.at_loss)

    @staticmethod
    def _lose(rng: np.random.Generator, share: float) -> bool:
        return share > 0.0 and bool(rng.random() < share)

    def _wind(self) -> np.ndarray:
        w = self.scenario.wind
        decay = math.exp(-self.dt / w.gust_time_s)
        draw = self._wind_rng.standard_normal(2)
        self._gust = self._gust * decay + w.gust_std * math.sqrt(1.0 - decay * decay) * draw
        towards = math.radians(w.towards_deg)
        mean = w.speed * np.array([math.cos(towards), math.sin(towards)])
        return np.array([*(mean + self._gust), 0.0])

    def tick(self) -> TickDue:
        """Advance one physics step and say what the drone emits now."""
        if self.watchdog_tripped and self.link.pilot is not HOVER:
            self.link.pilot = HOVER
        if self.link.reset_pending and not self.state.flying:
            self._leave_emergency()
        self.wind = self._wind()
        t_next = (self.ticks + 1) * self.dt
        deck_next = self.ship.pose(t_next)
        surface = self.flight.step(self.state, self.link.pilot, self.link.takeoff, self.limits, self.wind, deck_next, self.dt)
        self.ticks += 1
        self.deck = deck_next
        self.readings = self.sensors.step(self.state, surface, float(self.deck.position[2]), self.dt)
        t = self.time_s + 1e-9
        navdata = frame = truth = False
        if t >= self._next_navdata:
            navdata = True
            rate = self.sim.navdata.full_hz if self.link.navdata_mode == "full" else self.sim.navdata.demo_hz
            self._next_navdata = max(self._next_navdata + 1.0 / rate, self.time_s)
        if t >= self._next_frame:
            frame = True
            self._next_frame += 1.0 / self.sim.video.fps
            # Counted whether or not anyone renders it, so navdata's frame numbers never depend on video clients.
            self.frame_index += 1
        if t >= self._next_truth:
            truth = True
            self._next_truth += 1.0 / self.sim.navdata.truth_hz
        return TickDue(navdata, frame, truth)

    def step(self, dt: float) -> None:
        """Advance ``dt`` seconds (a whole number of physics ticks)."""
        count = round(dt / self.dt)
        if count < 0 or abs(count * self.dt - dt) > 1e-9:
            raise SimulationError(f"step of {dt} s is not a whole number of {self.dt} s physics ticks")
        for _ in range(count):
            self.tick()

    # ------------------------------------------------------------------ navdata

    def state_bits(self) -> int:
        s, link = self.state, self.link
        bits = _ALWAYS
        if s.flying and s.motors_on:
            bits |= StateBits.FLYING
        if link.command_ack:
            bits |= StateBits.COMMAND_ACK
        if link.navdata_mode == "demo":
            bits |= StateBits.NAVDATA_DEMO
        elif link.navdata_mode == "bootstrap":
            bits |= StateBits.NAVDATA_BOOTSTRAP
        if s.battery_percent < self.sim.flight.battery_low_percent:
            bits |= StateBits.BATTERY_LOW
        if s.emergency:
            bits |= StateBits.EMERGENCY
            bits |= StateBits.USER_EMERGENCY_LANDING if s.user_emergency else StateBits.CUTOUT
        if self.watchdog_tripped:
            bits |= StateBits.COM_WATCHDOG
        if self.readings.ultrasound_deaf:
            bits |= StateBits.ULTRASOUND_DEAF
        if float(np.hypot(self.wind[0], self.wind[1])) > self.sim.flight.too_much_wind:
            bits |= StateBits.TOO_MUCH_WIND
        return int(bits)

    def _ctrl_state(self) -> CtrlState:
        return CtrlState.DEFAULT if self.state.emergency else self.state.ctrl

    def navdata_packet(self) -> bytes:
        """The packet the drone sends now (bootstrap, demo or full); each call is one packet (sequence + 1)."""
        self.navdata_sequence += 1
        bits = self.state_bits()
        if self.link.navdata_mode == "bootstrap":
            return packets.bootstrap_packet(bits, self.navdata_sequence)
        r = self.readings
        wind = self.wind
        inputs = packets.PacketInputs(
            state_bits=bits,
            sequence=self.navdata_sequence,
            time_s=self.time_s,
            flu=FluState(r.roll, r.pitch, r.yaw, r.vx, r.vy, r.vz, r.altitude),
            ctrl_state=self._ctrl_state(),
            minor_state=0,
            battery_percent=int(round(self.state.battery_percent)),
            battery_mv=int(10800 + 17.6 * self.state.battery_percent),
            accel_mg=r.accel_mg,
            gyro_deg_s=r.gyro_deg_s,
            motors_on=self.state.motors_on,
            frame_number=self.frame_index,
            wind_speed=float(np.hypot(wind[0], wind[1])),
            wind_angle_deg=float(np.degrees(np.arctan2(wind[1], wind[0]))),
        )
        if self.link.navdata_mode == "demo":
            return packets.demo_packet(inputs)
        return packets.full_packet(inputs)

    # ------------------------------------------------------------------ camera

    @property
    def scene(self) -> Scene:
        if self._pad_json is None:
            self._pad_json = self.settings.pad.model_dump_json()  # the cache's key, once (the scene is asked for every frame)
        return _scene(self._pad_json, self.deck_spec, self.sea_spec, self.sim.camera.pad_texel_mm / 1000.0)

    def capture(self) -> FrameRequest:
        """Snapshot the inputs of the frame taken now (numbered by the latest frame tick)."""
        sc = self.scenario
        light = sc.lighting
        t = self.time_s
        exposure = light.exposure * (1.0 + light.exposure_swing * math.sin(2 * math.pi * t / light.exposure_period_s))
        lighting = Lighting(
            sun_elevation_rad=math.radians(light.sun_elevation_deg),
            sun_azimuth_rad=math.radians(light.sun_azimuth_deg) - self.deck.yaw,
            exposure=exposure,
            ambient=light.ambient,
            glare=light.glare,
            tint_bgr=light.tint_bgr,
        )
        r_wb = self.state.rotation
        r_lb = self.deck.rotation.T @ r_wb
        body_l = self.deck.to_pad(self.state.position)
        noise = sc.camera.noise_sigma if sc.camera.noise_sigma is not None else self.sim.camera.noise_sigma
        blur = self._blur_px(body_l, r_lb) if sc.camera.motion_blur else (0.0, 0.0)
        # The calm sea in L: W's z = 0 plane, with W's x, y as its texture axes (so waves stay put as the ship moves).
        sea = PlanePose(self.deck.rotation.T, self.deck.to_pad(np.zeros(3)))
        occluders = tuple(Occluder(e.polygon) for e in sc.events if e.kind == "occlusion" and e.active(t))
        request = FrameRequest(
            index=max(0, self.frame_index - 1),
            time_s=t,
            channel=self.link.video_channel,
            body_position_l=body_l,
            r_lb=r_lb,
            r_wb=r_wb,
            sea_plane=sea,
            lighting=lighting,
            effects=CameraEffects(noise_sigma=noise, blur_px=blur),
            occluders=occluders,
            seed=self.seed,
        )
        return request

    def _blur_px(self, body_l: np.ndarray, r_lb: np.ndarray) -> tuple[float, float]:
        """Image motion during the exposure at the image centre: translation over the surface below (deck
        or sea, at its distance) and the body's rotation."""
        exposure = self.sim.video.exposure_ms / 1000.0
        if exposure <= 0:
            return (0.0, 0.0)
        r_lc, _ = camera_pose(self.camera, body_l, r_lb)
        surface = self.flight.surface_below(self.state.position, self.deck)
        v_rel_w = self.state.velocity - surface.velocity
        v_c = r_lc.T @ (self.deck.rotation.T @ v_rel_w)
        omega_c = self.camera.r_bc.T @ self.state.angular_rates
        depth = max(0.05, surface.height + float((r_lb @ self.camera.offset_vector)[2]))
        du = self.camera.fx * (-omega_c[1] - v_c[0] / depth)
        dv = self.camera.fy * (omega_c[0] - v_c[1] / depth)
        return (float(du * exposure), float(dv * exposure))

    def render(self, request: FrameRequest) -> np.ndarray:
        """Pure: the BGR image of a captured frame (front or bottom camera, per ``video:video_channel``)."""
        rng = np.random.default_rng([request.seed, 2, request.index])
        if request.channel == 0:
            return self._front_view(request, rng)
        return self.scene.render(
            self.camera,
            request.body_position_l,
            request.r_lb,
            time_s=request.time_s,
            lighting=request.lighting,
            effects=request.effects,
            sea_plane=request.sea_plane,
            occluders=request.occluders,
            rng=rng,
        )

    def render_frame(self) -> np.ndarray:
        """The camera image now (raw BGR, before H.264)."""
        return self.render(self.capture())

    def _front_view(self, request: FrameRequest, rng: np.random.Generator) -> np.ndarray:
        """The front camera sees sky over sea: a horizon that tilts and moves with the body."""
        cam = self.camera
        image = np.empty((cam.height, cam.width, 3), np.uint8)
        image[:] = (225, 190, 150)
        yaw = euler_from_rotation(request.r_wb)[2]
        # Front camera frame in B: x_C = -y_B, y_C = -z_B, z_C = x_B.
        r_bc_front = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        r_cw = (request.r_wb @ r_bc_front).T
        points = []
        for angle in np.linspace(-1.2, 1.2, 9):
            direction = r_cw @ (rot_z(yaw + angle) @ np.array([1.0, 0.0, 0.0]))
            if direction[2] > 1e-3:
                points.append((cam.fx * direction[0] / direction[2] + cam.cx, cam.fy * direction[1] / direction[2] + cam.cy))
        if len(points) >= 2:
            (x0, y0), (x1, y1) = points[0], points[-1]
            slope = (y1 - y0) / (x1 - x0) if abs(x1 - x0) > 1e-6 else 0.0
            left = y0 - slope * x0
            right = y0 + slope * (cam.width - x0)
            polygon = np.array([[0, left], [cam.width, right], [cam.width, cam.height * 4], [0, cam.height * 4]])
            cv2.fillPoly(image, [np.round(polygon * 16).astype(np.int32)], self.sea_spec.colour_bgr, cv2.LINE_AA, 4)
        return self.scene.apply_effects(image, cam, np.eye(3), request.lighting, request.effects, rng)

    # ------------------------------------------------------------------ truth

    @property
    def truth(self) -> GroundTruth:
        s, d = self.state, self.deck
        r_lb = d.rotation.T @ s.rotation
        surface = self.flight.surface_below(s.position, d)
        v_rel = d.rotation.T @ (s.velocity - d.point_velocity(s.position))
        vec = lambda v: tuple(float(x) for x in v)  # noqa: E731
        return GroundTruth(
            time_s=self.time_s,
            ctrl_state=self._ctrl_state().name,
            state_bits=self.state_bits(),
            battery_percent=float(s.battery_percent),
            body_position_l=vec(d.to_pad(s.position)),
            body_rpy_l=vec(euler_from_rotation(r_lb)),
            body_velocity_l=vec(v_rel),
            body_position_w=vec(s.position),
            body_rpy_w=(float(s.roll), float(s.pitch), float(s.yaw)),
            body_velocity_w=vec(s.velocity),
            deck_position_w=vec(d.position),
            deck_rpy_w=(float(d.roll), float(d.pitch), float(d.yaw)),
            deck_velocity_w=vec(d.velocity),
            wind_w=vec(self.wind),
            surface=surface.kind,
            height_above_surface=float(surface.height),
        )
