"""Schema of the ``[web]`` section: where the console listens and how hard it may be pushed.

The console is the only part of the daemon reachable from outside the
process, so its limits (rates, client counts, stall timeouts) are
configuration a site can tighten, not constants buried in handlers.
"""

from __future__ import annotations

import ipaddress

from pydantic import BaseModel, ConfigDict, Field, field_validator


def is_loopback_host(host: str) -> bool:
    """True for names and addresses that only this machine can reach."""
    name = host.strip().strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


class WebSettings(BaseModel):
    """The operator console and REST API (``[web]`` in ``config.toml``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    host: str = Field(min_length=1, description="bind address; off loopback a token is required")
    port: int = Field(ge=0, le=65535, description="TCP port; 0 picks a free one")
    token: str = Field(description="bearer token; empty = generate one when bound off loopback")
    command_rate_hz: float = Field(gt=0, le=1000, description="sustained state-changing calls per client")
    command_burst: int = Field(ge=1, le=10000, description="calls a client may make back to back")
    external_rate_hz: float = Field(gt=0, le=1000, description="external controller velocity commands per client")
    external_burst: int = Field(ge=1, le=10000)
    telemetry_hz: float = Field(ge=20, le=200, description="WebSocket telemetry push rate (issue 6: >= 20 Hz)")
    mjpeg_fps: float = Field(ge=1, le=60, description="most frames a video client is sent per second")
    send_timeout_s: float = Field(gt=0, le=60, description="a client that cannot take one message this long is dropped")
    max_stream_clients: int = Field(ge=1, le=1000, description="concurrent video + telemetry connections")

    @field_validator("token")
    @classmethod
    def _token_is_strong_enough(cls, value: str) -> str:
        if value and len(value) < 16:
            raise ValueError("a configured token must have at least 16 characters")
        return value

    @property
    def on_loopback(self) -> bool:
        return is_loopback_host(self.host)
