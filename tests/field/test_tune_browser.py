"""The Tuning panel in a real headless Chromium: upload a hazy picture, click the disc, check, save.

The console app is the real one (``create_app`` with its panel registry) in
this test's event loop on a free port; the daemon behind it is the web
tests' double, since tuning needs no flight.
"""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from daemon.settings import load_settings
from tests.conftest import REPO
from tests.field.scenes import HOVER_POSES, haze, pixel_of, render_pose
from tests.web.double import DaemonDouble

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.timeout(120)]

CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
ARTIFACTS = REPO / "test-artifacts" / "field"


async def until(page, script: str, timeout_s: float = 15.0, what: str = "") -> None:
    """Poll ``script`` (a function of no arguments) from Python: the console's CSP forbids the
    string evaluation Playwright's own wait_for_function relies on."""
    deadline = asyncio.get_running_loop().time() + timeout_s
    while not await page.evaluate(script):
        if asyncio.get_running_loop().time() > deadline:
            status = await page.text_content("#tune-status")
            raise AssertionError(f"timed out waiting for {what or script}; panel status: {status!r}")
        await asyncio.sleep(0.1)


def chromium_path() -> str:
    path = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    if path is None:
        pytest.fail("Chromium not found: `make test` installs the Debian package 'chromium'")
    return path


async def test_tuning_panel_suggests_checks_and_saves(tmp_path):
    from playwright.async_api import async_playwright

    from web.app import create_app
    from web.server import serve
    from drivers.simulator.render import Scene

    settings = load_settings(REPO / "config.toml")
    camera = settings.camera("sim")
    image = haze(render_pose(Scene.build(settings.pad), camera, HOVER_POSES[0], np.random.default_rng(9)), 0.55)
    picture = tmp_path / "hazy.png"
    cv2.imwrite(str(picture), image)
    click = pixel_of(camera, HOVER_POSES[0], (0.0, 0.33))
    config = tmp_path / "config.toml"
    shutil.copy(REPO / "config.toml", config)

    app = create_app(DaemonDouble(), settings.web, token=None, pad=settings.pad, panel_modules=("web.tune",))
    app.state.config_path = config
    daemon = app.state.console.daemon
    daemon.latest_frame = lambda: image  # the raw-picture hook a flight daemon offers the panel
    listening: asyncio.Future[int] = asyncio.get_running_loop().create_future()
    server = asyncio.create_task(serve(app, "127.0.0.1", 0, on_listening=listening.set_result))
    try:
        port = await asyncio.wait_for(listening, 10)
        async with async_playwright() as playwright:
            browser = await playwright.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_ARGS)
            page = await browser.new_page(viewport={"width": 1400, "height": 1000})
            errors: list[str] = []
            page.on("pageerror", lambda error: errors.append(str(error)))
            await page.goto(f"http://127.0.0.1:{port}/")
            await page.click(".tab[data-tab='tune']")
            await page.wait_for_selector("#tune-upload", state="attached")
            await page.set_input_files("#tune-upload", str(picture))
            await until(page, "() => document.querySelector('#tune-status').textContent.includes('picture uploaded')")
            box = await page.locator("#tune-frame").bounding_box()
            await page.mouse.click(box["x"] + (click[0] + 0.5) * box["width"] / 640, box["y"] + (click[1] + 0.5) * box["height"] / 360)
            await until(page, "() => document.querySelector('#tune-status').textContent.includes('suggested from')")
            await until(page, "() => ['green','orange','white'].every(c => document.querySelector('#tune-mask-' + c).naturalWidth === 640)")
            # A slider moves the box and its mask follows.
            first_src = await page.eval_on_selector("#tune-mask-green", "img => img.src")
            await page.eval_on_selector("#tune-green-v-hi", "s => { s.value = 20; s.dispatchEvent(new Event('input')); }")
            await until(page, f"() => document.querySelector('#tune-mask-green').src !== {first_src!r}")
            assert "20" in await page.text_content("#tune-green-v-value")
            # Put the suggestion back by clicking again, then check detection and save.
            await page.evaluate("() => { document.querySelector('#tune-status').textContent = ''; }")
            await page.mouse.click(box["x"] + (click[0] + 0.5) * box["width"] / 640, box["y"] + (click[1] + 0.5) * box["height"] / 360)
            await until(page, "() => document.querySelector('#tune-status').textContent.includes('suggested from')")
            assert await page.eval_on_selector("#tune-green-v-hi", "s => Number(s.value)") > 20
            await page.click("#tune-check-button")
            await until(page, "() => document.querySelector('#tune-check').textContent.startsWith('pad found')")
            await page.fill("#tune-name", "browser-haze")
            await page.click("#tune-save")
            await until(page, "() => document.querySelector('#tune-status').textContent.includes('saved profile browser-haze')")
            assert await page.eval_on_selector("#tune-profile", "s => s.value") == "browser-haze"
            # Live: the panel re-captures the camera picture by itself.
            before = await page.eval_on_selector("#tune-frame", "img => img.src")
            await page.check("#tune-live")
            await until(page, f"() => document.querySelector('#tune-frame').src !== {before!r}", what="a live frame")
            await page.uncheck("#tune-live")
            ARTIFACTS.mkdir(parents=True, exist_ok=True)
            await page.screenshot(path=str(ARTIFACTS / "tuning-panel.png"), full_page=True)
            assert not errors, errors
            await browser.close()
    finally:
        server.cancel()
        with __import__("contextlib").suppress(asyncio.CancelledError):
            await server
    saved = load_settings(config).vision.hsv_profiles["browser-haze"]
    assert saved.green.s[1] < 85, "the saved green box must be the hazy one, not the simulator's"
