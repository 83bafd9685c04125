"""Take-off, then "Land on pad" from the console lands the simulated drone on the pad (ground truth decides).

A product of its own (this module's), started after test_browser.py's has stopped: no other test
depends on where this flight ends, and no other flight shares the machine with it. The landing flies
in real time; its accuracy, run by run, is also measured lock-step by ``helideck eval landing``.
"""

from __future__ import annotations

import math

import pytest
import pytest_asyncio

from tests.web.product import RunningProduct, helideck_run
from tests.web.test_browser import (  # noqa: F401 - fixtures
    ARTIFACTS, DESKTOP, MODULE, _confirm, _open, _state, _take_off, _until, _wait_for, browser, chromium,
)

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(300)]


@pytest_asyncio.fixture(scope="module", **MODULE)
async def product(tmp_path_factory) -> RunningProduct:
    async with helideck_run(tmp_path_factory.mktemp("landing"), "--no-record") as running:
        yield running


@pytest.mark.asyncio(**MODULE)
async def test_take_off_then_land_on_pad(browser, product, settings):
    page = await _open(browser, product.url, DESKTOP)
    try:
        before = await _state(product)
        assert not before["flying"]
        await _take_off(page, product)
        # As an operator would: "Land on pad" once the page shows the pad locked and the estimate rides on vision.
        await _wait_for(product, "vision to lock on the pad", lambda s: s["fused"] is not None and s["fused"]["source"].endswith("vision"), 60)
        await _until(page, "document.querySelector('#pad-lock').textContent.startsWith('LOCK')", 30, "the PAD chip's lock")
        await page.screenshot(path=str(ARTIFACTS / "07-hovering.png"))
        await _confirm(page, "#btn-landing")
        await _until(page, "document.querySelector('#message').textContent.includes('accepted')", 10, "the landing accepted")
        await _wait_for(product, "the autonomous landing to start", lambda s: s["mode"] == "AUTOLAND" or not s["flying"], 10)
        await page.screenshot(path=str(ARTIFACTS / "08-landing.png"))
        # The landing flies in real time: while it does, this page would only take CPU from the daemon.
        await page.close()
        # The planner enters LANDED on its tick after the navdata reports the touch-down: a poll between the two
        # reads FINAL, so the wait is for both.
        landed = await _wait_for(product, "touch-down", lambda s: not s["flying"] and (s.get("navdata") or {}).get("ctrl_state") == "LANDED" and s["phase"] == "LANDED", 150)
        page = await _open(browser, product.url, DESKTOP)
        truth = landed["truth"]
        off_centre = math.hypot(truth["x"], truth["y"])
        print(f"\nlanded {off_centre * 100:.1f} cm from the pad centre (truth), phase {landed['phase']}")
        assert off_centre < settings.pad.disc_radius, f"landed {off_centre:.2f} m from the centre, off the {settings.pad.disc_radius} m pad"
        # The page shows the landed phase too (its own telemetry, not our poll): the daemon's phase stays put now.
        await _until(page, "document.querySelector('#phase').textContent === 'LANDED'", 10, "the landed phase on the page")
        await page.screenshot(path=str(ARTIFACTS / "09-landed.png"))
        assert not page.errors, page.errors
    finally:
        await page.close()
