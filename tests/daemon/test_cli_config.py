"""Settings on the command line as a user types them: the installed ``helideck`` script, real processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from tests.conftest import REPO

pytestmark = pytest.mark.timeout(240)

HELIDECK = str(Path(sys.executable).with_name("helideck"))
ONE_KEY = "[control]\nrate_hz = 40\n"
MISSPELT = "[pad]\ndisk_radius = 0.4\n"


def _env() -> dict[str, str]:
    """The caller's environment without settings overrides, so only what a test sets applies."""
    env = {key: value for key, value in os.environ.items() if not key.startswith("HELIDECK_")}
    return {**env, "PYTHONUNBUFFERED": "1"}


def helideck(*args: str, cwd: Path, env: dict[str, str] | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([HELIDECK, *args], cwd=cwd, env=env or _env(), capture_output=True, text=True, timeout=timeout)


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def test_the_console_script_is_installed():
    assert os.access(HELIDECK, os.X_OK), f"{HELIDECK}: install the package (make .venv/.installed-stamp)"


@pytest.mark.parametrize("command", [("run", "--sim", "--headless"), ("config", "show"), ("sim",), ("pad", "--out", "x.svg"), ("bench", "vision")])
@pytest.mark.parametrize("position", ["before", "after"])
def test_a_misspelt_key_is_one_line_with_the_nearest_key_wherever_config_is_given(tmp_path, command, position):
    path = _write(tmp_path, "user.toml", MISSPELT)
    args = ("--config", str(path), *command) if position == "before" else (*command, "--config", str(path))
    result = helideck(*args, cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert result.stderr == f"helideck: error: {path}: key 'pad.disk_radius': unknown key; did you mean 'pad.disc_radius'?\n"


def test_config_given_twice_differently_is_refused(tmp_path):
    first, second = _write(tmp_path, "a.toml", ONE_KEY), _write(tmp_path, "b.toml", ONE_KEY)
    result = helideck("--config", str(first), "config", "show", "--config", str(second), cwd=tmp_path)
    assert result.returncode == 2 and "--config given twice" in result.stderr and "Traceback" not in result.stderr


def test_config_show_names_every_layer(tmp_path):
    path = _write(tmp_path, "user.toml", ONE_KEY + "x = { kp = 0.9 }\n")
    env = {**_env(), "HELIDECK_WEB__PORT": "0", "HELIDECK_VISION__PROFILE": "outdoor"}
    result = helideck("--set", "vision.profile=indoor", "config", "show", "--config", str(path), "--set", "control.stick_speed=0.25",
                      cwd=tmp_path, env=env)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == f"# layers, lowest first: default, {path}, HELIDECK_VISION__PROFILE, HELIDECK_WEB__PORT, command line, command line"
    assert f"control.rate_hz = 40.0  # {path}" in lines and f"control.x.kp = 0.9  # {path}" in lines
    assert "control.x.ki = 0.001  # default" in lines
    assert "web.port = 0  # HELIDECK_WEB__PORT" in lines
    assert 'vision.profile = "indoor"  # command line' in lines and "control.stick_speed = 0.25  # command line" in lines
    assert "cameras.ardrone2-bottom.fx = 374.67  # default" in lines


def test_config_show_json_and_its_text_are_a_settings_file(tmp_path):
    path = _write(tmp_path, "config.toml", ONE_KEY)  # found in the working directory
    shown = helideck("config", "show", "--json", cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    report = json.loads(shown.stdout)
    assert report["layers"] == ["default", str(path)]
    assert report["settings"]["control.rate_hz"] == {"value": 40.0, "source": str(path)}
    assert report["settings"]["control.setpoint_min"] == {"value": [-5.0, -5.0, 0.2], "source": "default"}
    # The text form is TOML: saved as a file, it loads to the same values (each now from that file).
    text = helideck("config", "show", cwd=tmp_path).stdout
    copy = _write(tmp_path, "copy.toml", text)
    again = json.loads(helideck("config", "show", "--json", "--config", str(copy), cwd=tmp_path).stdout)
    assert {key: entry["value"] for key, entry in again["settings"].items()} == {key: entry["value"] for key, entry in report["settings"].items()}
    assert {entry["source"] for entry in again["settings"].values()} == {str(copy)}


def test_config_defaults_prints_the_shipped_file(tmp_path):
    result = helideck("config", "defaults", cwd=tmp_path)
    assert result.returncode == 0 and result.stdout == (REPO / "config.toml").read_text(encoding="utf-8")


def _console_url(process: subprocess.Popen, deadline_s: float) -> tuple[str, list[str]]:
    """Read the daemon's start-up lines until it prints where its console listens."""
    lines: list[str] = []
    deadline = time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        lines.append(line)
        if "console on " in line:
            return line.split("console on ", 1)[1].strip(), lines
    raise AssertionError(f"no console line: {lines}")


@pytest.mark.slow
@pytest.mark.parametrize("position", ["before", "after"])
def test_a_one_key_file_runs_the_daemon_with_config_on_either_side(tmp_path, position):
    path = _write(tmp_path, "user.toml", ONE_KEY)
    flags = ["--sim", "--no-gamepad", "--no-record", "--port", "0"]
    args = ["--config", str(path), "run", *flags] if position == "before" else ["run", *flags, "--config", str(path)]
    process = subprocess.Popen([HELIDECK, *args], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # 120 s: the simulator child and the vision worker import OpenCV and PyAV on a loaded 2-core machine.
        url, _ = _console_url(process, 120)
        with urllib.request.urlopen(url + "api/state", timeout=30) as response:
            state = json.loads(response.read())
        assert response.status == 200 and "mode" in state
        process.send_signal(signal.SIGTERM)
        out, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
