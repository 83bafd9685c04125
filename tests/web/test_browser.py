"""The console in a real headless Chromium, against the real product (daemon + simulator).

What an operator does, click by click: the page loads, video and telemetry
are live, take-off lifts the drone (and the page shows it), the PAD chip and
the HUD agree with the pad in view and out of view, the page works on a
phone and a tablet, the Preflight tab shows the checks, and both the
EMERGENCY button and the space bar stop the drone ("Land on pad" is
test_browser_landing.py's, on a product of its own). Every change the page
must show is provoked by the test first. Screenshots go to
``test-artifacts/web/``.
"""

from __future__ import annotations

import asyncio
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
DESKTOP = {"width": 1440, "height": 960}
PHONE = {"width": 390, "height": 844}
TABLET = {"width": 1024, "height": 768}
COMMANDS = ["#btn-takeoff", "#btn-land", "#btn-landing", "#planner", "#btn-abort", "#btn-emergency"]


@pytest.fixture(scope="module")
def chromium() -> str:
    path = shutil.which("chromium") or (CHROMIUM if Path(CHROMIUM).exists() else None)
    if path is None:
        pytest.fail("Chromium not found: `make test` installs the Debian package 'chromium'")
    return path


@pytest_asyncio.fixture(scope="module", **MODULE)
async def product(tmp_path_factory) -> RunningProduct:
    async with helideck_run(tmp_path_factory.mktemp("flight")) as running:
        yield running


@pytest_asyncio.fixture(scope="module", **MODULE)
async def browser(chromium):
    from playwright.async_api import async_playwright

    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        yield browser
        await browser.close()


async def _open(browser, url: str, viewport: dict):  # noqa: ANN001, ANN202
    # bypass_csp: Playwright evaluates its wait conditions as strings, which our CSP rightly forbids.
    page = await browser.new_page(viewport=viewport, bypass_csp=True)
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    await page.goto(url + "/")
    page.errors = errors
    return page


@pytest_asyncio.fixture(scope="module", **MODULE)
async def page(product, browser):
    page = await _open(browser, product.url, DESKTOP)
    yield page
    await page.close()


async def _state(product: RunningProduct) -> dict:
    async with httpx.AsyncClient(base_url=product.url, timeout=10) as client:
        response = await client.get("/api/state")
        response.raise_for_status()
        return response.json()


async def _wait_for(product: RunningProduct, what: str, predicate, timeout_s: float) -> dict:
    """Poll the daemon's state until ``predicate`` (a deadline, not a pause); the failure tells what the flight did."""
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


async def _until(page, script: str, timeout_s: float, what: str) -> None:  # noqa: ANN001
    """Wait (event-driven, in the page) until ``script`` is true; ``timeout_s`` is a deadline naming ``what``."""
    from playwright.async_api import TimeoutError as PlaywrightTimeout

    try:
        await page.wait_for_function(script, timeout=timeout_s * 1000)
    except PlaywrightTimeout:
        raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what} in the page") from None


async def _confirm(page, button: str) -> None:  # noqa: ANN001
    await page.click(button)
    await page.wait_for_selector("#confirm[open]")
    # Take-off holds its confirmation until the preflight checks answer (a deadline: they take a few round trips).
    await page.wait_for_selector("#confirm-ok:not([disabled])", timeout=60000)
    await page.click("#confirm-ok")


def _hovering(state: dict) -> bool:
    nav = state.get("navdata") or {}
    return state["flying"] and nav.get("ctrl_state") in ("HOVERING", "FLYING") and (state.get("altitude_m") or 0) > 0.5


async def _take_off(page, product) -> dict:  # noqa: ANN001
    await _confirm(page, "#btn-takeoff")
    return await _wait_for(product, "take-off and hover", _hovering, 60)


@pytest.mark.asyncio(**MODULE)
async def test_console_loads_with_live_video_and_telemetry(page, product):
    await _until(page, "Number(document.querySelector('#video').dataset.frames) > 5", 60, "video")
    frames0 = int(await page.get_attribute("#video", "data-frames"))
    updates0 = int(await page.get_attribute("#telemetry-count", "data-updates"))
    # Live: more frames and more telemetry arrive (how many per second is the benchmarks' business).
    await _until(page, f"Number(document.querySelector('#video').dataset.frames) >= {frames0 + 5}", 30, "more video frames")
    await _until(page, f"Number(document.querySelector('#telemetry-count').dataset.updates) >= {updates0 + 20}", 30, "more telemetry")
    fps = float(await page.get_attribute("#video", "data-fps") or 0)
    print(f"\npage: video {fps:.1f} fps, daemon rates {(await _state(product))['rates']}")
    assert await page.text_content("#ws-status") == "live"
    assert (await page.text_content("#link")).startswith("SIM")
    # The drone sits on the deck: the test moves it (take-off from the page) before asking the page to show it.
    on_deck = await page.text_content("#altitude")
    await _take_off(page, product)
    await _until(page, "parseFloat(document.querySelector('#altitude').textContent) > 0.5", 30, "the page's altitude after take-off")
    await _until(page, "[...document.querySelectorAll('#numbers-body tr.truth td')].length > 0 && parseFloat(document.querySelectorAll('#numbers-body tr.truth td')[3].textContent) > 0.5",
                 30, "the truth row's z after take-off")
    assert await page.text_content("#altitude") != on_deck
    await page.screenshot(path=str(ARTIFACTS / "01-loaded.png"))
    # Recording indicator on, and its link downloads the MCAP file being written.
    await _until(page, "document.querySelector('#rec-chip').classList.contains('active')", 30, "the recording chip")
    href = await page.get_attribute("#recording", "href")
    async with httpx.AsyncClient(base_url=product.url, timeout=10) as client:
        deadline = time.monotonic() + 30  # the recorder writes in chunks; until the first one the console says so (409)
        while (download := await client.get(href)).status_code == 409 and time.monotonic() < deadline:
            await asyncio.sleep(0.5)
    assert download.status_code == 200 and download.content.startswith(b"\x89MCAP"), (download.status_code, download.content[:16])
    assert not page.errors, page.errors


LOCK_VIEWS = "({chip: document.querySelector('#pad-lock').textContent, hud: document.querySelector('#hud').dataset.lock})"


@pytest.mark.asyncio(**MODULE)
async def test_pad_chip_agrees_with_the_hud_with_the_pad_in_view_and_out_of_it(page, product):
    # Out of view: standing on the pad, the camera (4.5 cm above it) sees too little of it to lock on.
    # (Flying it out of view would leave the drone on dead reckoning, which a loaded machine can make drift.)
    if (await _state(product))["flying"]:
        await _confirm(page, "#btn-land")
        await _wait_for(product, "the landing", lambda s: not s["flying"] and (s.get("altitude_m") or 0) < 0.1, 60)
    await _wait_for(product, "vision results on the deck", lambda s: s["vision_worker"]["alive"] and s["vision_worker"]["fps"] > 0, 60)
    await _until(page, "document.querySelector('#hud').dataset.lock === 'NONE'", 30, "the HUD without a lock on the deck")
    views = await page.evaluate(LOCK_VIEWS)  # one task: both as the page shows them at one instant
    assert views == {"chip": "NONE", "hud": "NONE"}, views
    assert "warn" in await page.get_attribute("#pad-chip", "class")
    await page.screenshot(path=str(ARTIFACTS / "02-pad-out-of-view.png"))
    # In view: the test lifts the drone to hover ~1 m over the pad.
    await _take_off(page, product)
    await _until(page, "(document.querySelector('#hud').dataset.lock || '').startsWith('LOCK')", 60, "the HUD's lock on the pad")
    views = await page.evaluate(LOCK_VIEWS)
    assert views["chip"] == views["hud"] and views["hud"].startswith("LOCK"), views
    assert "ok" in await page.get_attribute("#pad-chip", "class")
    await page.screenshot(path=str(ARTIFACTS / "03-pad-in-view.png"))
    # The gamepad has a chip of its own, named so: not "PAD".
    assert await page.text_content("#gamepad-chip .label") == "GAMEPAD"
    # And back on the deck: out of view again, and no later test inherits a long hover.
    await _confirm(page, "#btn-land")
    await _wait_for(product, "the landing", lambda s: not s["flying"], 60)
    await _until(page, "document.querySelector('#hud').dataset.lock === 'NONE'", 60, "the HUD without a lock after landing")
    views = await page.evaluate(LOCK_VIEWS)
    assert views == {"chip": "NONE", "hud": "NONE"}, views


LAYOUT = """() => {
  const box = (el) => { const r = el.getBoundingClientRect(); return {x: r.left, y: r.top, right: r.right, bottom: r.bottom, w: r.width, h: r.height}; };
  const visible = (el) => { const r = el.getBoundingClientRect(); const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2); return !!hit && (hit === el || el.contains(hit)); };
  const strip = document.querySelector('.status-strip');
  return {
    commands: Object.fromEntries(%s.map((sel) => { const el = document.querySelector(sel); return [sel, {...box(el), visible: visible(el)}]; })),
    video: box(document.querySelector('#video')), bar: box(document.querySelector('.commandbar')), topbar: box(document.querySelector('.topbar')),
    chipTops: [...document.querySelectorAll('.status-strip .chip')].map((c) => Math.round(c.getBoundingClientRect().top)),
    strip: {scrollWidth: strip.scrollWidth, clientWidth: strip.clientWidth, overflowX: getComputedStyle(strip).overflowX},
    viewport: {w: window.innerWidth, h: window.innerHeight}, scrollY: window.scrollY,
  };
}""" % COMMANDS


REACHED = """(selector) => {
  const el = document.querySelector(selector);
  el.scrollIntoView({block: 'center'});
  const r = el.getBoundingClientRect();
  const hit = document.elementFromPoint(r.left + r.width / 2, r.top + r.height / 2);
  return {visible: !!hit && (hit === el || el.contains(hit)), bottom: r.bottom, viewport: window.innerHeight};
}"""


def _assert_layout(layout: dict, size: str) -> None:
    vw, vh = layout["viewport"]["w"], layout["viewport"]["h"]
    for selector, b in layout["commands"].items():
        assert b["w"] > 0 and b["h"] > 0, f"{size}: {selector} is not shown"
        assert b["x"] >= 0 and b["y"] >= 0 and b["right"] <= vw and b["bottom"] <= vh, f"{size}: {selector} {b} is not fully inside the {vw}x{vh} viewport"
        assert b["visible"], f"{size}: something covers {selector}"
    stop = layout["commands"]["#btn-emergency"]
    assert stop["w"] >= 120 and stop["h"] >= 44, f"{size}: EMERGENCY only {stop['w']:.0f}x{stop['h']:.0f} px"
    # No command covers the video: it lies between the top bar and the command bar.
    video, bar, top = layout["video"], layout["bar"], layout["topbar"]
    assert video["bottom"] <= bar["y"] + 0.5 and video["y"] >= top["bottom"] - 0.5, f"{size}: video {video} overlaps the bars (top {top}, commands {bar})"
    # The status chips are one row; what does not fit scrolls sideways.
    assert len(set(layout["chipTops"])) == 1, f"{size}: chips in more than one row: {layout['chipTops']}"
    assert layout["strip"]["overflowX"] == "auto"


@pytest.mark.parametrize("size, viewport", [("phone", PHONE), ("tablet", TABLET)])
@pytest.mark.asyncio(**MODULE)
async def test_every_command_is_on_screen_at_phone_and_tablet_sizes(browser, product, size, viewport):
    page = await _open(browser, product.url, viewport)
    try:
        await _until(page, "Number(document.querySelector('#video').dataset.frames) > 3 && Number(document.querySelector('#telemetry-count').dataset.updates) > 3", 60, "video and telemetry")
        await _until(page, "document.querySelector('#pad-lock').textContent !== '—'", 30, "the chips filled in")
        layout = await page.evaluate(LAYOUT)
        _assert_layout(layout, size)
        await page.screenshot(path=str(ARTIFACTS / f"{size}.png"))
        # Scrolled to the very bottom of the page, every command (EMERGENCY first) is still there.
        await page.evaluate("window.scrollTo(0, document.body.scrollHeight)")
        await _until(page, "window.scrollY > 0", 10, "the page scrolled")
        scrolled = await page.evaluate(LAYOUT)
        for selector, b in scrolled["commands"].items():
            assert b["visible"] and b["bottom"] <= scrolled["viewport"]["h"], f"{size}, scrolled: {selector} {b}"
        await page.screenshot(path=str(ARTIFACTS / f"{size}-scrolled.png"))
        # Commands inside the page (the set-point form's Go, the tabs) are reached by scrolling, and then
        # the command bar does not cover them.
        for selector in ("#btn-setpoint", ".tab[data-tab='preflight']"):
            reached = await page.evaluate(REACHED, selector)
            assert reached["visible"] and reached["bottom"] <= reached["viewport"], f"{size}: {selector} cannot be reached: {reached}"
        # The chip strip scrolls: its last chip can be brought into view.
        if layout["strip"]["scrollWidth"] > layout["strip"]["clientWidth"]:
            await page.evaluate("document.querySelector('.status-strip').scrollLeft = 1e6")
            last = await page.evaluate("(() => { const s = document.querySelector('.status-strip').getBoundingClientRect(); const c = [...document.querySelectorAll('.status-strip .chip')].pop().getBoundingClientRect(); return c.right <= s.right + 1 && c.left >= s.left - 1; })()")
            assert last, f"{size}: the last chip cannot be scrolled into view"
        assert not page.errors, page.errors
    finally:
        await page.close()


@pytest.mark.asyncio(**MODULE)
async def test_preflight_tab_shows_every_check_and_the_verdict(page, product):
    async with httpx.AsyncClient(base_url=product.url, timeout=60) as client:
        names = [check["name"] for check in (await client.get("/api/preflight")).json()["checks"]]
    await page.click(".tab[data-tab='preflight']")
    assert await page.is_visible("#tab-preflight") and not await page.is_visible("#tab-flight")
    await page.click("#btn-preflight")
    await _until(page, "document.querySelector('#preflight-status').textContent.startsWith('checked at')", 60, "the checks run from the page")
    rows = await page.evaluate("[...document.querySelectorAll('#preflight-body tr')].map((r) => ({name: r.dataset.check, ok: r.classList.contains('ok'), cells: [...r.cells].map((c) => c.textContent)}))")
    assert [row["name"] for row in rows] == names, "the page shows every check the daemon runs, in its order"
    for row in rows:
        assert row["cells"][1] == ("go" if row["ok"] else "NO-GO") and row["cells"][2] and row["cells"][3], row
    verdict = await page.text_content("#preflight-go")
    assert verdict == ("GO" if all(row["ok"] for row in rows) else "NO-GO"), (verdict, rows)
    # The top bar's chip shows the daemon's latest verdict: the run just made from this page.
    await _until(page, f"document.querySelector('#preflight-verdict').textContent === {verdict!r}", 30, "the PREFLIGHT chip")
    await page.screenshot(path=str(ARTIFACTS / "04-preflight.png"))
    await page.click(".tab[data-tab='flight']")
    assert await page.is_visible("#tab-flight")


@pytest.mark.asyncio(**MODULE)
async def test_emergency_button_stops_the_drone(page, product):
    await _take_off(page, product)
    await page.click("#btn-emergency")
    stopped = await _wait_for(product, "EMERGENCY", lambda s: s["mode"] == "EMERGENCY", 10)
    await _wait_for(product, "motors cut", lambda s: not s["flying"], 10)
    await _until(page, "document.body.classList.contains('in-emergency')", 10, "the page in emergency")
    await page.screenshot(path=str(ARTIFACTS / "05-emergency-button.png"))
    assert stopped["mode"] == "EMERGENCY"


@pytest.mark.asyncio(**MODULE)
async def test_space_bar_stops_the_drone(page, product):
    await _take_off(page, product)
    # Focus a command button first: the space bar must stop the drone, not "click" that button.
    await page.focus("#btn-takeoff")
    await page.keyboard.press("Space")
    await _wait_for(product, "EMERGENCY from the space bar", lambda s: s["mode"] == "EMERGENCY", 10)
    await _wait_for(product, "motors cut", lambda s: not s["flying"], 10)
    assert not await page.is_visible("#confirm[open]")
    await page.screenshot(path=str(ARTIFACTS / "06-emergency-space.png"))
    assert not page.errors, page.errors
