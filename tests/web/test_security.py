"""The console's guard: token off loopback, same-origin only, loopback names only, rate limits, JSON errors.

REST checks run in-process through httpx's ASGI transport against a small
Protocol double (they test the web layer, not flight behaviour); the
WebSocket checks use a real uvicorn server on a free loopback port.
"""

from __future__ import annotations

import asyncio
import json

import httpx
import pytest
import websockets

from daemon.errors import ConfigError
from daemon.interface import Mode
from tests.conftest import changed, shipped_settings
from tests.web.double import DaemonDouble
from web.app import create_app
from web.security import TokenBucket, check_bind, resolve_token
from web.server import serve
from web.settings import is_loopback_host

TOKEN = "test-token-0123456789abcdef"
WEB = shipped_settings().web


def _client(app, host: str = "127.0.0.1:8000") -> httpx.AsyncClient:
    return httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url=f"http://{host}")


@pytest.fixture
def daemon() -> DaemonDouble:
    return DaemonDouble()


@pytest.mark.parametrize(("host", "loopback"), [("127.0.0.1", True), ("localhost", True), ("::1", True), ("[::1]", True), ("127.8.9.1", True), ("0.0.0.0", False), ("192.168.1.10", False), ("example.org", False)])
def test_loopback_detection(host, loopback):
    assert is_loopback_host(host) is loopback


def test_token_is_generated_only_off_loopback():
    assert resolve_token(WEB) is None
    generated = resolve_token(changed(WEB, host="0.0.0.0"))
    assert generated and len(generated) >= 24
    assert resolve_token(changed(WEB, host="0.0.0.0")) != generated  # fresh per start
    assert resolve_token(changed(WEB, token=TOKEN)) == TOKEN


def test_refuses_to_serve_off_loopback_without_token(daemon):
    with pytest.raises(ConfigError, match="web.host"):
        check_bind(changed(WEB, host="0.0.0.0"), None)
    with pytest.raises(ConfigError, match="token"):
        create_app(daemon, changed(WEB, host="10.0.0.2"), token=None)


def test_short_configured_token_is_a_config_error():
    with pytest.raises(ValueError, match="16 characters"):
        changed(WEB, token="short")


def test_token_bucket_allows_burst_then_rate():
    bucket = TokenBucket(rate_hz=2.0, burst=3)
    now = bucket.stamp
    assert [bucket.take(now) for _ in range(3)] == [0.0, 0.0, 0.0]
    wait = bucket.take(now)
    assert wait == pytest.approx(0.5, abs=1e-6)
    assert bucket.take(now + 0.5) == 0.0


async def test_off_loopback_every_api_call_needs_the_token(daemon):
    app = create_app(daemon, changed(WEB, host="0.0.0.0"), token=TOKEN)
    async with _client(app, "192.168.1.20:8000") as client:
        for method, path in [("GET", "/api/state"), ("POST", "/api/takeoff"), ("POST", "/api/emergency"), ("PUT", "/api/mode")]:
            response = await client.request(method, path, json={"mode": "SETPOINT"} if path == "/api/mode" else None)
            assert response.status_code == 401, path
            assert response.json()["error"] == "token required"
        bad = await client.post("/api/takeoff", headers={"Authorization": "Bearer wrong-token-0123456789"})
        assert bad.status_code == 401 and bad.json()["error"] == "bad token"
        # Commands never take the token from the query string (it would end up in logs and history).
        assert (await client.post(f"/api/takeoff?token={TOKEN}")).status_code == 401
        assert daemon.commands == []
        ok = await client.post("/api/takeoff", headers={"Authorization": f"Bearer {TOKEN}"})
        assert ok.status_code == 200 and daemon.commands == [("takeoff", None)]
        # GET streams and downloads may carry it in the query (a browser cannot add headers there).
        assert (await client.get(f"/api/state?token={TOKEN}")).status_code == 200
        # The page itself loads without a token; it then asks for one in the URL fragment.
        assert (await client.get("/")).status_code == 200


async def test_cross_origin_commands_are_refused(daemon):
    app = create_app(daemon, WEB, token=None)
    async with _client(app) as client:
        evil = await client.post("/api/takeoff", headers={"Origin": "http://evil.example"})
        assert evil.status_code == 403 and "origin" in evil.json()["detail"]
        assert (await client.post("/api/emergency", headers={"Origin": "null"})).status_code == 403
        assert (await client.post("/api/land", headers={"Sec-Fetch-Site": "cross-site"})).status_code == 403
        assert daemon.commands == []
        same = await client.post("/api/takeoff", headers={"Origin": "http://127.0.0.1:8000"})
        assert same.status_code == 200
        # No CORS: a cross-origin read gets no Access-Control-Allow-Origin.
        read = await client.get("/api/state", headers={"Origin": "http://evil.example"})
        assert "access-control-allow-origin" not in read.headers


async def test_dns_rebinding_is_refused_on_loopback(daemon):
    app = create_app(daemon, WEB, token=None)
    async with _client(app, "attacker.example:8000") as client:
        response = await client.get("/api/state")
        assert response.status_code == 421 and response.json()["error"] == "wrong host"


async def test_rate_limit_spares_emergency(daemon):
    app = create_app(daemon, changed(WEB, command_rate_hz=0.5, command_burst=2), token=None)
    async with _client(app) as client:
        codes = [(await client.put("/api/mode", json={"mode": "SETPOINT"})).status_code for _ in range(4)]
        assert codes[:2] == [200, 200] and codes[2:] == [429, 429]
        limited = await client.put("/api/mode", json={"mode": "MANUAL"})
        assert limited.status_code == 429 and int(limited.headers["Retry-After"]) >= 1
        assert daemon.mode == Mode.SETPOINT  # the limited call changed nothing
        for _ in range(20):
            assert (await client.post("/api/emergency")).status_code == 200
        assert daemon.mode == Mode.EMERGENCY


async def test_bad_requests_are_json_422_and_change_nothing(daemon):
    app = create_app(daemon, WEB, token=None)
    async with _client(app) as client:
        before = daemon.state_key
        cases = [
            ("PUT", "/api/setpoint", {"x": 1, "y": 0, "z": 1, "yaw_deg": 0, "speed": 3}),  # unknown field
            ("PUT", "/api/setpoint", {"x": 1, "y": 0, "z": 50}),  # out of the daemon's limits
            ("PUT", "/api/setpoint", {"x": "far", "y": 0, "z": 1}),
            ("PUT", "/api/setpoint", {"y": 0, "z": 1}),
            ("PUT", "/api/mode", {"mode": "TURBO"}),
            ("POST", "/api/landing", {"planner": "yolo"}),
            ("POST", "/api/external/velocity", {"vx": 5.0}),
            ("PUT", "/api/config/vision", {"profile": "sim", "debug": True}),
        ]
        for method, path, body in cases:
            response = await client.request(method, path, json=body)
            assert response.status_code == 422, (path, body, response.text)
            payload = response.json()
            assert set(payload) == {"error", "detail"} and payload["error"]
        not_json = await client.put("/api/setpoint", content=b"{x: 1", headers={"Content-Type": "application/json"})
        assert not_json.status_code == 422
        nan = await client.put("/api/setpoint", content=b'{"x": NaN, "y": 0, "z": 1}', headers={"Content-Type": "application/json"})
        assert nan.status_code == 422
        huge = await client.put("/api/setpoint", content=b"[" + b"1," * 40000 + b"1]", headers={"Content-Type": "application/json"})
        assert huge.status_code == 413
        assert daemon.state_key == before
        out_of_range = await client.put("/api/setpoint", json={"x": 1, "y": 0, "z": 50})
        assert out_of_range.json()["detail"]["field"] == "z"


async def test_refused_commands_and_unknown_paths_are_json(daemon):
    app = create_app(daemon, WEB, token=None)
    async with _client(app) as client:
        refused = await client.post("/api/land")
        assert refused.status_code == 409 and refused.json() == {"error": "command rejected", "detail": "not flying"}
        missing = await client.get("/api/nothing-here")
        assert missing.status_code == 404 and missing.json()["error"] == "not found"
        wrong_method = await client.delete("/api/takeoff")
        assert wrong_method.status_code == 405 and wrong_method.json()["error"] == "method not allowed"
        assert (await client.get("/api/recording")).status_code == 404


async def test_console_page_is_not_frameable(daemon):
    app = create_app(daemon, WEB, token=None)
    async with _client(app) as client:
        page = await client.get("/")
        assert page.status_code == 200 and "EMERGENCY" in page.text
        assert page.headers["x-frame-options"] == "DENY"
        assert "frame-ancestors 'none'" in page.headers["content-security-policy"]


async def test_daemon_fault_is_a_json_500_and_the_app_keeps_serving(daemon):
    async def broken() -> None:
        raise ZeroDivisionError("bug in the daemon")

    daemon.takeoff = broken
    app = create_app(daemon, WEB, token=None)
    async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app, raise_app_exceptions=False), base_url="http://127.0.0.1:8000") as client:
        response = await client.post("/api/takeoff")
        assert response.status_code == 500 and response.json()["error"] == "internal error"
        assert (await client.get("/api/state")).status_code == 200


@pytest.fixture
async def served():
    """Start a console on a free loopback port; yields (daemon, port, app) per settings given via the factory."""
    tasks = []

    async def start(settings: WebSettings, token: str | None):
        daemon = DaemonDouble()
        app = create_app(daemon, settings, token=token)
        listening = asyncio.get_running_loop().create_future()
        tasks.append(asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result)))
        return daemon, await listening, app

    yield start
    for task in tasks:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


async def test_websockets_need_the_token_and_same_origin(served):
    # The bind setting says "off loopback" (so the token is enforced) while the test itself listens on loopback.
    daemon, port, _ = await served(changed(WEB, host="0.0.0.0"), TOKEN)
    url = f"ws://127.0.0.1:{port}/api/telemetry"
    with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
        await websockets.connect(url)
    assert refused.value.response.status_code == 403
    with pytest.raises(websockets.exceptions.InvalidStatus):
        await websockets.connect(f"{url}?token=not-the-token-at-all", open_timeout=2)
    with pytest.raises(websockets.exceptions.InvalidStatus):
        await websockets.connect(f"{url}?token={TOKEN}", origin="http://evil.example", open_timeout=2)
    async with websockets.connect(f"{url}?token={TOKEN}", open_timeout=2) as ws:
        state = json.loads(await asyncio.wait_for(ws.recv(), 2))
        assert state["mode"] == "MANUAL" and "fused" in state


@pytest.mark.realtime
async def test_telemetry_pushes_the_snapshots_the_console_takes(served):
    # The console takes a snapshot at telemetry_hz (>= 20 by the schema; the rate reached is `helideck bench web`'s
    # telemetry_hz) and pushes each to the client: on a loaded machine both slow down alike, so the claim is that
    # ratio. Pacing the push at the same rate as the snapshots may skip one when the two fall out of step.
    _, port, app = await served(changed(WEB, telemetry_hz=25), None)
    hub = app.state.console.telemetry
    async with websockets.connect(f"ws://127.0.0.1:{port}/api/telemetry", open_timeout=2) as ws:
        await ws.recv()
        loop = asyncio.get_running_loop()
        published, start = hub.published, loop.time()
        stamps = []
        while loop.time() - start < 2.0:
            stamps.append(json.loads(await asyncio.wait_for(ws.recv(), 5))["t"])
        published = hub.published - published
    assert len(stamps) >= 0.8 * published - 1, f"{len(stamps)} pushed of {published} snapshots taken"
    assert all(b > a for a, b in zip(stamps, stamps[1:]))  # fresh snapshots, not repeats


async def test_external_controller_socket(served):
    daemon, port, _ = await served(WEB, None)
    async with websockets.connect(f"ws://127.0.0.1:{port}/api/external", open_timeout=2) as ws:
        view = json.loads(await asyncio.wait_for(ws.recv(), 2))
        assert set(view) >= {"t", "mode", "fused", "navdata"}
        await ws.send(json.dumps({"vx": 0.2, "vy": 0.0, "vz": 0.0, "yaw_rate_deg_s": 0.0}))
        await ws.send(json.dumps({"vx": 9.0}))  # outside the double's limits
        await ws.send("{not json")
        await ws.send(json.dumps({"vx": 0.1, "warp": 1}))
        errors = []
        while len(errors) < 3:
            message = json.loads(await asyncio.wait_for(ws.recv(), 2))
            if "error" in message:
                errors.append(message["error"])
        assert errors == ["out of range", "invalid request", "invalid request"]
        assert [name for name, _ in daemon.commands] == ["external"]


async def test_viewers_beyond_the_limit_are_refused_not_queued(served):
    _, port, app = await served(changed(WEB, max_stream_clients=1), None)
    async with websockets.connect(f"ws://127.0.0.1:{port}/api/telemetry", open_timeout=2) as first:
        await asyncio.wait_for(first.recv(), 2)
        async with websockets.connect(f"ws://127.0.0.1:{port}/api/telemetry", open_timeout=2) as second:
            with pytest.raises(websockets.exceptions.ConnectionClosed) as closed:
                await asyncio.wait_for(second.recv(), 2)
            assert closed.value.rcvd.code == 1013
        async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as client:
            video = await client.get("/api/video.mjpeg")
            assert video.status_code == 503 and video.json()["error"] == "too many viewers"
        assert app.state.console.stream_clients == 1
        await asyncio.wait_for(first.recv(), 2)  # the first viewer is unaffected
