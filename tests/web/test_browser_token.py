"""A console that needs a token (as when bound off loopback): the page works once opened with it, and only then.

The real product runs with a configured ``[web] token`` (enforced wherever it
listens); the test listens on loopback and never binds a public address.
"""

from __future__ import annotations

import re

import httpx
import pytest
import pytest_asyncio

from tests.conftest import REPO
from tests.web.product import helideck_run
from tests.web.test_browser import ARTIFACTS, CHROMIUM_ARGS, MODULE, chromium  # noqa: F401 - fixture

pytestmark = [pytest.mark.realtime, pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(180)]

TOKEN = "browser-token-0123456789abcdef"


@pytest_asyncio.fixture(scope="module", **MODULE)
async def guarded(tmp_path_factory):
    pytest.importorskip("daemon.sim_process", reason="helideck run's simulator process is not in the tree yet")
    workdir = tmp_path_factory.mktemp("guarded")
    text = (REPO / "config.toml").read_text()
    config = workdir / "config.toml"
    config.write_text(re.sub(r'(?m)^token = ""', f'token = "{TOKEN}"', text, count=1))
    async with helideck_run(workdir, "--no-record", config=config) as running:
        yield running


@pytest.mark.asyncio(**MODULE)
async def test_page_with_token_streams_and_commands(guarded, chromium):  # noqa: F811 - fixture
    from playwright.async_api import async_playwright

    async with httpx.AsyncClient(base_url=guarded.url, timeout=5) as client:
        assert (await client.get("/api/state")).status_code == 401
        assert (await client.post("/api/emergency")).status_code == 401
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    async with async_playwright() as playwright:
        browser = await playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        try:
            # Without the token the page loads but gets nothing from the API.
            bare = await browser.new_page(bypass_csp=True)
            await bare.goto(guarded.url + "/")
            await bare.wait_for_timeout(2500)
            assert await bare.get_attribute("#video", "data-frames") == "0"
            assert await bare.get_attribute("#telemetry-count", "data-updates") == "0"
            assert "access token" in await bare.text_content("#warnings")
            await bare.close()
            # With it (URL fragment, never sent to the server) everything flows, and the fragment is dropped.
            page = await browser.new_page(viewport={"width": 1440, "height": 960}, bypass_csp=True)
            await page.goto(f"{guarded.url}/#token={TOKEN}")
            await page.wait_for_function("Number(document.querySelector('#video').dataset.frames) > 3", timeout=30000)
            await page.wait_for_function("Number(document.querySelector('#telemetry-count').dataset.updates) > 10", timeout=10000)
            assert TOKEN not in page.url
            await page.keyboard.press("Space")
            await page.wait_for_function("document.querySelector('#message').textContent.startsWith('EMERGENCY: accepted')", timeout=5000)
            await page.wait_for_function("document.querySelector('#mode').textContent === 'EMERGENCY'", timeout=5000)
            await page.screenshot(path=str(ARTIFACTS / "07-token.png"))
        finally:
            await browser.close()
