"""The console in a real headless Chromium, against the real product (daemon + simulator).

What an operator does, click by click: the page loads, video and telemetry
are live, take-off then "Land on pad" lands the simulated drone on the pad
(ground truth from the simulator decides), and both the EMERGENCY button and
the space bar stop it. Screenshots go to ``test-artifacts/web/``.
"""

from __future__ import annotations

import asyncio
import math
import shutil
import time
from pathlib import Path

import httpx
import pytest
import pytest_asyncio

from tests.conftest import REPO
from tests.web.product import RunningProduct, helideck_run

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(300)]

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = REPO / "test-artifacts" / "web"
MODULE = {"loop_scope": "module"}


@pytest.fixture(scope="module")
def chromium() -> str:
    path = shutil.which("chromium") or (CHROMIUM if Path(CHROMIUM).exists() else None)
    if path is None:
        pytest.fail("Chromium not found: `make test` installs the Debian package 'chromium'")
    return path


@pytest_asyncio.fixture(scope="module", **MODULE)
async def product(tmp_path_factory) -> RunningProduct:
    # `helideck run` starts the simulator through daemon.sim_process (the runtime's part).
    pytest.importorskip("daemon.sim_process", reason="helideck run's simulator process is not in the tree yet")
    async with helideck_run(tmp_path_factory.mktemp("flight")) as running:
        yield running


@pytest_asyncio.fixture(scope="module", **MODULE)
async def page(product, chromium):
    from playwright.async_api import async_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        # bypass_csp: Playwright evaluates its wait conditions as strings, which our CSP rightly forbids.
        page = await browser.new_page(viewport={"width": 1440, "height": 960}, bypass_csp=True)
        errors: list[str] = []
        page.on("pageerror", lambda error: errors.append(str(error)))
        await page.goto(product.url + "/")
        page.errors = errors
        yield page
        await browser.close()


async def _state(product: RunningProduct) -> dict:
    async with httpx.AsyncClient(base_url=product.url, timeout=5) as client:
        response = await client.get("/api/state")
        response.raise_for_status()
        return response.json()


async def _wait_for(product: RunningProduct, what: str, predicate, timeout_s: float) -> dict:
    end = time.monotonic() + timeout_s
    state = await _state(product)
    while not predicate(state):
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}; mode {state['mode']}, phase {state['phase']}, "
                                 f"flying {state['flying']}, truth {state.get('truth')}, rates {state['rates']}\n"
                                 + "".join(f"  {tr['kind']} {tr['source']} -> {tr['target']}: {tr['reason']}\n" for tr in state["transitions"][-12:])
                                 + f"--- helideck run output ---\n{product.log()}")
        await asyncio.sleep(0.25)
        state = await _state(product)
    return state


async def _confirm(page, button: str) -> None:
    await page.click(button)
    await page.wait_for_selector("#confirm[open]")
    await page.click("#confirm-ok")


def _hovering(state: dict) -> bool:
    nav = state.get("navdata") or {}
    return state["flying"] and nav.get("ctrl_state") in ("HOVERING", "FLYING") and (state.get("altitude_m") or 0) > 0.5


async def _take_off(page, product) -> dict:
    await _confirm(page, "#btn-takeoff")
    return await _wait_for(product, "take-off and hover", _hovering, 40)


@pytest.mark.asyncio(**MODULE)
async def test_console_loads_with_live_video_and_telemetry(page, product, settings):
    await page.wait_for_function("Number(document.querySelector('#video').dataset.frames) > 5", timeout=30000)
    frames0 = int(await page.get_attribute("#video", "data-frames"))
    updates0 = int(await page.get_attribute("#telemetry-count", "data-updates"))
    alt_text0 = await page.text_content("#numbers-body")
    await page.wait_for_timeout(2000)
    frames1 = int(await page.get_attribute("#video", "data-frames"))
    updates1 = int(await page.get_attribute("#telemetry-count", "data-updates"))
    fps = float(await page.get_attribute("#video", "data-fps") or 0)
    assert frames1 > frames0, "video frames stopped"
    assert (updates1 - updates0) / 2.0 >= 15, f"telemetry only {(updates1 - updates0) / 2.0:.1f} messages/s in the page"
    # The page shows the annotated frames the daemon makes (one per vision result, up to mjpeg_fps);
    # how many that is depends on the machine's load, so only a floor is asserted here. The endpoint's
    # own >= 15 fps is checked in test_backpressure with a 30 fps source.
    made = min(settings.web.mjpeg_fps, (await _state(product))["rates"]["vision_fps"])
    print(f"\npage: video {fps:.1f} fps (daemon annotates {made:.1f}/s), telemetry {(updates1 - updates0) / 2.0:.1f} messages/s")
    assert fps > 3.0, f"video {fps:.1f} fps in the page, the daemon makes {made:.1f}"
    assert await page.text_content("#ws-status") == "live"
    link = await page.text_content("#link")
    assert link.startswith("SIM"), link
    # The estimate table shows live numbers (the simulator's sensors are noisy, so they move).
    await page.wait_for_function(f"document.querySelector('#numbers-body').textContent !== {alt_text0!r}", timeout=10000)
    await page.screenshot(path=str(ARTIFACTS / "01-loaded.png"))
    # Recording indicator on, and its link downloads the MCAP file being written.
    await page.wait_for_function("document.querySelector('#rec-chip').classList.contains('active')", timeout=10000)
    href = await page.get_attribute("#recording", "href")
    async with httpx.AsyncClient(base_url=product.url, timeout=10) as client:
        for _ in range(40):  # the recorder writes in chunks; until the first one the console says so (409)
            download = await client.get(href)
            if download.status_code != 409:
                break
            await asyncio.sleep(0.5)
    assert download.status_code == 200 and download.content.startswith(b"\x89MCAP"), (download.status_code, download.content[:16])
    assert not page.errors, page.errors


@pytest.mark.asyncio(**MODULE)
async def test_take_off_then_land_on_pad(page, product, settings):
    before = await _state(product)
    assert not before["flying"]
    await _take_off(page, product)
    await _wait_for(product, "vision to lock on the pad (a fused estimate)", lambda s: s["fused"] is not None and s["vision_worker"]["alive"], 60)
    await page.wait_for_timeout(1000)
    await page.screenshot(path=str(ARTIFACTS / "02-hovering.png"))
    await _confirm(page, "#btn-landing")
    await page.wait_for_function("document.querySelector('#message').textContent.includes('accepted')", timeout=5000)
    await _wait_for(product, "the autonomous landing to start", lambda s: s["mode"] == "AUTOLAND" or not s["flying"], 10)
    await page.wait_for_timeout(1500)
    await page.screenshot(path=str(ARTIFACTS / "03-landing.png"))
    landed = await _wait_for(product, "touch-down", lambda s: not s["flying"] and (s.get("navdata") or {}).get("ctrl_state") == "LANDED", 120)
    truth = landed["truth"]
    off_centre = math.hypot(truth["x"], truth["y"])
    print(f"\nlanded {off_centre * 100:.1f} cm from the pad centre (truth), phase {landed['phase']}")
    assert off_centre < settings.pad.disc_radius, f"landed {off_centre:.2f} m from the centre, off the {settings.pad.disc_radius} m pad"
    # The page shows the landed state too (its own telemetry, not our poll).
    await page.wait_for_function("!document.querySelector('#link').textContent.includes('LOST') && document.querySelector('#telemetry-count').dataset.updates > 0")
    for _ in range(20):
        shown, now = await page.text_content("#phase"), (await _state(product))["phase"]
        if shown == now:
            break
        await asyncio.sleep(0.25)
    assert shown == now, f"page shows phase {shown!r}, daemon says {now!r}"
    await page.screenshot(path=str(ARTIFACTS / "04-landed.png"))


@pytest.mark.asyncio(**MODULE)
async def test_emergency_button_stops_the_drone(page, product):
    await _take_off(page, product)
    await page.click("#btn-emergency")
    stopped = await _wait_for(product, "EMERGENCY", lambda s: s["mode"] == "EMERGENCY", 3)
    await _wait_for(product, "motors cut", lambda s: not s["flying"], 10)
    await page.wait_for_function("document.body.classList.contains('in-emergency')", timeout=5000)
    await page.screenshot(path=str(ARTIFACTS / "05-emergency-button.png"))
    assert stopped["mode"] == "EMERGENCY"


@pytest.mark.asyncio(**MODULE)
async def test_space_bar_stops_the_drone(page, product):
    await _take_off(page, product)
    # Focus a command button first: the space bar must stop the drone, not "click" that button.
    await page.focus("#btn-takeoff")
    await page.keyboard.press("Space")
    await _wait_for(product, "EMERGENCY from the space bar", lambda s: s["mode"] == "EMERGENCY", 3)
    await _wait_for(product, "motors cut", lambda s: not s["flying"], 10)
    assert not await page.is_visible("#confirm[open]")
    await page.screenshot(path=str(ARTIFACTS / "06-emergency-space.png"))
    assert not page.errors, page.errors
