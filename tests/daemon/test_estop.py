"""Emergency stop with the vision worker saturated: the REF bit goes on the wire straight from the request.

An out-of-process tap between the daemon and the simulator
(``daemon/bench/at_probe.py``) timestamps, in the kernel, the datagram that
carries the emergency bit. "Straight away" is stated as an order of events
that no machine load can change: for the daemon API and the REST call the
bit is on the wire before the call returns, so it never waited for a control
tick, the vision worker, the recorder or a queue. The gamepad button is
polled, so its bit may wait one poll period, plus whatever the event loop
itself was stalled (measured beside it). The latency in milliseconds, p99
and all, is a benchmark: ``helideck bench estop``.
"""

from __future__ import annotations

import asyncio
import time

import httpx
import pytest

from daemon.bench.at_probe import AtProbe
from daemon.vision_factory import pipeline_factory
from drivers.ardrone2.navdata import DroneState
from tests.daemon.harness import flight, wait_until
from tests.daemon.test_external import console
from tests.metronome import Metronome

pytestmark = [pytest.mark.timeout(240), pytest.mark.realtime]

SAMPLES = 8
CLOCKS_S = 0.002  # the probe converts kernel (wall-clock) timestamps to the monotonic clock: allow 2 ms for that
ON_DECK = """
name = "estop"
[start]
position = [0.0, 0.0, 0.0]
flying = false
"""


async def _stop_and_time(daemon, probe: AtProbe, trigger) -> tuple[float, float, float]:  # noqa: ANN001
    """Reset a previous emergency, then ``await trigger()``: (requested, returned, bit on the wire), monotonic s."""
    drone = daemon.drone
    if drone.latest is not None and DroneState.EMERGENCY in drone.latest.state:
        await asyncio.sleep(0.1)  # REF bit 8 toggles on a rising edge: let bit-clear REFs go out first
        await drone.reset_emergency()
        await drone.wait_for(lambda n: DroneState.EMERGENCY not in n.state, 10.0)
    await asyncio.sleep(0.15)  # let the reset's datagrams drain past the tap
    probe.emergency_times()
    requested = time.monotonic()
    await trigger()
    returned = time.monotonic()
    arrived = await asyncio.to_thread(probe.first_emergency_after, requested, 10.0)
    assert arrived is not None, "the emergency bit never reached the wire"
    await drone.wait_for(lambda n: DroneState.EMERGENCY in n.state, 10.0)
    return requested, returned, arrived


async def test_emergency_reaches_the_wire_straight_from_the_request_while_vision_is_saturated(settings, tmp_path) -> None:
    probes: list[AtProbe] = []

    def through_probe(ports):  # noqa: ANN001, ANN202
        probes.append(AtProbe(("127.0.0.1", ports.at)))
        return ports.model_copy(update={"at": probes[0].port})

    # The thesis pipeline (~0.3 s of colour denoising per frame) never keeps up: the worker is always busy.
    factory = pipeline_factory(settings, "thesis")
    try:
        async with flight(settings, ON_DECK, tmp_path, ports_override=through_probe, factory=factory, pipeline_name="thesis", gamepad=True) as (daemon, sim, truth), \
                console(daemon, settings) as port, Metronome(0.005) as beat:
            probe = probes[0]
            await daemon.worker.wait_ready()
            await wait_until(lambda: daemon.worker.frames_submitted >= 10, 60, "frames for the vision worker")

            for _ in range(SAMPLES):
                _, returned, arrived = await _stop_and_time(daemon, probe, daemon.emergency)
                assert arrived <= returned + CLOCKS_S, f"API: the bit went out {1000 * (arrived - returned):.1f} ms after the call returned"

            async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}", timeout=10) as client:
                async def rest() -> None:
                    response = await client.post("/api/emergency")
                    assert response.status_code == 200, response.text

                for _ in range(SAMPLES):
                    _, returned, arrived = await _stop_and_time(daemon, probe, rest)
                    assert arrived <= returned + CLOCKS_S, f"REST: the bit went out {1000 * (arrived - returned):.1f} ms after the answer"

            from daemon.bench.virtual_pad import SDL, VirtualPad

            if SDL is not None:
                pad = VirtualPad()
                try:
                    await wait_until(lambda: daemon.gamepad.connected, 10, "the virtual pad")
                    poll_s = 1.0 / settings.gamepad.poll_hz

                    async def press() -> None:
                        pad.press(settings.gamepad.buttons.emergency)

                    for _ in range(SAMPLES):
                        requested, _, arrived = await _stop_and_time(daemon, probe, press)
                        await asyncio.sleep(2 * beat.period_s)  # the beat that ends the gap around `arrived` is recorded
                        # One poll period, the loop's own stall meanwhile, 10 ms for SDL's event and the send.
                        bound = poll_s + beat.stall_between(requested, arrived) + 0.010
                        assert arrived - requested <= bound, f"gamepad: {1000 * (arrived - requested):.1f} ms, bound {1000 * bound:.1f} ms"
                finally:
                    pad.unplug()

            worker = daemon.worker
            assert worker.frames_skipped > worker.frames_submitted // 2, "the worker was not saturated; the test would prove nothing"
    finally:
        for probe in probes:
            probe.close()
