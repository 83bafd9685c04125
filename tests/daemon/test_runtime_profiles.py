"""A colour profile saved in the Tuning tab switches in flight, without a restart (issue 12 item 4).

The real daemon hovers the simulator 1.2 m over the pad, behind the real
console app with a configuration file of its own. Through the API: save a
profile whose green box matches nothing (``POST /api/tune/save``), select it
(``PUT /api/config/vision``) — a new worker runs it, and the pad is no
longer found; save and select one with the simulator's boxes under a new
name, and it is found again. So the worker runs the saved boxes, not just
the saved name.
"""

from __future__ import annotations

import shutil

import httpx
import pytest

from daemon.components.link import LinkTarget
from daemon.runtime import FlightDaemon
from daemon.settings import load_settings
from daemon.sim_process import SimulatorProcess
from tests.conftest import REPO
from tests.daemon.harness import wait_until
from web.app import create_app

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

HOVER = 'name = "profiles-hover"\n[start]\nposition = [0.0, 0.0, 1.2]\nflying = true\n'
BLIND = {"green": {"h": [0, 5], "s": [0, 2], "v": [0, 2]}, "orange": {"h": [0, 5], "s": [0, 2], "v": [0, 2]}, "white": {"h": [0, 5], "s": [0, 2], "v": [0, 2]}}
RESULTS_TO_JUDGE = 5  # vision results from the new worker before judging what it finds (~0.5 s at 10 fps)


def results_since(daemon: FlightDaemon, t0: float) -> list[float]:
    return [hit for t, hit in daemon.vision.fixes.samples(daemon.now()) if t > t0]


async def switch_to(client: httpx.AsyncClient, daemon: FlightDaemon, name: str) -> float:
    old_pid = daemon.worker.pid
    answer = await client.put("/api/config/vision", json={"profile": name})
    assert answer.status_code == 200, answer.text
    assert answer.json()["profile"] == name and name in answer.json()["profiles"]
    switched = daemon.now()
    await wait_until(lambda: daemon.worker.alive and daemon.worker.pid != old_pid, 60, f"the worker running {name!r}")
    await wait_until(lambda: len(results_since(daemon, switched)) >= RESULTS_TO_JUDGE, 30, f"results with {name!r}")
    assert daemon.snapshot().vision_worker.pipeline == f"default/{name}"
    return switched


async def test_saved_profile_is_selectable_at_once_and_the_worker_runs_it(settings, tmp_path):
    config = tmp_path / "flight.toml"
    shutil.copy(REPO / "config.toml", config)
    scenario = tmp_path / "hover.toml"
    scenario.write_text(HOVER)
    async with SimulatorProcess(None, scenario=str(scenario)) as sim:
        target = LinkTarget("127.0.0.1", sim.ports, simulated=True, truth_port=sim.truth_port)
        async with FlightDaemon(settings, target, record=False, gamepad=False) as daemon:
            app = create_app(daemon, settings.web, token=None, pad=settings.pad)
            app.state.config_path = config
            async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://127.0.0.1", timeout=30) as client:
                await wait_until(lambda: sum(results_since(daemon, 0.0)) >= RESULTS_TO_JUDGE, 60, "the pad found with the configured profile")

                unknown = await client.put("/api/config/vision", json={"profile": "blind"})
                assert unknown.status_code == 409 and "blind" in unknown.text  # not known before it is saved

                saved = await client.post("/api/tune/save", json={"name": "blind", "profile": BLIND})
                assert saved.status_code == 200, saved.text
                assert "selectable now" in saved.json()["note"]
                assert "blind" in (await client.get("/api/config/vision")).json()["profiles"]
                switched = await switch_to(client, daemon, "blind")
                assert sum(results_since(daemon, switched)) == 0, "a green box that matches nothing must find no pad"

                sim_boxes = (await client.get("/api/tune/profiles")).json()["profiles"]["sim"]
                assert (await client.post("/api/tune/save", json={"name": "deck-noon", "profile": sim_boxes})).status_code == 200
                switched = await switch_to(client, daemon, "deck-noon")
                await wait_until(lambda: sum(results_since(daemon, switched)) >= RESULTS_TO_JUDGE, 30, "the pad found again with 'deck-noon'")

                # New boxes under the running profile's name: selecting it again builds a worker with them.
                assert (await client.post("/api/tune/save", json={"name": "deck-noon", "profile": BLIND})).status_code == 200
                switched = await switch_to(client, daemon, "deck-noon")
                assert sum(results_since(daemon, switched)) == 0, "the re-saved boxes must be the ones running"
    assert {"blind", "deck-noon"} <= set(load_settings(config).vision.hsv_profiles), "the saves went into the daemon's own file"
