"""What the console's Tuning tab needs from ``helideck run``: the raw camera picture and the file it was started with.

The real product end to end: ``helideck run --sim`` as a process (simulator
child on free ports, console on a free port), the tuning endpoints over
HTTP. Capture must return the drone's own bottom-camera picture (via
``FlightDaemon.latest_frame``), and "Save as profile" must write into the
configuration passed with ``--config`` (``app.state.config_path``).
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time

import cv2
import httpx
import numpy as np
import pytest

from daemon.settings import load_settings
from tests.conftest import REPO

pytestmark = [pytest.mark.realtime, pytest.mark.timeout(120)]


def _console_url(process: subprocess.Popen, timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    lines = []
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        match = re.search(r"console on (http://127\.0\.0\.1:\d+)/", line)
        if match:
            return match.group(1)
    process.kill()
    raise AssertionError(f"no console address in the output: {lines}; stderr: {process.communicate()[1][-2000:]}")


def test_capture_and_save_through_helideck_run(tmp_path) -> None:
    config = tmp_path / "flight.toml"
    shutil.copy(REPO / "config.toml", config)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}
    process = subprocess.Popen(
        [sys.executable, "-m", "daemon.cli", "--config", str(config), "run", "--sim", "--port", "0", "--no-record", "--no-gamepad"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        base = _console_url(process, 60)
        with httpx.Client(base_url=base, timeout=10) as client:
            deadline = time.monotonic() + 30
            while True:  # 409 until the video stream has delivered its first picture
                captured = client.post("/api/tune/capture")
                if captured.status_code == 200 or time.monotonic() > deadline:
                    break
                assert captured.status_code == 409, captured.text
                time.sleep(0.3)
            assert captured.status_code == 200, captured.text
            assert captured.json() == {"width": 640, "height": 360, "source": "camera"}
            png = client.get("/api/tune/frame.png")
            assert png.status_code == 200
            picture = cv2.imdecode(np.frombuffer(png.content, np.uint8), cv2.IMREAD_COLOR)
            assert picture.shape == (360, 640, 3) and float(picture.std()) > 5.0, "a rendered scene, not a blank frame"

            profiles = client.get("/api/tune/profiles").json()
            name, profile = next(iter(profiles["profiles"].items()))
            saved = client.post("/api/tune/save", json={"name": "captured_on_deck", "profile": profile})
            assert saved.status_code == 200, saved.text
            assert os.path.samefile(saved.json()["path"], config)
        assert "captured_on_deck" in load_settings(config).vision.hsv_profiles, "the profile must land in the --config file"
        assert "captured_on_deck" not in load_settings(REPO / "config.toml").vision.hsv_profiles
        process.send_signal(signal.SIGTERM)
        _, err = process.communicate(timeout=60)
        assert process.returncode == 0, err
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
