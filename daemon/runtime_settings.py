"""``[daemon]``: how the flight daemon runs its loops (rates and limits of flight live in ``[control]``/``[safety]``)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from daemon.vision_worker import VisionWorkerSettings


class DaemonSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    target: Literal["sim", "drone"] = Field(description="what `helideck run` flies without --drone/--sim: the built-in simulator or [driver] host")
    snapshot_hz: float = Field(ge=20.0, le=100.0, description="telemetry() rate for the console and external controllers")
    transitions_kept: int = Field(ge=1, le=1000, description="recent transitions carried in each snapshot")
    shutdown: Literal["land", "hover"] = Field(description="what Ctrl-C / SIGTERM does while flying before the process exits")
    shutdown_timeout_s: float = Field(gt=0.0, le=120.0, description="longest wait for the drone to land on shutdown")
    raw_jpeg_hz: float = Field(ge=0.0, le=60.0, description="console frames encoded in the daemon while the vision worker is down")
    control_on_fix: bool = Field(description="a new vision fix ticks the control loop at once, between its [control] rate_hz ticks")
    control_max_hz: float = Field(gt=0.0, le=500.0, description="most control ticks per second, woken ones included (at least [control] rate_hz)")
    vision_worker: VisionWorkerSettings
