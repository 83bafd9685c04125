"""Named driver errors; each is a :class:`HelideckError`, so the CLI prints it as one line."""

from __future__ import annotations

from estimation.errors import HelideckError


class DriverError(HelideckError):
    """Base of everything the AR.Drone 2.0 driver raises on purpose."""


class AtArgumentError(DriverError, ValueError):
    """An AT command argument is out of range (e.g. a PCMD value outside [-1, 1] or not finite)."""


class NavdataError(DriverError, ValueError):
    """A navdata packet is corrupt, truncated or fails its checksum; the receiver counts and drops it.

    ``reason`` is a short stable tag (``checksum``, ``truncated``...) the receiver counts drops by.
    """

    def __init__(self, message: str, reason: str = "corrupt") -> None:
        super().__init__(message)
        self.reason = reason


class PaveError(DriverError, ValueError):
    """A PaVE header is malformed (bad signature, impossible sizes)."""


class LinkError(DriverError):
    """The drone did not answer in time (handshake, command-ack, control channel)."""


class ConfigReadError(DriverError):
    """The control channel (TCP 5559) did not deliver a readable configuration."""
