"""``helideck sim`` as a user runs it: a process, free ports, one ready line, clean errors."""

from __future__ import annotations

import pytest

import json
import subprocess
import sys
import time

from tests.conftest import REPO
from tests.sim.foreign import REF_TAKEOFF, ForeignClient

pytestmark = pytest.mark.realtime

HELIDECK = [sys.executable, "-m", "daemon.cli"]


def test_sim_command_serves_fast_mode_until_its_duration(tmp_path):
    process = subprocess.Popen(
        [*HELIDECK, "sim", "--fast", "--seed", "3", "--ports", "0,0,0,0,0", "--duration", "1.0"],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        ready = json.loads(process.stdout.readline())
        assert ready["sim"] == "ready" and ready["mode"] == "fast" and ready["seed"] == 3
        ports = ready["ports"]
        assert all(ports[name] > 0 for name in ("at", "navdata", "video", "control", "truth"))
        client = ForeignClient("127.0.0.1", ports["at"], ports["navdata"])
        client.handshake()
        client.send('CONFIG="general:navdata_demo","TRUE"')
        for _ in range(60):  # 29 datagrams of 35 ms reach 1.0 s; the rest may meet a closed port
            client.send(client.ref(REF_TAKEOFF), client.pcmd(hover=True))
            time.sleep(0.01)
            if process.poll() is not None:
                break
        assert process.wait(timeout=20) == 0
        assert client.drain().demo is not None
        client.close()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_bad_arguments_are_one_line_errors():
    for arguments, message in (
        (["--ports", "1,2"], "--ports needs 4 or 5"),
        (["--ports", "5556,x,5555,5559"], "navdata port 'x'"),
        (["--scenario", "no-such-scenario"], "cannot read scenario"),
    ):
        result = subprocess.run([*HELIDECK, "sim", *arguments], cwd=REPO, capture_output=True, text=True, timeout=60)
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith("helideck: error: ") and message in result.stderr
        assert "Traceback" not in result.stderr
