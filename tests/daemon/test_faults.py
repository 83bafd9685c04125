"""Safety under injected faults, through the real simulator or the real worker process.

Every rule is observed where it matters: in the simulator's ground truth
(what the drone actually did) and in the transitions the daemon logged
(why). Links are cut by the test (``LinkCutter``) once it has seen the
flight where the fault must find it, so a loaded machine that starts the
daemon late cannot move the fault out of the flight it is meant to hit.
Timing is judged against the event loop's own stalls, measured beside it.
"""

from __future__ import annotations

import asyncio

import pytest

from daemon.interface import CommandRejected, LandingRequest, SetPoint, VisionProfileUpdate
from tests.daemon.harness import LinkCutter, control_lateness_allowed, flight, on_pad, transitions, wait_until
from tests.metronome import Metronome

pytestmark = [pytest.mark.timeout(180), pytest.mark.realtime]

HOVER_1_5 = """
name = "{name}"
[start]
position = [0.0, 0.0, 1.5]
flying = true
battery_percent = {battery}
"""


def sim_time(truth) -> float:  # noqa: ANN001
    return truth.latest["time_s"] if truth.latest else 0.0


def first(daemon, kind: str, prefix: str):  # noqa: ANN001, ANN201
    return next((tr for tr in transitions(daemon, kind) if tr.target.startswith(prefix)), None)


async def test_navdata_loss_hovers_after_half_a_second_and_lands_after_three(settings, tmp_path) -> None:
    cutter = LinkCutter()
    safety = settings.safety
    async with flight(settings, HOVER_1_5.format(name="navdata-loss", battery=100), tmp_path, cutter=cutter) as (daemon, sim, truth), Metronome(0.005) as beat:
        # Every stream running (vision fixes need navdata, video and the worker), the drone hovering.
        await wait_until(lambda: (f := daemon.snapshot().fused) is not None and f.source.endswith("vision"), 30, "vision fixes")
        await wait_until(lambda: truth.latest and truth.latest["ctrl_state"] in ("FLYING", "HOVERING"), 30, "the hovering drone")
        assert first(daemon, "safety", "hover: navdata") is None
        cutter.cut_navdata()
        await wait_until(lambda: first(daemon, "safety", "hover: navdata") is not None, 10, "the hover rule")
        hover = first(daemon, "safety", "hover: navdata")
        await asyncio.sleep(0.2)
        assert daemon.control.last_move == ("hover",), "the PCMD stream must carry hover while navdata is lost"
        await wait_until(lambda: first(daemon, "safety", "land: navdata") is not None, 10, "the land rule")
        land = first(daemon, "safety", "land: navdata")
        gap = land.t - hover.t
        # Each rule fires on the first control tick past its threshold of silence: as late as a tick may come.
        margin = control_lateness_allowed(settings, beat)
        expected = safety.navdata_land_s - safety.navdata_hover_s
        print(f"navdata loss: hover → land after {gap:.2f} s (expected {expected:.2f} ± {margin:.2f})")
        assert abs(gap - expected) <= margin, f"hover at {safety.navdata_hover_s} s and land at {safety.navdata_land_s} s of silence, {gap:.2f} s apart"
        # The land command reached the drone although its navdata was silent (it stays cut).
        await wait_until(lambda: truth.latest["ctrl_state"] in ("LANDING", "LANDED"), 5, "the drone landing")


async def test_low_battery_lands_and_refuses_take_off(settings, tmp_path) -> None:
    # 10.4 % reads as 10 %; the simulator drains ~0.13 %/s, so it reads 9 % a few seconds in.
    async with flight(settings, HOVER_1_5.format(name="low-battery", battery=10.4), tmp_path) as (daemon, sim, truth):
        await wait_until(lambda: first(daemon, "safety", "land: battery") is not None, 30, "the low-battery rule")
        await wait_until(lambda: truth.latest["ctrl_state"] in ("LANDING", "LANDED"), 5, "the drone landing")
        await wait_until(lambda: truth.latest["ctrl_state"] == "LANDED", 10, "touchdown")
        with pytest.raises(CommandRejected, match="battery"):
            await daemon.takeoff()


async def test_video_dropout_mid_descent_goes_around_never_lands_blind(settings, tmp_path) -> None:
    scenario = """
name = "dropout-mid-descent"
[start]
position = [0.0, 0.0, 2.0]
flying = true
"""
    cutter = LinkCutter()
    async with flight(settings, scenario, tmp_path, cutter=cutter) as (daemon, sim, truth):
        await wait_until(lambda: daemon.snapshot().fused is not None and daemon.snapshot().fused.source.endswith("vision"), 30, "vision fixes")
        await daemon.start_landing(LandingRequest(planner="autonomous"))
        # Mid-descent: below 1.6 m and well above the final commit (0.35 m), ~3 s of descent at 0.35 m/s.
        await wait_until(lambda: daemon.core.phase == "DESCEND" and truth.latest["height_above_surface"] < 1.6, 60, "the descent")
        cutter.cut_video()
        dropout_s = sim_time(truth)
        height_at_dropout = truth.latest["height_above_surface"]
        dropout_t = daemon.now()
        print(f"video cut in DESCEND at {height_at_dropout:.2f} m")
        await wait_until(lambda: sim_time(truth) >= dropout_s + 7.0, 30, "7 s without video")
        during = truth.between(dropout_s, dropout_s + 7.0)
        assert during, "no truth during the dropout"
        lowest = min(line["height_above_surface"] for line in during)
        assert all(line["ctrl_state"] not in ("LANDING", "LANDED") for line in during), "landed without seeing the pad"
        assert lowest > settings.landing.touchdown_height, f"descended to {lowest:.2f} m without vision"
        # A pad out of view is ridden out on the EKF's prediction while its std allows (there is no fixed
        # lost-timeout): the descent may go on a little, but never into a committed touchdown, and as the
        # std grows past what the height tolerates the planner goes around.
        after = [tr for tr in transitions(daemon, "planner") if tr.t >= dropout_t]
        assert not any(tr.reason.startswith("commit") for tr in after), "committed to a touchdown without seeing the pad"
        reactions = [tr for tr in after if tr.target in ("GO_AROUND", "FALLBACK", "ABORT")]
        assert reactions, "the planner did not react to losing the pad"
        # The reason names the loss: the landing goes around when the estimate's std grows past what the height tolerates.
        assert any(words in reactions[0].reason for words in ("lost", "uncertain", "out of view", "std", "no pad estimate")), reactions[0].reason
        print(f"reacted {reactions[0].t - dropout_t:.2f} s after the cut ({reactions[0].reason}), lowest {lowest:.2f} m")


async def test_vision_worker_kill_restarts_while_dead_reckoning_holds(settings, tmp_path) -> None:
    async with flight(settings, HOVER_1_5.format(name="worker-kill", battery=100), tmp_path) as (daemon, sim, truth), Metronome(0.005) as beat:
        await wait_until(lambda: daemon.snapshot().fused is not None and daemon.snapshot().fused.source.endswith("vision"), 30, "vision fixes")
        await daemon.set_setpoint(SetPoint(x=0.0, y=0.0, z=1.5))
        await asyncio.sleep(1.0)
        old_pid = daemon.worker.pid
        daemon.control_gap_max_s = 0.0
        daemon.worker.kill()
        sources: list[str | None] = []

        def restarted_and_seeing() -> bool:
            snap = daemon.snapshot()
            sources.append(snap.fused.source if snap.fused else None)
            return daemon.worker.restarts >= 1 and daemon.worker.alive and sources[-1] == "ekf:vision" and "ekf:dead_reckoning" in sources

        # A deadline only: a respawned worker imports the vision stack again, slow on a loaded machine.
        await wait_until(restarted_and_seeing, 60, "dead reckoning, then vision fixes from a restarted worker")
        assert daemon.worker.restarts == 1 and daemon.worker.pid != old_pid
        died = [tr for tr in transitions(daemon, "safety") if tr.target == "VISION_DOWN"]
        assert died and "restarting" in died[0].reason
        back = next(tr for tr in transitions(daemon, "safety") if tr.target == "VISION_OK" and tr.t > died[0].t)
        # The respawn never blocks the loop: a blocking one would stand it still while the new worker starts up
        # (its imports take a second or more), so no beat of the 5 ms metronome could fall in between; and the
        # control loop paused no longer than the loop itself allowed it.
        assert beat.ticks_between(died[0].t, back.t) > 0, "the event loop stood still while the worker restarted"
        limit = control_lateness_allowed(settings, beat)
        print(f"worker down {back.t - died[0].t:.2f} s; longest control pause {daemon.control_gap_max_s * 1000:.0f} ms, loop stall {beat.stall_s * 1000:.0f} ms")
        assert daemon.control_gap_max_s <= limit, f"control loop paused {daemon.control_gap_max_s:.3f} s, the loop itself {beat.stall_s:.3f} s"
        assert all(on_pad(line, 0.3) for line in truth.lines[-100:]), "drifted off the pad during the outage"
        # Switching the pipeline is a deliberate restart of the same kind.
        with pytest.raises(CommandRejected, match="unknown colour profile"):
            await daemon.set_vision_config(VisionProfileUpdate(profile="no-such-profile"))
        pid = daemon.worker.pid
        config = await daemon.set_vision_config(VisionProfileUpdate(pipeline="thesis"))
        assert config.pipeline == "thesis" and "thesis" in config.pipelines
        await wait_until(lambda: daemon.worker.alive and daemon.worker.pid != pid, 30, "the thesis pipeline's worker")
        await wait_until(lambda: daemon.worker.last_latency_s is not None and daemon.snapshot().vision_worker.pipeline.startswith("thesis"), 30, "results from the thesis worker")
