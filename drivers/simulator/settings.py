"""The ``[sim]`` section of ``config.toml``: simulator tunables that are not per scenario.

Per-scenario things (start pose, ship motion, wind, lighting, events) live in
the scenario TOML files; this schema holds what every run shares: ports and
rates, the encoder, the AR.Drone 2.0's own configuration defaults, the
onboard autopilot's flight-model constants and the sensor noise magnitudes.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SimPorts(_Section):
    """Loopback ports; the AR.Drone's own by default, so the driver connects unchanged."""

    at: int = Field(ge=0, le=65535, description="UDP, AT commands in (0: any free port)")
    navdata: int = Field(ge=0, le=65535, description="UDP, navdata out")
    video: int = Field(ge=0, le=65535, description="TCP, PaVE/H.264 out")
    control: int = Field(ge=0, le=65535, description="TCP, configuration file out")
    truth: int = Field(ge=0, le=65535, description="TCP, JSON lines of ground truth (evaluation and sim overlay only)")


class SimVideo(_Section):
    fps: float = Field(gt=0, le=60)
    idr_interval_s: float = Field(gt=0, le=10, description="an IDR frame this often (new clients start there)")
    latency_ms: float = Field(ge=0, le=1000, description="capture → first byte on TCP 5555")
    crf: int = Field(ge=0, le=51, description="x264 constant rate factor: lower is better quality")
    preset: str = Field(pattern=r"^(ultrafast|superfast|veryfast|faster|fast|medium)$")
    exposure_ms: float = Field(ge=0, le=40, description="shutter time: sets motion blur at speed")


class SimNavdata(_Section):
    demo_hz: float = Field(gt=0, le=200)
    full_hz: float = Field(gt=0, le=1000)
    truth_hz: float = Field(gt=0, le=1000, description="ground-truth lines per simulated second")


class SimDroneConfig(_Section):
    """The AR.Drone 2.0's configuration defaults; AT*CONFIG overrides them at run time."""

    euler_angle_max_deg: float = Field(gt=0, le=30, description="control:euler_angle_max: tilt at PCMD ±1")
    control_vz_max_mm: float = Field(gt=0, le=2000, description="control:control_vz_max (mm/s): climb rate at gaz ±1")
    control_yaw_deg: float = Field(gt=0, le=350, description="control:control_yaw (deg/s): yaw rate at yaw ±1")
    altitude_max_mm: float = Field(gt=0, le=100_000, description="control:altitude_max: the drone will not climb above")
    navdata_demo: bool = Field(description="general:navdata_demo before any CONFIG (the drone starts in bootstrap mode)")
    video_channel: int = Field(ge=0, le=1, description="video:video_channel before any CONFIG: 0 front, 1 bottom")


class SimFlightModel(_Section):
    """Constants of the onboard autopilot and airframe (SI units)."""

    physics_dt_s: float = Field(gt=0, le=0.02, description="fixed integration step")
    attitude_tau_s: float = Field(gt=0, le=1, description="tilt response time constant to a set-point")
    yaw_rate_tau_s: float = Field(gt=0, le=1)
    vz_tau_s: float = Field(gt=0, le=2, description="vertical-speed response time constant")
    drag_per_s: float = Field(gt=0, le=5, description="linear horizontal drag: terminal speed = g·tan(tilt)/drag")
    hover_kp_per_s2: float = Field(ge=0, le=20, description="position hold over the surface below (optical flow)")
    hover_kv_per_s: float = Field(ge=0, le=20, description="velocity damping of the hover hold")
    hover_trim_per_s2: float = Field(ge=0, le=20, description="integral of the hold's velocity error: trims out wind and drift")
    altitude_kp_per_s: float = Field(ge=0, le=20, description="altitude hold when gaz is zero")
    takeoff_height: float = Field(gt=0.2, le=3, description="hover height above the surface after take-off")
    takeoff_vz: float = Field(gt=0, le=2)
    landing_vz: float = Field(gt=0, le=2)
    rest_height: float = Field(ge=0, le=0.3, description="body origin above the surface when standing on it")
    battery_drain_per_min: float = Field(ge=0, le=100, description="percent per minute with motors on")
    battery_low_percent: float = Field(ge=0, le=100)
    battery_critical_percent: float = Field(ge=0, le=100, description="below: lands itself and refuses take-off")
    too_much_wind: float = Field(gt=0, description="m/s: sets the too-much-wind state bit")


class SimSensors(_Section):
    """Noise and bias magnitudes of what navdata reports (1σ)."""

    attitude_noise_deg: float = Field(ge=0, le=5)
    attitude_bias_deg: float = Field(ge=0, le=5, description="per-run roll/pitch bias until FTRIM")
    yaw_drift_deg_per_min: float = Field(ge=0, le=60, description="random-walk rate of the yaw estimate")
    velocity_noise: float = Field(ge=0, le=1, description="m/s, optical-flow velocity noise at 1 m")
    velocity_noise_growth: float = Field(ge=0, le=10, description="extra fraction of that noise per metre above 1 m (texture shrinks)")
    velocity_bias: float = Field(ge=0, le=1, description="m/s, per-run optical-flow bias")
    accel_bias_mg: float = Field(ge=0, le=500)
    accel_noise_mg: float = Field(ge=0, le=500)
    gyro_noise_deg_s: float = Field(ge=0, le=50)
    altitude_noise: float = Field(ge=0, le=0.5, description="m, ultrasound over the deck")
    sea_altitude_noise: float = Field(ge=0, le=2, description="m, ultrasound over waves")
    ultrasound_max_range: float = Field(gt=0.5, le=20, description="m; beyond it the barometer takes over (deaf bit)")
    baro_noise: float = Field(ge=0, le=2, description="m, altitude noise once ultrasound is deaf")


class SimCamera(_Section):
    profile: str = Field(min_length=1, description="camera profile in [cameras] the sim renders with")
    noise_sigma: float = Field(ge=0, le=30, description="DN per channel")
    pad_texel_mm: float = Field(gt=0.05, le=5, description="finest pad texture level")


class SimSettings(_Section):
    """``[sim]``: the built-in AR.Drone 2.0 simulator."""

    host: str = Field(pattern=r"^127\.\d+\.\d+\.\d+$", description="loopback only")
    scenario: str = Field(min_length=1, description="scenario name in drivers/simulator/scenarios or a TOML path")
    seed: int = Field(ge=0)
    fast_tick_s: float = Field(gt=0, le=1, description="--fast: simulated time advanced per AT datagram")
    ports: SimPorts
    video: SimVideo
    navdata: SimNavdata
    drone: SimDroneConfig
    flight: SimFlightModel
    sensors: SimSensors
    camera: SimCamera
