"""The container image serves what it promises: the Dockerfile's CMD brings up the console and the API behind a token.

Two tests. The first reads the CMD out of the Dockerfile as written and runs
that very command line with the installed ``helideck`` in a directory laid
out like the image's WORKDIR (``config.toml`` beside it), so whatever the
Dockerfile says is what is tested, without a container engine. The only
change is the port number: ``--port 8000`` becomes ``--port 0`` (any free
port, printed by the daemon), because this machine is shared and 8000 may
be taken by someone else's ``helideck run``; the host (0.0.0.0, so a token
is required) and every other argument stay as written. The second builds and
runs the image itself where a container engine answers, and is skipped with
that reason elsewhere.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.conftest import REPO
from tests.daemon.harness import stopped_by_ctrl_c

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

DOCKERFILE = REPO / "Dockerfile"
START_TIMEOUT_S = 90.0  # simulator + vision worker spawn + OpenCV import, on a loaded 2-core machine
TOKEN_LINE = re.compile(r"API token (\S+)")
LISTEN_LINE = re.compile(r"console on http://(\S+?):(\d+)/")


def dockerfile_cmd(text: str) -> list[str]:
    """The exec-form CMD (a JSON array), the last one as Docker uses."""
    commands = [line.split(None, 1)[1] for line in text.splitlines() if line.strip().upper().startswith("CMD ")]
    assert commands, "the Dockerfile has no CMD"
    argv = json.loads(commands[-1])
    assert isinstance(argv, list) and all(isinstance(a, str) for a in argv), f"CMD is not the exec form: {commands[-1]}"
    return argv


def check_console_and_token(base_url: str, token: str) -> None:
    """The page loads without a token; every /api call needs it."""
    with httpx.Client(base_url=base_url, timeout=10) as client:
        page = client.get("/")
        assert page.status_code == 200 and "<html" in page.text.lower(), page.text[:200]
        scripts = re.findall(r'src="(/static/[^"]+)"', page.text)
        assert scripts, "the page loads no script"
        for script in scripts:
            assert client.get(script).status_code == 200, script
        assert client.get("/api/state").status_code == 401
        assert client.get("/api/state", headers={"Authorization": "Bearer wrong-token-0123456789"}).status_code == 401
        state = client.get("/api/state", headers={"Authorization": f"Bearer {token}"})
        assert state.status_code == 200, state.text
        assert state.json()["link"]["simulated"] is True


def _read_until_token(stream, deadline: float) -> tuple[int, str, list[str]]:
    lines: list[str] = []
    port = token = None
    while time.monotonic() < deadline and (port is None or token is None):
        line = stream.readline()
        if not line:
            break
        lines.append(line)
        if match := LISTEN_LINE.search(line):
            port = int(match.group(2))
        if match := TOKEN_LINE.search(line):
            token = match.group(1)
    assert port is not None and token is not None, f"no console address and token in the output: {lines}"
    return port, token, lines


def test_dockerfile_cmd_serves_console_and_api_behind_its_token(tmp_path: Path) -> None:
    argv = dockerfile_cmd(DOCKERFILE.read_text())
    assert argv[0] == "helideck", argv
    assert argv[argv.index("--host") + 1] == "0.0.0.0", "the image must listen on every interface"
    installed = shutil.which("helideck", path=str(Path(sys.executable).parent))
    assert installed, "helideck is not installed beside this interpreter (make .venv/.installed-stamp)"
    argv[0] = installed
    argv[argv.index("--port") + 1] = "0"  # the one change: any free port (see the module docstring)
    shutil.copy(REPO / "config.toml", tmp_path / "config.toml")  # the image's WORKDIR holds config.toml
    env = {k: v for k, v in os.environ.items() if k != "HELIDECK_CONFIG"} | {"PYTHONUNBUFFERED": "1"}
    with stopped_by_ctrl_c(argv, tmp_path, env) as process:
        port, token, _ = _read_until_token(process.stdout, time.monotonic() + START_TIMEOUT_S)
        check_console_and_token(f"http://127.0.0.1:{port}", token)


def _engine_answers() -> str | None:
    """None when a container engine answers, else why not."""
    docker = shutil.which("docker")
    if docker is None:
        return "no docker client on this machine"
    try:
        info = subprocess.run([docker, "info", "--format", "{{.ServerVersion}}"], capture_output=True, text=True, timeout=20)
    except subprocess.TimeoutExpired:
        return "docker info did not answer within 20 s"
    if info.returncode != 0 or not info.stdout.strip():
        said = (info.stderr or info.stdout).strip().splitlines()
        return f"no container engine answers the docker client ({said[-1] if said else 'no output'})"
    return None


@pytest.mark.timeout(2400)
def test_image_builds_and_serves_console_and_api_behind_its_token() -> None:
    reason = _engine_answers()
    if reason is not None:
        pytest.skip(reason)
    tag = f"helideck-test:{os.getpid()}"
    subprocess.run(["docker", "build", "-t", tag, str(REPO)], check=True, timeout=1800)
    container = subprocess.run(["docker", "run", "-d", "-p", "127.0.0.1::8000", tag], check=True, capture_output=True, text=True).stdout.strip()
    try:
        mapped = subprocess.run(["docker", "port", container, "8000/tcp"], check=True, capture_output=True, text=True).stdout.split()[0]
        host_port = int(mapped.rsplit(":", 1)[1])
        logs = subprocess.Popen(["docker", "logs", "-f", container], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            _, token, _ = _read_until_token(logs.stdout, time.monotonic() + START_TIMEOUT_S)
        finally:
            logs.kill()
            logs.communicate()
        check_console_and_token(f"http://127.0.0.1:{host_port}", token)
    finally:
        subprocess.run(["docker", "rm", "-f", container], capture_output=True)
        subprocess.run(["docker", "rmi", "-f", tag], capture_output=True)
