"""Take-off from the console on a preflight no-go asks first, naming the failed checks.

A product of its own on a simulator whose battery starts at 30 %: below the landing reserve plus a
landing flight's worth ([landing] battery_min_percent + [preflight] battery_flight_percent), so the
battery check fails whatever else the machine's load does to the other checks.
"""

from __future__ import annotations

import pytest
import pytest_asyncio

from tests.web.product import RunningProduct, helideck_run
from tests.web.test_browser import (  # noqa: F401 - fixtures
    ARTIFACTS, DESKTOP, MODULE, _hovering, _open, _state, _until, _wait_for, browser, chromium,
)

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(300)]

LOW_BATTERY = """
name = "low-battery-on-deck"
[start]
position = [0.0, 0.0, 0.0]
flying = false
battery_percent = 30.0
"""


@pytest_asyncio.fixture(scope="module", **MODULE)
async def product(tmp_path_factory) -> RunningProduct:
    workdir = tmp_path_factory.mktemp("low-battery")
    scenario = workdir / "low-battery.toml"
    scenario.write_text(LOW_BATTERY)
    async with helideck_run(workdir, "--no-record", "--scenario", str(scenario)) as running:
        yield running


@pytest.mark.asyncio(**MODULE)
async def test_take_off_on_a_no_go_asks_first_and_names_the_failed_checks(browser, product, settings):
    needed = settings.landing.battery_min_percent + settings.preflight.battery_flight_percent
    assert needed > 30.0, "the scenario's battery must fail the preflight"
    page = await _open(browser, product.url, DESKTOP)
    try:
        await _until(page, "Number(document.querySelector('#telemetry-count').dataset.updates) > 3", 60, "telemetry")
        await page.click("#btn-takeoff")
        await page.wait_for_selector("#confirm[open]")
        # The confirmation waits for the checks (a deadline: they take a few round trips), then warns.
        await _until(page, "document.querySelector('#confirm-ok').textContent === 'Take off anyway'", 60, "the no-go warning")
        assert "NO-GO" in await page.text_content("#confirm-title")
        failed = await page.evaluate("[...document.querySelectorAll('#confirm-failed li')].map((li) => li.textContent)")
        assert any(line.startswith("battery:") for line in failed), failed
        assert "preflight checks failed" in await page.text_content("#confirm-text")
        await page.screenshot(path=str(ARTIFACTS / "10-take-off-no-go.png"))
        # Cancelled: nothing was sent.
        await page.click("#confirm-cancel")
        assert not await page.is_visible("#confirm[open]")
        assert not (await _state(product))["flying"]
        # Asked again and confirmed: the operator's word flies it (the daemon flies a no-go take-off and logs it).
        await page.click("#btn-takeoff")
        await _until(page, "document.querySelector('#confirm-ok').textContent === 'Take off anyway'", 60, "the no-go warning again")
        await page.click("#confirm-ok")
        await _wait_for(product, "the take-off the operator insisted on", _hovering, 60)
        assert not page.errors, page.errors
    finally:
        await page.close()
