"""Emergency stop latency with the vision worker saturated: call → EMERGENCY REF bit on the AT socket.

Measured by an out-of-process tap between the daemon and the simulator
(``daemon/bench/at_probe.py``) for the daemon API, the REST call and the
gamepad button; the worker runs the thesis pipeline, which never keeps up.
"""

from __future__ import annotations

import json

import pytest

from daemon.bench.estop import measure

pytestmark = pytest.mark.timeout(240)


async def test_emergency_stop_p99_within_50_ms_while_vision_saturated(settings) -> None:
    result = await measure(settings, None, samples=15, pipeline="thesis", paths=["api", "rest", "gamepad"])
    print("emergency-stop latency:", json.dumps(result, indent=1))
    assert result["vision_worker"]["saturated"], "the worker was not saturated; the test would prove nothing"
    for path in ("api", "rest", "gamepad"):
        figures = result[path]
        if figures.get("skipped"):
            continue
        assert figures["missed"] == 0, f"{path}: emergency bits never reached the wire"
        assert figures["n"] == 15
        assert figures["p99_ms"] <= 50.0, f"{path}: p99 {figures['p99_ms']:.1f} ms exceeds 50 ms"
