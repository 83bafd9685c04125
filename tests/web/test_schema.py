"""Schemathesis against the console's own OpenAPI spec: no 5xx, and a refused request changes nothing.

Runs in-process through the ASGI transport with the Protocol double (the
web layer is under test, not flight behaviour). Two consoles: one on
loopback without a token, one "bound" off loopback, where every call
without the token must be refused and leave the daemon untouched.
"""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, settings

from tests.conftest import changed, shipped_settings
from tests.web.double import DaemonDouble
from web.app import create_app

TOKEN = "schema-token-0123456789abcdef"
GENEROUS = {"command_rate_hz": 1000.0, "command_burst": 10000, "external_rate_hz": 1000.0, "external_burst": 10000}
STREAMS = "/api/video.mjpeg"  # endless by design; covered by the stream tests

loopback_daemon = DaemonDouble()
loopback_app = create_app(loopback_daemon, changed(shipped_settings().web, **GENEROUS), token=None)
remote_daemon = DaemonDouble()
remote_app = create_app(remote_daemon, changed(shipped_settings().web, host="0.0.0.0", **GENEROUS), token=TOKEN)


def _schema(app, headers=None):
    schema = schemathesis.openapi.from_asgi("/api/openapi.json", app, headers=headers or {})
    schema.config.generation.update(modes=["positive", "negative"], max_examples=25)
    return schema.exclude(path=STREAMS)


loopback_schema = _schema(loopback_app, {"Host": "127.0.0.1:8000"})
remote_schema = _schema(remote_app, {"Authorization": f"Bearer {TOKEN}"})

SETTINGS = settings(deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)


def _check(daemon: DaemonDouble, case, **call):
    before = daemon.state_key
    response = case.call(**call)
    assert response.status_code < 500, f"{case.method} {case.path}: {response.status_code} {response.text[:300]}"
    if response.status_code >= 400:
        assert daemon.state_key == before, f"{case.method} {case.path} -> {response.status_code} changed the state"
        body = response.json()
        assert isinstance(body, dict) and body.get("error"), response.text[:300]
    return response


@loopback_schema.parametrize()
@SETTINGS
def test_loopback_console_never_5xx_and_rejections_change_nothing(case):
    _check(loopback_daemon, case, headers={"Host": "127.0.0.1:8000"})


@remote_schema.parametrize()
@SETTINGS
def test_remote_console_with_token_never_5xx(case):
    _check(remote_daemon, case, headers={"Authorization": f"Bearer {TOKEN}"})


@remote_schema.parametrize()
@SETTINGS
def test_remote_console_without_token_refuses_everything(case):
    before = remote_daemon.state_key
    response = case.call(headers={"Authorization": "Bearer not-the-right-token-at-all"})
    assert response.status_code == 401, f"{case.method} {case.path}: {response.status_code}"
    assert remote_daemon.state_key == before


@pytest.mark.parametrize("path", ["/api/state", "/api/config/vision", "/api/panels"])
def test_spec_lists_the_console_api(path):
    assert path in loopback_app.openapi()["paths"]
