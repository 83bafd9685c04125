"""The narrow, typed contract between the flight daemon and its front ends.

The web console, the REST/WebSocket API and external controllers (thesis
§4.7's DDPG node) see the daemon only through :class:`FlightDaemonApi` and
the pydantic models here, so the console can be built and tested against any
object that satisfies the Protocol, and the daemon can change inside without
breaking it. Models map 1:1 to JSON: SI units inside, angles at this edge in
degrees and named ``*_deg``. Every estimate carries its timestamp and
uncertainty, because a number without them cannot be trusted by a pilot.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator
from enum import StrEnum
from pathlib import Path
from typing import Literal, Protocol, runtime_checkable

from pydantic import BaseModel, ConfigDict, Field, field_validator

from daemon.errors import HelideckError
from estimation.hsv import HsvProfile

# --------------------------------------------------------------------------- errors


class CommandRejected(HelideckError):
    """A command was refused by the current state (e.g. land while landed); ``reason`` says why."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class SetPointOutOfRange(CommandRejected):
    """A set-point or velocity component lies outside the configured limits."""

    def __init__(self, field: str, value: float, low: float, high: float) -> None:
        super().__init__(f"{field}={value:g} outside the configured limits [{low:g}, {high:g}]")
        self.field = field
        self.value = value
        self.low = low
        self.high = high


# --------------------------------------------------------------------------- inputs


class _Input(BaseModel):
    """Inputs reject unknown fields: a typo must be an error, not a silently ignored value."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _finite(value: float, name: str) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number")
    return value


class Mode(StrEnum):
    """Who decides what the drone does.

    MANUAL: sticks → PCMD. SETPOINT: sticks (or REST) move a pad-frame
    set-point the PID holds. AUTOLAND: a landing planner owns the set-point.
    EXTERNAL: an external controller's velocity commands, behind the limits.
    EMERGENCY: motors cut; only a new take-off after reset leaves it.
    """

    MANUAL = "MANUAL"
    SETPOINT = "SETPOINT"
    AUTOLAND = "AUTOLAND"
    EXTERNAL = "EXTERNAL"
    EMERGENCY = "EMERGENCY"


class SetPoint(_Input):
    """Body position and yaw wanted in the pad frame L (m, degrees at this edge).

    Structural checks happen here; the daemon checks the configured limits
    and raises :class:`SetPointOutOfRange` naming the component.
    """

    x: float = Field(description="m, forward along the arrow")
    y: float = Field(description="m, left")
    z: float = Field(description="m, up, above the pad surface")
    yaw_deg: float = Field(0.0, description="deg, nose relative to the arrow, CCW positive")

    @field_validator("x", "y", "z", "yaw_deg")
    @classmethod
    def _check_finite(cls, value: float, info) -> float:  # noqa: ANN001 - pydantic's ValidationInfo
        return _finite(value, info.field_name)


class LandingRequest(_Input):
    """Start a landing: the PX4-style autonomous state machine, or the thesis' sequential planner (§4.6)."""

    planner: Literal["autonomous", "thesis"] = "autonomous"


class VelocityCommand(_Input):
    """An external controller's wish, in the pad frame; held only for ``hold_s`` then the drone hovers.

    The expiry makes a crashed or stalled controller harmless: no command
    lingers. The daemon clamps nothing silently: out-of-limit values are
    rejected with :class:`SetPointOutOfRange`.
    """

    vx: float = Field(0.0, description="m/s along x_L")
    vy: float = Field(0.0, description="m/s along y_L")
    vz: float = Field(0.0, description="m/s along z_L")
    yaw_rate_deg_s: float = Field(0.0, description="deg/s, CCW positive")
    hold_s: float = Field(0.3, gt=0.0, le=2.0, description="s the command stays valid")

    @field_validator("vx", "vy", "vz", "yaw_rate_deg_s")
    @classmethod
    def _check_finite(cls, value: float, info) -> float:  # noqa: ANN001
        return _finite(value, info.field_name)


class VisionProfileUpdate(_Input):
    """Change the vision worker's pipeline or segmentation profile (None: keep the current value)."""

    pipeline: str | None = Field(None, description="e.g. 'default' or 'thesis'")
    profile: str | None = Field(None, description="segmentation thresholds, e.g. 'sim', 'indoor', 'outdoor'")


# --------------------------------------------------------------------------- outputs


class _View(BaseModel):
    model_config = ConfigDict(frozen=True)


class VisionConfig(_View):
    """What the vision worker runs now, and what it could run."""

    pipeline: str
    profile: str
    pipelines: list[str]
    profiles: list[str]


class PoseView(_View):
    """One body-pose estimate in the pad frame with its uncertainty.

    ``covariance`` is the 4×4 covariance of (x, y, z, yaw) in m² / m·rad /
    rad², or None when the source does not provide one; ``std`` gives the
    square roots of its diagonal in (m, m, m, deg) for display.
    """

    t: float = Field(description="s, time the estimate is valid at (daemon monotonic clock)")
    x: float | None = Field(description="m; null when the frame showed no yaw or only its value modulo 180° (see kind)")
    y: float | None
    z: float
    yaw_deg: float | None
    covariance: list[list[float]] | None = None
    std: list[float] | None = Field(None, description="(m, m, m, deg)")
    source: str = Field(description="e.g. 'ekf', 'median_mean', 'dead_reckoning', 'ellipse', 'arrow', 'corners'")
    kind: Literal["pose", "ambiguous", "relative"] = Field(
        "pose", description="pose: full; ambiguous: yaw known modulo 180° (both hypotheses); relative: the pad's place relative to the body only"
    )
    hypotheses_yaw_deg: list[float] = Field(default_factory=list, description="the yaws of an ambiguous estimate's two hypotheses")
    age_s: float = Field(0.0, description="s between t and the snapshot time")


class Transition(_View):
    """One mode or planner transition, always with the reason it happened."""

    t: float
    kind: Literal["mode", "planner", "safety"]
    source: str
    target: str
    reason: str


class NavdataView(_View):
    """The latest navdata, converted to the project's frames and SI units."""

    t: float
    sequence: int
    ctrl_state: str = Field(description="the drone's major state, e.g. 'LANDED', 'FLYING', 'HOVERING'")
    flying: bool
    emergency: bool
    battery_percent: float
    battery_low: bool
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    altitude_m: float
    velocity: list[float] = Field(description="(vx, vy, vz) m/s in the body frame (FLU)")


class LinkStatus(_View):
    """Health of the link to the drone (or the simulator)."""

    connected: bool
    target: str = Field(description="host the daemon talks to")
    simulated: bool
    navdata_age_s: float | None = Field(description="s since the last navdata packet, None before the first")
    navdata_hz: float
    video_fps: float
    packets_rejected: int = Field(0, description="corrupt or out-of-order navdata packets dropped")


class GamepadStatus(_View):
    connected: bool
    name: str | None = None
    sticks: list[float] = Field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0], description="(x, y, z, yaw) in [-1, 1] after the dead-zone")


class RecordingStatus(_View):
    active: bool
    path: str | None = None
    messages: int = 0
    bytes: int = 0


class VisionWorkerStatus(_View):
    alive: bool
    pid: int | None
    restarts: int
    pipeline: str
    fps: float = Field(description="results per second over the last few seconds")
    latency_ms: float | None = Field(description="capture → result, last result")
    frames_skipped: int = Field(description="frames overwritten before the worker took them (latest-frame-only)")


class Rates(_View):
    """Loop rates measured over the last seconds, Hz."""

    control_hz: float
    telemetry_hz: float
    estimate_hz: float
    video_fps: float
    vision_fps: float


class PreflightCheck(_View):
    """One preflight check: what was measured, against which limit, and what to do when it fails."""

    name: str = Field(description="stable identifier, e.g. 'battery', 'navdata_loss', 'pad_detected'")
    ok: bool
    value: str = Field(description="what was measured, with its unit")
    limit: str = Field(description="what it must be, with its unit")
    advice: str = Field(description="what to do about a failure (or a caveat on a pass); empty when nothing to say")


class PreflightReport(_View):
    """The go/no-go before take-off: ``go`` is true when every check is ok."""

    go: bool
    checks: list[PreflightCheck]


class PreflightVerdict(_View):
    """The latest preflight in brief, for the state and the take-off response."""

    go: bool
    failed: list[str] = Field(description="names of the checks that failed")
    t: float = Field(description="s, daemon monotonic clock, when the checks ran")


class StateSnapshot(_View):
    """Everything the console shows, at one instant."""

    t: float = Field(description="s, daemon monotonic clock")
    wall_time: float = Field(description="s since the Unix epoch, for display")
    mode: Mode
    phase: str = Field(description="planner phase, e.g. 'IDLE', 'SEARCH', 'DESCEND', 'LANDED', 'ABORT'")
    transitions: list[Transition] = Field(description="most recent last")
    flying: bool
    link: LinkStatus
    navdata: NavdataView | None
    battery_percent: float | None
    attitude_deg: list[float] | None = Field(description="(roll, pitch, yaw) deg")
    altitude_m: float | None = Field(description="navdata ultrasound altitude")
    setpoint: SetPoint | None
    fused: PoseView | None = Field(description="the estimate the controller uses (EKF)")
    baseline: PoseView | None = Field(description="thesis median+mean filter with dead reckoning")
    vision: dict[str, PoseView] = Field(description="per-method raw vision estimates of the last frame")
    truth: PoseView | None = Field(None, description="simulator ground truth; display only, never fed to an estimator")
    gamepad: GamepadStatus
    recording: RecordingStatus
    vision_worker: VisionWorkerStatus
    rates: Rates
    warnings: list[str] = Field(default_factory=list, description="active safety conditions, e.g. 'navdata lost 0.7 s: hover'")
    preflight: PreflightVerdict | None = Field(None, description="the latest preflight's verdict (None before the first)")


# --------------------------------------------------------------------------- the daemon


@runtime_checkable
class FlightDaemonApi(Protocol):
    """What the console and external controllers may ask of the flight daemon.

    Commands are coroutines that return once the command is queued to the
    drone (emergency: once the REF bits are on the wire) and raise
    :class:`CommandRejected` when the current state refuses them.
    """

    def snapshot(self) -> StateSnapshot:
        """The state now; cheap, never blocks."""

    def telemetry(self) -> AsyncIterator[StateSnapshot]:
        """Snapshots at ≥ 20 Hz; a slow consumer skips snapshots rather than queueing them."""

    def video_jpeg(self) -> AsyncIterator[bytes]:
        """The latest annotated camera frame as JPEG; a slow consumer skips frames, never queues."""

    async def takeoff(self) -> None: ...

    async def land(self) -> None: ...

    async def start_landing(self, request: LandingRequest) -> None: ...

    async def abort_landing(self) -> None: ...

    async def emergency(self) -> None:
        """Cut the motors now; never waits for vision, the planner or the recorder."""

    async def set_setpoint(self, setpoint: SetPoint) -> None: ...

    async def set_mode(self, mode: Mode) -> None: ...

    def vision_config(self) -> VisionConfig: ...

    async def set_vision_config(self, update: VisionProfileUpdate) -> VisionConfig: ...

    async def save_vision_profile(self, name: str, profile: HsvProfile) -> VisionConfig:
        """Make a colour profile (saved from the Tuning tab) selectable now; CommandRejected if the schema refuses it."""

    async def external_velocity(self, command: VelocityCommand) -> None:
        """Fly by an external controller's velocity (switches to EXTERNAL when allowed)."""

    def recording_path(self) -> Path | None: ...

    async def preflight(self) -> PreflightReport:
        """Run the preflight checks on the live link now (takes a few round trips to the drone)."""
