"""``helideck run`` and ``helideck replay`` as a user runs them: real processes, real signals."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.timeout(180)

HELIDECK = [sys.executable, "-m", "daemon.cli"]


def helideck(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([*HELIDECK, *args], cwd=REPO, capture_output=True, text=True, timeout=timeout)


def test_bad_arguments_are_one_line_errors() -> None:
    for args, message in [
        (("run", "--drone", "192.168.1.1", "--scenario", "wind"), "--scenario and --seed apply to the simulator"),
        (("run", "--port", "70000"), "command line: key 'web.port'"),
        (("replay", "/nonexistent/flight.mcap"), "does not exist"),
    ]:
        result = helideck(*args)
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith("helideck: error: ") and message in result.stderr, result.stderr
        assert "Traceback" not in result.stderr


@pytest.mark.realtime
def test_sigterm_while_flying_lands_first_and_closes_the_recording(tmp_path) -> None:
    scenario = tmp_path / "hover.toml"
    scenario.write_text('name = "cli-hover"\n[start]\nposition = [0.0, 0.0, 1.2]\nflying = true\n')
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    process = subprocess.Popen(
        [*HELIDECK, "run", "--sim", "--scenario", str(scenario), "--headless", "--port", "0", "--no-gamepad"],
        cwd=tmp_path, env={**env, "PYTHONPATH": str(REPO)}, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = process.stdout.readline()
            lines.append(line)
            if "recording to" in line or not line:
                break
        assert any("recording to" in line for line in lines), lines
        time.sleep(4.0)  # flying over the pad
        process.send_signal(signal.SIGTERM)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    text = "".join(lines) + out
    assert process.returncode == 0, err
    assert "drone landed" in text, text
    recordings = list((tmp_path / "recordings").glob("flight-*.mcap"))
    assert len(recordings) == 1 and "recording closed" in text
    summary = helideck("replay", str(recordings[0]), "--json", timeout=120)
    assert summary.returncode == 0, summary.stderr
    result = json.loads(summary.stdout)
    assert result["frames"] > 10 and result["messages"]["/navdata"] > 10 and result["has_truth"]


def test_headless_serves_the_api_and_websockets_without_the_page(tmp_path) -> None:
    """``--headless`` drops the console page only: REST and the telemetry WebSocket answer, ``/`` is a JSON 404."""
    import httpx
    from websockets.sync.client import connect

    from tests.daemon.harness import stopped_by_ctrl_c

    argv = [*HELIDECK, "run", "--sim", "--headless", "--port", "0", "--no-gamepad", "--no-record"]
    with stopped_by_ctrl_c(argv, tmp_path, {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}) as process:
        lines, base = [], None
        deadline = time.monotonic() + 90
        while base is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line)
            if match := re.search(r"API on (http://127\.0\.0\.1:\d+)/api/ \(headless", line):
                base = match.group(1)
        assert base, lines
        with httpx.Client(base_url=base, timeout=10) as client:
            assert client.get("/api/state").json()["link"]["simulated"] is True
            page = client.get("/")
            assert page.status_code == 404 and "headless" in page.json()["detail"]
            assert client.get("/static/js/main.js").status_code == 404
        with connect(base.replace("http", "ws") + "/api/telemetry", open_timeout=10) as ws:
            assert "mode" in json.loads(ws.recv(timeout=10))
