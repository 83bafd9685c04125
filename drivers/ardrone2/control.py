"""The control channel (TCP 5559): the drone's configuration as ``section:key = value`` lines.

The client connects, then sends ``AT*CTRL=<seq>,4,0`` on the command port;
the drone answers with its whole configuration as text. The drone does not
say how long it is, so the reader stops at whichever comes first: a NUL byte
(the simulator ends with one), the peer closing, or a quiet gap after the
last byte. The simulator formats its answer with :func:`format_config`.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Mapping

from drivers.ardrone2.errors import ConfigReadError

END_OF_CONFIG = b"\x00"
MAX_CONFIG_BYTES = 256 * 1024  # a real dump is ~10 kB


def parse_config(text: str) -> dict[str, str]:
    """``general:navdata_demo = TRUE`` lines → {"general:navdata_demo": "TRUE"}; other lines are skipped."""
    config: dict[str, str] = {}
    for line in text.splitlines():
        key, separator, value = line.partition("=")
        key = key.strip()
        if separator and ":" in key and " " not in key:
            config[key] = value.strip()
    return config


def format_config(config: Mapping[str, str]) -> bytes:
    """The drone's answer: one ``key = value`` line each, then NUL."""
    lines = "".join(f"{key} = {value}\n" for key, value in config.items())
    return lines.encode("utf-8") + END_OF_CONFIG


async def read_config(
    host: str,
    port: int,
    request: Callable[[], None],
    timeout_s: float,
    retry_s: float = 0.5,
    quiet_s: float = 0.25,
) -> dict[str, str]:
    """Connect to the control port, call ``request`` (sends CTRL=4) until bytes flow, read the dump.

    Raises :class:`ConfigReadError` when the port refuses, nothing arrives
    within ``timeout_s``, or the dump is unreadable.
    """
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    try:
        async with asyncio.timeout(timeout_s):
            reader, writer = await asyncio.open_connection(host, port)
    except (OSError, TimeoutError) as error:
        raise ConfigReadError(f"cannot connect to the control port {host}:{port}: {error or 'timed out'}") from None
    data = bytearray()
    try:
        request()
        next_request = loop.time() + retry_s
        while True:
            now = loop.time()
            if now >= deadline:
                if data:
                    break
                raise ConfigReadError(f"no configuration from {host}:{port} within {timeout_s} s")
            wait = min(deadline, next_request if not data else now + quiet_s) - now
            try:
                async with asyncio.timeout(max(wait, 0.001)):
                    chunk = await reader.read(65536)
            except TimeoutError:
                if data:
                    break  # quiet after data: the dump is complete
                if loop.time() >= next_request:
                    request()
                    next_request = loop.time() + retry_s
                continue
            except OSError as error:
                raise ConfigReadError(f"control channel {host}:{port} failed: {error}") from None
            if not chunk:
                break
            data += chunk
            if END_OF_CONFIG in chunk:
                del data[data.index(END_OF_CONFIG):]
                break
            if len(data) > MAX_CONFIG_BYTES:
                raise ConfigReadError(f"configuration from {host}:{port} exceeds {MAX_CONFIG_BYTES} bytes")
    finally:
        writer.close()
        with contextlib.suppress(OSError, TimeoutError):
            async with asyncio.timeout(1.0):
                await writer.wait_closed()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    config = parse_config(text)
    if not config:
        raise ConfigReadError(f"control channel {host}:{port} sent {len(data)} bytes but no 'key = value' lines")
    return config
