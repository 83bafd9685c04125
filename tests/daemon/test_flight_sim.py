"""The daemon against the simulator, end to end: take off, hover over the pad, land; the recording replays."""

from __future__ import annotations

import asyncio
import json
import math
import time

import pytest
from mcap.reader import make_reader

from daemon import recorder as rec
from daemon.interface import LandingRequest, Mode, SetPoint
from daemon.replay import replay
from tests.daemon.harness import control_lateness_allowed, flight, on_pad, transitions, wait_until
from tests.metronome import Metronome

ON_DECK = """
name = "on-deck"
[start]
position = [0.0, 0.0, 0.0]
flying = false
"""

pytestmark = [pytest.mark.timeout(240), pytest.mark.realtime]


async def test_take_off_hover_over_pad_and_land(settings, tmp_path) -> None:
    recording = tmp_path / "flight.mcap"
    async with flight(settings, ON_DECK, tmp_path, record=True, recording_path=recording) as (daemon, sim, truth), Metronome(0.005) as beat:
        await wait_until(lambda: daemon.worker.alive, 60, "the vision worker")
        await daemon.takeoff()
        await wait_until(lambda: truth.latest and truth.latest["ctrl_state"] in ("FLYING", "HOVERING") and truth.latest["height_above_surface"] > 0.7, 30, "take-off")
        await wait_until(lambda: daemon.core.fused_estimate(daemon.now()) is not None, 20, "a fused estimate from vision")
        await daemon.set_setpoint(SetPoint(x=0.0, y=0.0, z=1.2, yaw_deg=0.0))
        assert daemon.core.mode is Mode.SETPOINT
        await asyncio.sleep(6.0)
        hover = truth.lines[-int(2.0 * 50) :]  # the last ~2 s at the simulator's truth rate
        for line in hover:
            assert on_pad(line, 0.25), f"drifted off the pad while holding the set-point: {line['body_position_l']}"
            assert abs(line["body_position_l"][2] - 1.2) < 0.3
        snap = daemon.snapshot()
        assert snap.fused is not None and snap.fused.std is not None and snap.fused.std[0] < 0.1
        print(f"control {snap.rates.control_hz:.1f} Hz, telemetry {snap.rates.telemetry_hz:.1f} Hz, vision {snap.rates.vision_fps:.1f} fps, longest control pause {daemon.control_gap_max_s * 1000:.0f} ms")
        assert snap.link.connected and snap.vision_worker.alive
        # No control pause beyond what the loop itself allowed (its stall measured beside it).
        assert daemon.control_gap_max_s <= control_lateness_allowed(settings, beat), f"the control loop stalled (loop: {beat.stall_s * 1000:.0f} ms)"
        # Telemetry to a consumer at the configured rate (the absolute rate is `helideck bench web`'s): as many
        # snapshots as a plain timer at snapshot_hz in the same loop ticks, less one at each window edge.
        async with Metronome(1.0 / settings.daemon.snapshot_hz) as pace:
            count, start = 0, time.perf_counter()
            async for _snapshot in daemon.telemetry():
                count += 1
                if time.perf_counter() - start >= 2.0:
                    break
            end = time.perf_counter()
        assert count >= pace.ticks_between(start, end) - 2, f"{count} snapshots in 2 s, a {settings.daemon.snapshot_hz:g} Hz timer ticked {pace.ticks_between(start, end)} times"
        jpegs = 0
        async for jpeg in daemon.video_jpeg():
            assert jpeg[:2] == b"\xff\xd8"
            jpegs += 1
            await asyncio.sleep(0.5)  # a slow reader gets the newest frame, not a backlog
            if jpegs == 2:
                break
        await daemon.start_landing(LandingRequest(planner="autonomous"))
        await wait_until(lambda: truth.latest["ctrl_state"] == "LANDED" or daemon.core.phase in ("LANDED", "FALLBACK", "ABORT"), 150, "the end of the landing")
        assert daemon.core.phase != "FALLBACK" or truth.latest["ctrl_state"] == "LANDED", "the landing gave up (FALLBACK)"
        await wait_until(lambda: truth.latest["ctrl_state"] == "LANDED", 10, "touchdown")
        await asyncio.sleep(0.5)
        final = truth.latest
        assert on_pad(final, settings.pad.disc_radius), f"landed off the pad at {final['body_position_l']}"
        touchdown_error = math.hypot(*final["body_position_l"][:2])
        print(f"touchdown error {touchdown_error * 100:.1f} cm")
        phases = [tr.target for tr in transitions(daemon, "planner")]
        assert "DESCEND" in phases and phases.index("DESCEND") < len(phases)
        for tr in transitions(daemon):
            assert tr.reason, f"transition without a reason: {tr}"
    # The recording: a valid MCAP with the Foxglove image channel and every kind of message.
    with open(recording, "rb") as stream:
        summary = make_reader(stream).get_summary()
    counts = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    for topic in (rec.CAMERA_TOPIC, rec.NAVDATA_TOPIC, rec.FUSED_TOPIC, rec.BASELINE_TOPIC, rec.VISION_TOPIC, rec.COMMAND_TOPIC, rec.TRANSITION_TOPIC, rec.TRUTH_TOPIC):
        assert counts.get(topic, 0) > 0, f"nothing recorded on {topic}"
    result = replay(recording, settings)
    json.dumps(result)
    assert result["frames"] > 20 and result["detections"] > 10
    assert result["vision_vs_truth"]["n"] > 10 and result["vision_vs_truth"]["median_m"] < 0.1
    assert result["fused_vs_recorded"]["n"] > 10
    assert result["fused_vs_truth"]["n"] > 10 and result["fused_vs_truth"]["median_m"] < 0.15
