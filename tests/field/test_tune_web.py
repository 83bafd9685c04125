"""The console's tuning endpoints (web/tune.py) on a hazy picture: suggest, check, save, masks, errors.

The daemon behind the app is the web tests' double (tuning needs no flight);
the pictures, the vision pipeline and the configuration file are real.
"""

from __future__ import annotations

import shutil

import cv2
import httpx
import numpy as np
import pytest

from daemon.settings import load_settings
from tests.conftest import REPO
from tests.field.scenes import HOVER_POSES, haze, pixel_of, render_pose
from tests.web.double import DaemonDouble
from web.app import create_app

HOST = {"Host": "127.0.0.1:8000"}


@pytest.fixture(scope="module")
def hazy_png():
    from drivers.simulator.render import Scene

    settings = load_settings(REPO / "config.toml")
    camera = settings.camera("sim")
    image = haze(render_pose(Scene.build(settings.pad), camera, HOVER_POSES[0], np.random.default_rng(5)), 0.55)
    # JPEG: the console's guard caps request bodies at 64 KiB, and the panel sends JPEG too.
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 90])
    assert ok
    return data.tobytes(), pixel_of(camera, HOVER_POSES[0], (0.0, 0.33))


def make_app(config_path=None):
    settings = load_settings(REPO / "config.toml")
    app = create_app(DaemonDouble(), settings.web, token=None, pad=settings.pad, panel_modules=("web.tune",))
    if config_path is not None:
        app.state.config_path = config_path
    return app


@pytest.fixture
def config_copy(tmp_path):
    path = tmp_path / "config.toml"
    shutil.copy(REPO / "config.toml", path)
    return path


async def client_for(app) -> httpx.AsyncClient:
    return httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://127.0.0.1:8000", headers=HOST)


async def test_suggest_check_and_save_round_trip(hazy_png, config_copy):
    data, click = hazy_png
    async with await client_for(make_app(config_copy)) as client:
        panels = (await client.get("/api/panels")).json()
        assert any(p["id"] == "tune" and p["script"] == "tune.js" for p in panels)
        assert (await client.post("/api/tune/frame", content=data, headers={"Content-Type": "image/jpeg"})).json()["width"] == 640
        sim = (await client.get("/api/tune/profiles")).json()["profiles"]["sim"]
        before = (await client.post("/api/tune/check", json={"profile": sim})).json()
        suggested = (await client.post("/api/tune/suggest", json={"x": click[0], "y": click[1]})).json()
        after = (await client.post("/api/tune/check", json={"profile": suggested["profile"]})).json()
        print(f"console tuning on haze: detected before {before['detected']}, after {after['detected']}")
        assert not before["detected"] and after["detected"]
        assert abs(after["z"] - HOVER_POSES[0][0][2]) < 0.05
        mask = await client.post("/api/tune/mask", json={"colour": "green", "range": suggested["profile"]["green"]})
        picture = cv2.imdecode(np.frombuffer(mask.content, np.uint8), cv2.IMREAD_UNCHANGED)
        assert mask.headers["content-type"] == "image/png" and picture.shape[:2] == (360, 640)
        assert np.count_nonzero(picture) > 5000, "the tuned green box must light up the disc"
        saved = await client.post("/api/tune/save", json={"name": "console-haze", "profile": suggested["profile"]})
        assert saved.status_code == 200, saved.text
        assert "console-haze" in (await client.get("/api/tune/profiles")).json()["profiles"]
    assert "console-haze" in load_settings(config_copy).vision.hsv_profiles


async def test_bad_requests_get_named_errors(hazy_png, config_copy):
    data, _ = hazy_png
    async with await client_for(make_app(config_copy)) as client:
        no_frame = await client.post("/api/tune/suggest", json={"x": 1, "y": 1})
        assert no_frame.status_code == 409 and no_frame.json()["error"] == "no working frame"
        junk = await client.post("/api/tune/frame", content=b"not a picture at all", headers={"Content-Type": "image/jpeg"})
        assert junk.status_code == 422 and junk.json()["error"] == "not a picture"
        await client.post("/api/tune/frame", content=data, headers={"Content-Type": "image/jpeg"})
        off_pad = await client.post("/api/tune/suggest", json={"x": 2, "y": 2})
        assert off_pad.status_code == 422 and "green disc" in off_pad.json()["detail"]
        unknown = await client.post("/api/tune/suggest", json={"x": 2, "y": 2, "z": 3})
        assert unknown.status_code == 422
        bad_name = await client.post("/api/tune/save", json={"name": "no spaces", "profile": load_settings(REPO / "config.toml").vision.hsv_profiles["sim"].model_dump()})
        assert bad_name.status_code == 422
        bad_range = await client.post("/api/tune/mask", json={"colour": "green", "range": {"h": [0, 400], "s": [0, 100], "v": [0, 100]}})
        assert bad_range.status_code == 422
        no_raw = await client.post("/api/tune/capture")
        assert no_raw.status_code == 409 and "upload" in no_raw.json()["detail"]
    assert config_copy.read_text() == (REPO / "config.toml").read_text()


async def test_a_console_without_a_config_file_refuses_to_save():
    sim = load_settings(REPO / "config.toml").vision.hsv_profiles["sim"].model_dump()
    async with await client_for(make_app(None)) as client:
        response = await client.post("/api/tune/save", json={"name": "x", "profile": sim})
        assert response.status_code == 409 and response.json()["error"] == "nowhere to save"


async def test_capture_uses_the_daemons_raw_frame(hazy_png):
    data, click = hazy_png
    app = make_app(None)
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    app.state.console.daemon.latest_frame = lambda: image  # the hook a daemon offers for raw pictures
    async with await client_for(app) as client:
        info = (await client.post("/api/tune/capture")).json()
        assert info == {"width": 640, "height": 360, "source": "camera"}
        frame = await client.get("/api/tune/frame.png")
        assert np.array_equal(cv2.imdecode(np.frombuffer(frame.content, np.uint8), cv2.IMREAD_COLOR), image)
