"""`--drone HOST` through the real driver against the built-in simulator (its own ephemeral ports).

The simulator speaks the AR.Drone 2.0 protocol on loopback; the field tools
reach it exactly as they would reach a drone, with [driver.ports] pointing
at the simulator's ports in a copy of the configuration.
"""

from __future__ import annotations

import asyncio
import json
import shutil
import sys

import pytest
import pytest_asyncio

from daemon.field.config_edit import write_table
from tests.conftest import REPO

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(180)]
MODULE = {"loop_scope": "module"}


@pytest_asyncio.fixture(scope="module", **MODULE)
async def live_config(tmp_path_factory):
    from daemon.sim_process import SimulatorProcess

    folder = tmp_path_factory.mktemp("live")
    config = folder / "config.toml"
    shutil.copy(REPO / "config.toml", config)
    scenario = folder / "hover.toml"  # calm: hovering 1.5 m over the pad, no scripted events
    scenario.write_text('name = "hover"\ndescription = "Hovering over the pad in calm weather."\n'
                        '[start]\nposition = [0.0, 0.0, 1.5]\nflying = true\n')
    async with SimulatorProcess(str(REPO / "config.toml"), scenario=str(scenario), seed=3) as sim:
        ports = sim.ports
        write_table(config, ("driver", "ports"), {"at": ports.at, "navdata": ports.navdata, "video": ports.video, "control": ports.control})
        yield config


async def helideck(config, *argv: str) -> tuple[int, str, str]:
    process = await asyncio.create_subprocess_exec(
        sys.executable, "-m", "daemon.cli", "--config", str(config), *argv,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE, cwd=REPO)
    out, err = await asyncio.wait_for(process.communicate(), 120)
    return process.returncode, out.decode(), err.decode()


@pytest.mark.asyncio(loop_scope="module")
async def test_tune_reads_the_live_bottom_camera(live_config):
    code, out, err = await helideck(live_config, "tune", "--drone", "127.0.0.1", "--seconds", "2.5", "--json")
    assert code == 0, err
    report = json.loads(out)
    print(f"live tuning: {report['pictures']} pictures, availability {report['availability']}")
    assert report["pictures"] >= 3
    assert report["availability"]["sim"]["detected"] >= 1, "the simulator's own profile must find the pad it renders"


@pytest.mark.asyncio(loop_scope="module")
async def test_calibrate_from_the_live_stream_without_a_board_says_so(live_config):
    code, _, err = await helideck(live_config, "calibrate", "--drone", "127.0.0.1", "--seconds", "1.5", "--dry-run")
    assert code == 2
    assert "helideck: error:" in err and "chessboard was not found" in err and "Traceback" not in err
