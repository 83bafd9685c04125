"""Safety under injected faults, through the real simulator (scripted events) or the real worker process.

Every rule is observed where it matters: in the simulator's ground truth
(what the drone actually did) and in the transitions the daemon logged
(why). Scenario times are simulated seconds from the simulator's start.
"""

from __future__ import annotations

import asyncio

import pytest

from daemon.interface import CommandRejected, LandingRequest, SetPoint, VisionProfileUpdate
from tests.daemon.harness import flight, on_pad, transitions, wait_until

pytestmark = pytest.mark.timeout(180)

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
    scenario = HOVER_1_5.format(name="navdata-loss", battery=100) + """
[[events]]
kind = "navdata_loss"
start_s = 6.0
duration_s = 6.0
"""
    async with flight(settings, scenario, tmp_path) as (daemon, sim, truth):
        await wait_until(lambda: sim_time(truth) >= 5.0, 30, "simulated t = 5 s")
        assert first(daemon, "safety", "hover: navdata") is None
        await wait_until(lambda: first(daemon, "safety", "hover: navdata") is not None, 10, "the hover rule")
        hover = first(daemon, "safety", "hover: navdata")
        await asyncio.sleep(0.2)
        assert daemon.control.last_move == ("hover",), "the PCMD stream must carry hover while navdata is lost"
        await wait_until(lambda: first(daemon, "safety", "land: navdata") is not None, 10, "the land rule")
        land = first(daemon, "safety", "land: navdata")
        gap = land.t - hover.t
        print(f"navdata loss: hover → land after {gap:.2f} s")
        assert 2.3 <= gap <= 2.8, f"hover at 0.5 s and land at 3 s of silence are 2.5 s apart, got {gap:.2f}"
        # The land command reached the drone although its navdata was silent.
        await wait_until(lambda: truth.latest["ctrl_state"] in ("LANDING", "LANDED"), 5, "the drone landing")
        assert truth.latest["time_s"] < 12.0, "the drone should land during the loss, not after it"


async def test_low_battery_lands_and_refuses_take_off(settings, tmp_path) -> None:
    # 10.4 % reads as 10 %; the simulator drains ~0.13 %/s, so it reads 9 % a few seconds in.
    async with flight(settings, HOVER_1_5.format(name="low-battery", battery=10.4), tmp_path) as (daemon, sim, truth):
        await wait_until(lambda: first(daemon, "safety", "land: battery") is not None, 30, "the low-battery rule")
        await wait_until(lambda: truth.latest["ctrl_state"] in ("LANDING", "LANDED"), 5, "the drone landing")
        await wait_until(lambda: truth.latest["ctrl_state"] == "LANDED", 10, "touchdown")
        with pytest.raises(CommandRejected, match="battery"):
            await daemon.takeoff()


async def test_video_dropout_mid_descent_goes_around_never_lands_blind(settings, tmp_path) -> None:
    dropout_s = 20.0  # simulated time; the landing is started so that it is mid-descent by then
    scenario = f"""
name = "dropout-mid-descent"
[start]
position = [0.0, 0.0, 3.0]
flying = true
[[events]]
kind = "video_dropout"
start_s = {dropout_s}
duration_s = 30.0
"""
    async with flight(settings, scenario, tmp_path) as (daemon, sim, truth):
        await wait_until(lambda: daemon.snapshot().fused is not None and daemon.snapshot().fused.source.endswith("vision"), 30, "vision fixes")
        await daemon.set_setpoint(SetPoint(x=0.0, y=0.0, z=3.0))
        await wait_until(lambda: truth.latest["height_above_surface"] > 2.8, 20, "3 m over the pad")
        # ~1 s to centre, then 0.35 m/s down: 4.5 s before the dropout puts it about half-way down.
        await wait_until(lambda: sim_time(truth) >= dropout_s - 4.5, 30, "the moment to start the landing")
        await daemon.start_landing(LandingRequest(planner="autonomous"))
        await wait_until(lambda: sim_time(truth) >= dropout_s, 10, "the dropout")
        phase_at_dropout = daemon.core.phase
        height_at_dropout = truth.latest["height_above_surface"]
        dropout_t = daemon.now()
        print(f"dropout starts in {phase_at_dropout} at {height_at_dropout:.2f} m")
        assert phase_at_dropout in ("HORIZONTAL_APPROACH", "DESCEND", "GO_AROUND"), f"the dropout should come during the landing, came in {phase_at_dropout}"
        await wait_until(lambda: sim_time(truth) >= dropout_s + 7.0, 20, "7 s of dropout")
        during = truth.between(dropout_s, dropout_s + 7.0)
        assert during, "no truth during the dropout"
        lowest = min(line["height_above_surface"] for line in during)
        assert all(line["ctrl_state"] not in ("LANDING", "LANDED") for line in during), "landed without seeing the pad"
        assert lowest > 0.3, f"descended to {lowest:.2f} m without vision"
        planner = transitions(daemon, "planner")
        assert not any(tr.target == "FINAL" and tr.t >= dropout_t for tr in planner), "entered FINAL blind"
        if phase_at_dropout != "GO_AROUND":  # already going around (a vision gap before the dropout) is a reaction too
            reactions = [tr for tr in planner if tr.target in ("GO_AROUND", "FALLBACK", "ABORT") and tr.t >= dropout_t]
            assert reactions, "the planner did not react to losing the pad"
            assert "lost" in reactions[0].reason or "uncertain" in reactions[0].reason


async def test_vision_worker_kill_restarts_while_dead_reckoning_holds(settings, tmp_path) -> None:
    async with flight(settings, HOVER_1_5.format(name="worker-kill", battery=100), tmp_path) as (daemon, sim, truth):
        await wait_until(lambda: daemon.snapshot().fused is not None and daemon.snapshot().fused.source.endswith("vision"), 30, "vision fixes")
        await daemon.set_setpoint(SetPoint(x=0.0, y=0.0, z=1.5))
        await asyncio.sleep(1.0)
        old_pid = daemon.worker.pid
        daemon.control_gap_max_s = 0.0
        daemon.worker.kill()
        sources, control_rates = [], []
        for _ in range(160):  # 8 s at 20 Hz
            snap = daemon.snapshot()
            sources.append(snap.fused.source if snap.fused else None)
            control_rates.append(snap.rates.control_hz)
            if daemon.worker.restarts >= 1 and daemon.worker.alive and sources[-1] and sources[-1].endswith("vision") and "ekf:dead_reckoning" in sources:
                break
            await asyncio.sleep(0.05)
        assert "ekf:dead_reckoning" in sources, f"no dead reckoning while the worker was down: {set(sources)}"
        assert daemon.worker.restarts == 1 and daemon.worker.alive and daemon.worker.pid != old_pid
        assert sources[-1] == "ekf:vision", "vision fixes did not resume after the restart"
        print(f"control loop during the outage: {min(control_rates):.1f}-{max(control_rates):.1f} Hz, longest pause {daemon.control_gap_max_s * 1000:.0f} ms")
        # The restart must never stall the loop (a blocking respawn would pause it for the worker's whole start-up).
        assert daemon.control_gap_max_s < 0.5, f"control loop paused {daemon.control_gap_max_s:.3f} s"
        died = [tr for tr in transitions(daemon, "safety") if tr.target == "VISION_DOWN"]
        assert died and "restarting" in died[0].reason
        assert all(on_pad(line, 0.3) for line in truth.lines[-100:]), "drifted off the pad during the outage"
        # Switching the pipeline is a deliberate restart of the same kind.
        with pytest.raises(CommandRejected, match="unknown colour profile"):
            await daemon.set_vision_config(VisionProfileUpdate(profile="no-such-profile"))
        pid = daemon.worker.pid
        config = await daemon.set_vision_config(VisionProfileUpdate(pipeline="thesis"))
        assert config.pipeline == "thesis" and "thesis" in config.pipelines
        await wait_until(lambda: daemon.worker.alive and daemon.worker.pid != pid, 30, "the thesis pipeline's worker")
        await wait_until(lambda: daemon.worker.last_latency_s is not None and daemon.snapshot().vision_worker.pipeline.startswith("thesis"), 30, "results from the thesis worker")
