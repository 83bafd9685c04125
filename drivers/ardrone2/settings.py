"""The ``[driver]`` section of ``config.toml``: how to reach the drone and how often to talk to it."""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field


class DriverPorts(BaseModel):
    """The four AR.Drone 2.0 ports; tests and the simulator override them with free ephemeral ones."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    at: int = Field(ge=1, le=65535, description="UDP, AT commands to the drone")
    navdata: int = Field(ge=1, le=65535, description="UDP, navdata from the drone")
    video: int = Field(ge=1, le=65535, description="TCP, PaVE/H.264")
    control: int = Field(ge=1, le=65535, description="TCP, configuration file")


class DroneConfig(BaseModel):
    """The drone's own ``control:`` limits, set by AT*CONFIG right after the handshake (and after a drone restart).

    Written down here rather than left at the drone's defaults because the
    rest of helideck depends on them: a PCMD value is a *fraction* of these
    maxima, so the controller's normalisation must read the same numbers the
    drone flies by (use the SI properties), and the factory
    ``control:altitude_max`` of 3 m is below the planner's search and
    go-around climbs and the 5–10 m evaluations. Ranges are those the
    firmware accepts (SDK 2.0 developer guide).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)
    apply: bool = Field(description="false: leave the drone's own values alone (then they must match these)")
    altitude_max_mm: int = Field(ge=500, le=100_000, description="control:altitude_max; the drone will not climb above it (factory 3000)")
    euler_angle_max_deg: float = Field(gt=0, le=29.5, description="control:euler_angle_max: tilt at PCMD roll/pitch ±1 (SDK default 12°)")
    control_vz_max_mm_s: float = Field(ge=200, le=2000, description="control:control_vz_max: climb rate at gaz ±1 (SDK default 700 mm/s)")
    control_yaw_deg_s: float = Field(ge=40.5, le=350, description="control:control_yaw: yaw rate at yaw ±1 (SDK default 100°/s)")

    @property
    def altitude_max(self) -> float:
        """m"""
        return self.altitude_max_mm / 1000.0

    @property
    def euler_angle_max(self) -> float:
        """rad: the tilt a PCMD roll or pitch of ±1 asks for"""
        return math.radians(self.euler_angle_max_deg)

    @property
    def vz_max(self) -> float:
        """m/s: the climb rate a PCMD gaz of ±1 asks for"""
        return self.control_vz_max_mm_s / 1000.0

    @property
    def yaw_rate_max(self) -> float:
        """rad/s: the yaw rate a PCMD yaw of ±1 asks for"""
        return math.radians(self.control_yaw_deg_s)

    def at_values(self) -> dict[str, str]:
        """``key → value`` as AT*CONFIG carries them (the SDK's units: mm, rad, mm/s, rad/s)."""
        return {
            "control:altitude_max": str(self.altitude_max_mm),
            "control:euler_angle_max": f"{self.euler_angle_max:.6f}",
            "control:control_vz_max": f"{self.control_vz_max_mm_s:.6f}",
            "control:control_yaw": f"{self.yaw_rate_max:.6f}",
        }


class DriverSettings(BaseModel):
    """Link parameters of the AR.Drone 2.0 driver (SPEC §4)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    host: str = Field(min_length=1)
    ports: DriverPorts
    keepalive_hz: float = Field(ge=5.0, le=200.0, description="PCMD/REF resend rate; the drone's watchdog trips after 2 s of silence")
    link_loss_timeout_s: float = Field(gt=0.0, le=10.0, description="no navdata for this long → LinkLost")
    command_timeout_s: float = Field(gt=0.0, le=10.0, description="a move() not renewed for this long decays to hover, so a stalled controller cannot fly the drone away")
    handshake_timeout_s: float = Field(gt=0.0, le=60.0, description="time allowed for the navdata handshake on connect")
    handshake_retry_s: float = Field(gt=0.0, le=5.0, description="resend interval of the handshake's packets")
    ack_timeout_s: float = Field(gt=0.0, le=30.0, description="time allowed for the drone's command-ack after a CONFIG")
    control_timeout_s: float = Field(gt=0.0, le=60.0, description="time allowed to read the configuration on TCP 5559")
    navdata_demo: bool = Field(description="TRUE: 15 Hz demo navdata; FALSE: full 200 Hz navdata with every option")
    video_channel: int = Field(ge=0, le=1, description="0 front camera, 1 bottom camera")
    session_id: str = Field(pattern=r"^[0-9a-f]{8}$", description="CONFIG_IDS ids (8 hex digits, SDK multiconfig)")
    user_id: str = Field(pattern=r"^[0-9a-f]{8}$")
    application_id: str = Field(pattern=r"^[0-9a-f]{8}$")
    video_queue: int = Field(ge=1, le=64, description="decoded frames buffered per consumer; older ones are dropped")
    navdata_queue: int = Field(ge=1, le=1024, description="navdata packets buffered per consumer; older ones are dropped")
    drone_config: DroneConfig

