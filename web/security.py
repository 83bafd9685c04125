"""Who may talk to the console: token, origin and host checks, and per-client rate limits.

The console can cut a drone's motors, so it must not be steerable by a web
page the operator happens to have open (cross-origin requests, DNS
rebinding), nor by anyone else on the network when bound off loopback
(bearer token), nor flooded into starving the control loop (token buckets).
There is no CORS middleware on purpose: the console is same-origin only.
"""

from __future__ import annotations

import hmac
import json
import secrets
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from urllib.parse import parse_qs, urlsplit

from daemon.errors import ConfigError
from web.settings import WebSettings, is_loopback_host

Scope = dict
Receive = Callable[[], Awaitable[dict]]
Send = Callable[[dict], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

STATE_CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
MAX_BODY_BYTES = 64 * 1024  # the largest legitimate request body is a few hundred bytes
TOKEN_QUERY_KEY = "token"


def resolve_token(settings: WebSettings) -> str | None:
    """The token every /api call must carry: the configured one, a fresh one off loopback, else none.

    A generated token is printed by the caller at start; it changes on every
    start so a leaked console URL dies with the process.
    """
    if settings.token:
        return settings.token
    if settings.on_loopback:
        return None
    return secrets.token_urlsafe(24)


def check_bind(settings: WebSettings, token: str | None) -> None:
    """Refuse to serve off loopback without a token (a misconfiguration, not a runtime choice)."""
    if not settings.on_loopback and not token:
        raise ConfigError(f"web.host {settings.host!r} is not loopback: a token is required (set web.token or let helideck generate one)")


@dataclass
class TokenBucket:
    """Classic token bucket: ``burst`` calls at once, then ``rate_hz`` sustained."""

    rate_hz: float
    burst: int
    tokens: float = field(init=False)
    stamp: float = field(init=False)

    def __post_init__(self) -> None:
        self.tokens = float(self.burst)
        self.stamp = time.monotonic()

    def take(self, now: float | None = None) -> float:
        """Spend one token; returns 0 on success, else the seconds until one is available."""
        now = time.monotonic() if now is None else now
        self.tokens = min(float(self.burst), self.tokens + (now - self.stamp) * self.rate_hz)
        self.stamp = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return 0.0
        return (1.0 - self.tokens) / self.rate_hz


class RateLimited(Exception):
    """A client spent its bucket; ``retry_after_s`` says when to try again."""

    def __init__(self, bucket: str, retry_after_s: float) -> None:
        super().__init__(f"too many {bucket} requests; retry in {retry_after_s:.2f} s")
        self.bucket = bucket
        self.retry_after_s = retry_after_s


class RateLimiter:
    """One bucket per (client, kind); the table is bounded so spoofed clients cannot grow it forever."""

    MAX_CLIENTS = 1024

    def __init__(self, limits: dict[str, tuple[float, int]]) -> None:
        self._limits = limits
        self._buckets: dict[tuple[str, str], TokenBucket] = {}

    def check(self, kind: str, client: str) -> None:
        key = (kind, client)
        bucket = self._buckets.get(key)
        if bucket is None:
            if len(self._buckets) >= self.MAX_CLIENTS:
                self._buckets.pop(next(iter(self._buckets)))
            rate, burst = self._limits[kind]
            bucket = self._buckets[key] = TokenBucket(rate, burst)
        wait = bucket.take()
        if wait > 0:
            raise RateLimited(kind, wait)


def _headers(scope: Scope) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}


def presented_token(scope: Scope) -> str | None:
    """The bearer token of a request: the header, or ``?token=`` where a browser cannot set headers."""
    auth = _headers(scope).get("authorization", "")
    if auth[:7].lower() == "bearer ":
        return auth[7:].strip()
    # <a download> links and WebSocket handshakes cannot carry headers; GETs only, never commands.
    if scope["type"] == "websocket" or scope.get("method") == "GET":
        values = parse_qs(scope.get("query_string", b"").decode("latin-1")).get(TOKEN_QUERY_KEY)
        if values:
            return values[0]
    return None


def _host_name(host_header: str) -> str:
    return urlsplit("//" + host_header).hostname or ""


class GuardMiddleware:
    """Pure ASGI middleware (covers WebSockets too) enforcing host, origin, token and body-size rules.

    Rejections are JSON ``{"error", "detail"}`` like every other error; a
    refused WebSocket handshake is closed with policy-violation 1008.
    """

    def __init__(self, app: ASGIApp, settings: WebSettings, token: str | None) -> None:
        self.app = app
        self.settings = settings
        self.token = token

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        problem = self._problem(scope)
        if problem is not None:
            status, error, detail = problem
            if scope["type"] == "websocket":
                await send({"type": "websocket.close", "code": 1008, "reason": error})
            else:
                await send_json_error(send, status, error, detail)
            return
        if scope["type"] == "http" and scope.get("method") in STATE_CHANGING:
            receive = _limit_body(receive, send)
        await self.app(scope, receive, send)

    def _problem(self, scope: Scope) -> tuple[int, str, str] | None:
        headers = _headers(scope)
        host = headers.get("host", "")
        path: str = scope.get("path", "")
        # DNS rebinding: a loopback console answers only to loopback names.
        if self.settings.on_loopback and host and not is_loopback_host(_host_name(host)):
            return 421, "wrong host", f"this console serves loopback names only, not {host!r}"
        changing = scope["type"] == "websocket" or scope.get("method") in STATE_CHANGING
        if changing:
            origin = headers.get("origin")
            if origin is not None and (origin == "null" or urlsplit(origin).netloc.lower() != host.lower()):
                return 403, "cross-origin request refused", f"origin {origin!r} is not this console"
            if headers.get("sec-fetch-site") == "cross-site":
                return 403, "cross-origin request refused", "Sec-Fetch-Site: cross-site"
        length = headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
            return 413, "request body too large", f"at most {MAX_BODY_BYTES} bytes"
        if self.token is not None and path.startswith("/api"):
            given = presented_token(scope)
            if given is None:
                return 401, "token required", "send 'Authorization: Bearer <token>' (or ?token= on GET and WebSocket)"
            if not hmac.compare_digest(given.encode(), self.token.encode()):
                return 401, "bad token", "the token does not match this console's"
        return None


def _limit_body(receive: Receive, send: Send) -> Receive:
    """Chunked bodies have no Content-Length: count as they arrive and cut the stream past the limit."""
    seen = 0

    async def limited() -> dict:
        nonlocal seen
        message = await receive()
        if message["type"] == "http.request":
            seen += len(message.get("body", b""))
            if seen > MAX_BODY_BYTES:
                return {"type": "http.disconnect"}
        return message

    return limited


async def send_json_error(send: Send, status: int, error: str, detail: object, headers: list[tuple[bytes, bytes]] | None = None) -> None:
    body = json.dumps({"error": error, "detail": detail}).encode()
    await send({
        "type": "http.response.start",
        "status": status,
        "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()), *(headers or [])],
    })
    await send({"type": "http.response.body", "body": body})
