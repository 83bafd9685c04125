"""``[preflight]``: the limits a link, a camera, a battery and a disk must meet before take-off."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class PreflightSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    window_s: float = Field(gt=0.5, le=60.0, description="s of navdata, video and vision results the rates and shares are measured over")
    navdata_min_hz: float = Field(gt=0.0, le=250.0, description="Hz of valid navdata at least (demo mode sends 15 Hz, full mode 200 Hz)")
    navdata_max_loss: float = Field(ge=0.0, lt=1.0, description="share of navdata packets missing (gaps in their sequence numbers) at most")
    at_probes: int = Field(ge=1, le=20, description="CONFIG round trips timed for the AT check")
    at_round_trip_max_s: float = Field(gt=0.0, le=10.0, description="s, slowest CONFIG → command-ack → ack cleared at most")
    battery_flight_percent: float = Field(ge=0.0, le=100.0, description="% a landing flight needs above the landing reserve ([landing] battery_min_percent)")
    camera_min_fps: float = Field(gt=0.0, le=60.0, description="decoded bottom-camera frames per second at least")
    pad_min_detected: float = Field(gt=0.0, le=1.0, description="share of vision results that found the pad's pose at least")
    pad_min_results: int = Field(ge=1, le=1000, description="vision results in the window needed to judge the pad at all")
    pad_check_min_height_m: float = Field(gt=0.0, le=5.0, description="m of ultrasound altitude below which the camera is too close to see the pad (standing)")
    recording_min_free_mb: float = Field(ge=0.0, description="MB free where recordings are written at least")
