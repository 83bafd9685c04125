"""The preflight go/no-go: its judgement of each check, and the real command against the simulator with injected faults.

The judgement (:func:`daemon.preflight.checks.evaluate`) is pure: a healthy
set of evidence passes, and spoiling one piece of it fails exactly that
check. The command runs as a user runs it — ``helideck preflight --sim
--json``, simulator child process, real sockets — once on the default
simulator (go, exit 0) and once per fault: low battery, no pad below the
camera, the front camera selected, a lossy link (each a no-go naming it).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from daemon.preflight.checks import CHECK_NAMES, Evidence, evaluate
from tests.conftest import REPO

HELIDECK = [sys.executable, "-m", "daemon.cli"]
RUN_TIMEOUT_S = 150  # simulator start, vision worker spawn and one window on a loaded 2-core machine


def healthy(settings, **changes) -> Evidence:
    """What a fit drone on the live link gives: 15 Hz navdata without gaps, 30 fps, the pad found in every frame."""
    window = settings.preflight.window_s
    drone = settings.driver.drone_config
    evidence = Evidence(
        simulated=False,
        navdata=[(i / 15.0, 100.0 + i) for i in range(int(15 * window))],
        frames=[(i / 30.0, float(i)) for i in range(int(30 * window))],
        fixes=[(i / 10.0, 1.0) for i in range(int(10 * window))],
        battery_percent=90.0,
        altitude_m=1.0,
        at_round_trips_s=[0.12, 0.14, 0.13],
        drone_config={
            "control:altitude_max": str(drone.altitude_max_mm),
            "control:euler_angle_max": f"{drone.euler_angle_max:.6f}",
            "video:video_channel": "1",
        },
        worker_alive=True,
        gamepad_wanted=True,
        gamepad_name="Wireless Controller",
        recording_wanted=True,
        free_bytes=50 * 10**9,
    )
    return dataclasses.replace(evidence, **changes)


@pytest.fixture
def calibrated(settings):
    """The settings with a calibrated bottom-camera profile selected, as a real flight needs."""
    data = settings.model_dump()
    data["cameras"]["ardrone2-bottom"].update(fx=561.2, fy=560.4, cx=318.7, cy=183.9, distortion=[-0.52, 0.31, 0.001, -0.002, -0.1])
    data["vision"]["camera"] = "ardrone2-bottom"
    return type(settings).model_validate(data)


def failed(report) -> list[str]:
    return [c.name for c in report.checks if not c.ok]


def test_a_fit_drone_is_a_go_with_every_check_named(calibrated):
    report = evaluate(healthy(calibrated), calibrated)
    assert report.go, report
    assert [c.name for c in report.checks] == list(CHECK_NAMES)
    assert set(report.model_dump()) == {"go", "checks"}
    assert all(set(c) == {"name", "ok", "value", "limit", "advice"} for c in report.model_dump()["checks"])


@pytest.mark.parametrize(("change", "name"), [
    ({"navdata": [(i / 8.0, float(i)) for i in range(24)]}, "navdata_rate"),
    ({"navdata": [(i / 15.0, float(2 * i)) for i in range(45)]}, "navdata_loss"),
    ({"at_round_trips_s": [0.12, 0.9, 0.13]}, "at_round_trip"),
    ({"at_round_trips_s": [0.12], "at_error": "timed out after 2.0 s waiting for command-ack"}, "at_round_trip"),
    ({"battery_percent": 35.0}, "battery"),
    ({"battery_percent": None}, "battery"),
    ({"frames": [(i / 10.0, float(i)) for i in range(30)]}, "camera_fps"),
    ({"fixes": [(i / 10.0, float(i % 4 == 0)) for i in range(30)]}, "pad_detected"),
    ({"fixes": [(0.0, 1.0)]}, "pad_detected"),
    ({"gamepad_name": None}, "gamepad"),
    ({"free_bytes": 200 * 10**6}, "recording_space"),
    ({"free_bytes": None}, "recording_space"),
])
def test_one_spoilt_measurement_fails_exactly_its_check(calibrated, change, name):
    report = evaluate(healthy(calibrated, **change), calibrated)
    assert not report.go and failed(report) == [name], report
    check = next(c for c in report.checks if c.name == name)
    assert check.advice, "a failed check says what to do"


def test_no_navdata_at_all_fails_rate_and_loss(calibrated):
    assert failed(evaluate(healthy(calibrated, navdata=[]), calibrated)) == ["navdata_rate", "navdata_loss"]


def test_the_drones_configuration_is_checked_key_by_key(calibrated):
    drone = calibrated.driver.drone_config
    # A drone that kept its factory settings (3 m ceiling, front camera) and a tilt other than the configured one.
    other_tilt = drone.euler_angle_max + math.radians(5.0)
    factory = {"control:altitude_max": "3000", "control:euler_angle_max": f"{other_tilt:.6f}", "video:video_channel": "0"}
    assert failed(evaluate(healthy(calibrated, drone_config=factory), calibrated)) == ["altitude_max", "euler_angle_max", "video_channel"]
    unread = evaluate(healthy(calibrated, drone_config=None, config_error="no configuration from 192.168.1.1:5559 within 3.0 s"), calibrated)
    assert failed(unread) == ["altitude_max", "euler_angle_max", "video_channel"]
    assert all("5559" in c.value for c in unread.checks if not c.ok)
    close = {"control:altitude_max": str(drone.altitude_max_mm), "control:euler_angle_max": f"{drone.euler_angle_max:.6f}", "video:video_channel": "1"}
    assert evaluate(healthy(calibrated, drone_config=close), calibrated).go


def test_a_real_drone_needs_a_calibrated_camera_profile_the_simulator_does_not(settings, calibrated):
    assert failed(evaluate(healthy(settings), settings)) == ["camera_calibration"]  # [vision] camera = "sim"
    data = settings.model_dump()
    data["vision"]["camera"] = "ardrone2-bottom"  # shipped with the simulator's pinhole values and no distortion
    shipped = type(settings).model_validate(data)
    assert failed(evaluate(healthy(shipped), shipped)) == ["camera_calibration"]
    assert evaluate(healthy(settings, simulated=True), settings).go


def test_gamepad_and_recording_may_be_declined_and_the_simulator_needs_no_gamepad(calibrated):
    assert evaluate(healthy(calibrated, gamepad_wanted=False, gamepad_name=None), calibrated).go
    assert evaluate(healthy(calibrated, recording_wanted=False, free_bytes=None), calibrated).go
    assert evaluate(healthy(calibrated, simulated=True, gamepad_name=None), calibrated).go


def test_standing_on_the_deck_the_pad_is_not_judged_but_vision_must_run(calibrated):
    """A bottom camera a few centimetres above the deck cannot see a 0.78 m pad: the check says so rather than fail it."""
    standing = healthy(calibrated, altitude_m=0.0, fixes=[(i / 10.0, 0.0) for i in range(30)])
    report = evaluate(standing, calibrated)
    pad = next(c for c in report.checks if c.name == "pad_detected")
    assert report.go and "standing" in pad.value and "hold the drone" in pad.advice
    assert failed(evaluate(dataclasses.replace(standing, worker_alive=False), calibrated)) == ["pad_detected"]
    assert failed(evaluate(dataclasses.replace(standing, fixes=[]), calibrated)) == ["pad_detected"]


# ---------------------------------------------------------------------- the command against the simulator


def preflight(tmp_path: Path, *args: str, config: Path = REPO / "config.toml") -> tuple[int, dict, str]:
    result = subprocess.run(
        [*HELIDECK, "--config", str(config), "preflight", "--sim", "--json", *args],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(REPO), "SDL_VIDEODRIVER": "dummy"}, capture_output=True, text=True, timeout=RUN_TIMEOUT_S,
    )
    assert "Traceback" not in result.stderr, result.stderr
    return result.returncode, json.loads(result.stdout), result.stderr


def scenario(tmp_path: Path, name: str, body: str) -> str:
    path = tmp_path / f"{name}.toml"
    path.write_text(f'name = "{name}"\n{body}')
    return str(path)


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S + 30)
def test_default_simulator_is_a_go(tmp_path):
    code, report, stderr = preflight(tmp_path)
    assert code == 0 and report["go"] is True, (report, stderr)
    assert [c["name"] for c in report["checks"]] == list(CHECK_NAMES)


@pytest.mark.slow
@pytest.mark.timeout(4 * RUN_TIMEOUT_S + 60)
def test_each_injected_fault_is_a_no_go_naming_its_check(tmp_path):
    front = tmp_path / "front-camera.toml"
    text = (REPO / "config.toml").read_text()
    front.write_text(re.sub(r"(?m)^(\[driver\][^\[]*?)^video_channel = 1\b", r"\1video_channel = 0", text, count=1))
    faults = [
        ("battery", [ "--scenario", scenario(tmp_path, "low-battery", "[start]\nbattery_percent = 30.0\n")], REPO / "config.toml"),
        # Hovering 1.5 m over the deck 3.6 m from the pad: the camera sees deck, not pad.
        ("pad_detected", ["--scenario", scenario(tmp_path, "off-pad", "[start]\nposition = [3.0, 2.0, 1.5]\nflying = true\n")], REPO / "config.toml"),
        ("video_channel", [], front),
        ("navdata_loss", ["--scenario", scenario(tmp_path, "lossy", "[link]\nnavdata_loss = 0.3\nat_loss = 0.3\n")], REPO / "config.toml"),
    ]
    for name, args, config in faults:
        code, report, stderr = preflight(tmp_path, *args, config=config)
        failures = [c["name"] for c in report["checks"] if not c["ok"]]
        assert code == 1 and report["go"] is False and name in failures, (name, report, stderr)
        print(name, "→ failed:", failures)


# ---------------------------------------------------------------------- the daemon's endpoint


@pytest.mark.slow
@pytest.mark.timeout(RUN_TIMEOUT_S)
async def test_api_preflight_and_a_take_off_on_a_no_go(settings, tmp_path):
    """GET /api/preflight runs the checks on the live link; a take-off on a no-go is flown and says what failed."""
    from daemon.runtime import FlightDaemon
    from daemon.sim_process import SimulatorProcess
    from tests.daemon.harness import wait_until
    from daemon.components.link import LinkTarget
    from web.app import create_app

    low = scenario(tmp_path, "low-battery", "[start]\nbattery_percent = 30.0\n")
    async with SimulatorProcess(None, scenario=low) as sim:
        target = LinkTarget("127.0.0.1", sim.ports, simulated=True, truth_port=sim.truth_port)
        async with FlightDaemon(settings, target, record=False, gamepad=False) as daemon:
            app = create_app(daemon, settings.web, token=None, pad=settings.pad)
            async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://127.0.0.1", timeout=30) as client:
                # The daemon runs one preflight by itself once vision is up; the state carries its verdict.
                await wait_until(lambda: daemon.snapshot().preflight is not None, 60, "the daemon's own first preflight")
                answer = await client.get("/api/preflight")
                assert answer.status_code == 200, answer.text
                report = answer.json()
                assert set(report) == {"go", "checks"} and report["go"] is False
                assert [c["name"] for c in report["checks"] if not c["ok"]] == ["battery"], report
                state = (await client.get("/api/state")).json()
                assert state["preflight"]["go"] is False and state["preflight"]["failed"] == ["battery"]
                took_off = await client.post("/api/takeoff")
                assert took_off.status_code == 200, took_off.text
                assert took_off.json()["preflight"]["failed"] == ["battery"]
                await wait_until(lambda: daemon.snapshot().flying, 20, "the take-off on a no-go")
                assert any(tr.source == "PREFLIGHT_NO_GO" and "battery" in tr.reason for tr in daemon.transition_log())
