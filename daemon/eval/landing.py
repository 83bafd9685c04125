"""Landing from thesis §5.1.7's start — (1.0, 2.0, 3.5) m, yaw −90° — over seeded runs with wind and a moving deck.

Everything but the clock is real: the in-process simulator renders the
bottom camera, frames go through H.264 and PaVE framing and the driver's
decoder, ~100 ms late as on the wire, into the vision pipeline; navdata
packets are parsed by the driver's parser; the flight core's actions are
encoded by the driver's AT encoder and parsed by the simulator. Time is
simulated in lock-step, so a run takes seconds and is reproducible from
its seed. Ground truth is read only to score the touchdown.

A run lands *on the pad* when the body's centre touches down within the
green disc; the touchdown error is its horizontal distance from the pad's
centre at first contact.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import statistics
import time
from collections import deque
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from daemon.core import Actions, FlightCore
from daemon.errors import CommandError
from daemon.eval.stage_clock import NO_CLOCK, StageClock
from daemon.settings import Settings, load_settings
from drivers.ardrone2.at import AtEncoder, batch, parse_at_datagram, pcmd_from_flu
from drivers.ardrone2.navdata import NavdataError, parse_navdata
from drivers.ardrone2.pave import PaveFramer
from drivers.ardrone2.video import H264Decoder
from drivers.simulator.scenario import Scenario, load_scenario
from drivers.simulator.simulation import Simulation
from drivers.simulator.video import PaveEncoder
from estimation.pipeline import build_pipeline

SCENARIO = Path(__file__).resolve().parent / "scenarios" / "thesis-landing-sea.toml"


@dataclass
class RunResult:
    seed: int
    wind_towards_deg: float
    landed: bool  # touched down anywhere (deck or sea) before the time limit
    on_pad: bool
    touchdown_error_m: float | None
    time_s: float | None  # landing start → touchdown
    surface: str | None
    estimate_error_m: float | None  # |fused − truth| horizontally at the land command
    final_phase: str
    transitions: list[dict] = field(default_factory=list)
    vision_frames: int = 0
    vision_fixes: int = 0
    wall_s: float = 0.0
    max_offset_m: float = 0.0  # largest horizontal distance of the body from the pad centre after the landing started (truth, scoring only)
    start_offset_m: float = 0.0  # horizontal distance of the body from the pad centre when the landing started (truth)
    end_offset_m: float = 0.0  # horizontal distance of the body from the pad centre when the run ended (truth)
    end_surface: str = "deck"  # what was below the body when the run ended: "deck" or "sea"
    battery_percent: float = 100.0  # at the end of the run


class _Video:
    """The simulator's stream as the driver sees it: encode, delay, frame and decode."""

    def __init__(self, settings: Settings, sim: Simulation) -> None:
        v = settings.sim.video
        cam = sim.camera
        self.encoder = PaveEncoder(cam.width, cam.height, v.fps, max(1, round(v.fps * v.idr_interval_s)), v.crf, v.preset)
        self.framer = PaveFramer()
        self.decoder = H264Decoder()
        self.latency_s = v.latency_ms / 1000.0
        self.in_flight: deque[tuple[float, bytes]] = deque()

    def capture(self, sim: Simulation, clock: StageClock = NO_CLOCK) -> None:
        request = sim.capture()
        image = sim.render(request)
        clock.lap("render")
        for packet in self.encoder.encode(image, request.index, int(round(request.time_s * 1000))):
            self.in_flight.append((request.time_s + self.latency_s, packet))
        clock.lap("encode")

    def receive(self, t: float):  # noqa: ANN201 - list of the driver's VideoFrame
        frames = []
        while self.in_flight and self.in_flight[0][0] <= t + 1e-9:
            _, packet = self.in_flight.popleft()
            for pave in self.framer.feed(packet):
                frames += self.decoder.decode(pave, received_at=t)
        return frames

    def close(self) -> None:
        self.encoder.close()


def _commands(encoder: AtEncoder, actions: Actions, state: dict) -> list[bytes]:
    """What the driver's keep-alive would send for these actions: REF as a level, then PCMD."""
    out: list[bytes] = []
    if actions.takeoff:
        state["takeoff"] = True
    if actions.land:
        state["takeoff"] = False
    out.append(encoder.ref(takeoff=state["takeoff"], emergency=actions.emergency))
    if actions.move is not None:
        m = actions.move
        out.append(encoder.pcmd(*pcmd_from_flu(m.roll, m.pitch, m.gaz, m.yaw)))
    else:
        out.append(encoder.pcmd(0.0, 0.0, 0.0, 0.0, hover=True))
    return out


def landing_scenario(scenario: Scenario, seed: int) -> Scenario:
    """``eval landing``'s run ``seed``: the scenario with its wind turned to a direction drawn from the seed."""
    towards = float(np.random.default_rng([seed, 77]).uniform(-180.0, 180.0))
    return scenario.model_copy(update={"wind": scenario.wind.model_copy(update={"towards_deg": towards})})


def run_once(settings: Settings, scenario: Scenario, seed: int, planner: str = "autonomous", estimator: str = "ekf", pipeline_name: str | None = None, max_time_s: float = 90.0, start_after_s: float = 1.0, vision_delay_s: float = 0.02, clock: StageClock = NO_CLOCK) -> RunResult:
    """One seeded landing of ``scenario`` as it stands, ending at touchdown or after ``max_time_s`` simulated
    seconds; ``vision_delay_s`` is the worker's processing time added after reception. The one run core of
    ``eval landing`` and ``eval envelope``; ``clock`` (``helideck bench study``) hears where the time goes."""
    wall = time.perf_counter()
    towards = scenario.wind.towards_deg
    sim = Simulation(settings, scenario, seed=seed)
    camera = sim.camera
    clock.lap("setup")
    sim.scene  # noqa: B018 - the world's textures (shared by the runs of a process), billed apart from the loop
    clock.lap("textures")
    pipeline = build_pipeline(pipeline_name or settings.vision.pipeline, settings.vision, settings.pad, camera)
    video = _Video(settings, sim)
    at = AtEncoder()
    core = FlightCore(settings, estimator=estimator)  # type: ignore[arg-type]
    link = {"takeoff": True}  # the scenario starts flying: as if the take-off REF had been held
    # The navdata mode the driver asks for ([driver] navdata_demo: 15 Hz demo or 200 Hz full), then the bottom camera.
    setup = [at.config("general:navdata_demo", "TRUE" if settings.driver.navdata_demo else "FALSE"), at.config("video:video_channel", "1")]
    if settings.driver.drone_config.apply:  # as the driver does after its handshake: PCMD ±1 then means what the core assumes
        setup += [at.config(key, value) for key, value in settings.driver.drone_config.at_values().items()]
    setup.append(at.ctrl(5, 0))
    for datagram in batch(setup):
        sim.apply(parse_at_datagram(datagram))
    clock.lap("setup")
    period = 1.0 / settings.control.rate_hz
    next_control = 0.0
    started_at: float | None = None
    pending: tuple[float, object] | None = None  # (ready at, VisionResult)
    latest_frame = None
    frames = fixes = 0
    land_estimate_error: float | None = None
    result: RunResult | None = None
    max_offset = start_offset = 0.0
    try:
        while sim.time_s < max_time_s:
            due = sim.tick()
            t = sim.time_s
            clock.lap("physics")
            if due.navdata and not sim.navdata_lost:
                try:
                    nav = parse_navdata(sim.navdata_packet(), received_at=t)
                    clock.lap("navdata")
                    core.on_navdata(nav, t)
                except NavdataError:
                    pass
                clock.lap("core")
            if due.frame and not sim.video_lost:
                video.capture(sim, clock)
            for frame in video.receive(t):
                latest_frame = frame  # latest-frame-only, as the vision worker is fed
            clock.lap("decode")
            if pending is not None and t >= pending[0] - 1e-9:
                core.on_vision(pending[1], t)  # type: ignore[arg-type]
                pending = None
                clock.lap("core")
            if pending is None and latest_frame is not None:
                capture_t = latest_frame.received_at - settings.ekf.video_latency_s
                attitude = core.attitude_at(capture_t)
                clock.lap("core")
                vision = pipeline.process(latest_frame.image, attitude, latest_frame.received_at)
                clock.lap("vision")
                frames += 1
                fixes += vision.estimate is not None
                pending = (t + vision_delay_s, vision)
                latest_frame = None
            if t >= next_control - 1e-9:
                next_control += period
                if started_at is None and t >= start_after_s:
                    core.start_landing(planner, t)  # type: ignore[arg-type]
                    started_at = t
                    start_offset = float(math.hypot(*sim.truth.body_position_l[:2]))
                actions = core.tick(t)
                clock.lap("core")
                if actions.land and land_estimate_error is None:
                    fused = core.control_estimate(t)
                    truth = sim.truth
                    if fused is not None:
                        land_estimate_error = float(math.hypot(fused.position[0] - truth.body_position_l[0], fused.position[1] - truth.body_position_l[1]))
                for datagram in batch(_commands(at, actions, link)):
                    sim.apply(parse_at_datagram(datagram))
                clock.lap("commands")
            if started_at is not None and due.navdata:
                body = sim.deck.to_pad(sim.state.position)  # truth's body_position_l, without building the rest of the truth
                max_offset = max(max_offset, float(math.hypot(body[0], body[1])))
            if sim.state.attached_to is not None and started_at is not None:
                truth = sim.truth
                error = float(math.hypot(truth.body_position_l[0], truth.body_position_l[1]))
                on_deck = sim.state.attached_to == "deck"
                result = RunResult(
                    seed=seed,
                    wind_towards_deg=towards,
                    landed=True,
                    on_pad=on_deck and error <= settings.pad.disc_radius,
                    touchdown_error_m=error,
                    time_s=t - started_at,
                    surface=sim.state.attached_to,
                    estimate_error_m=land_estimate_error,
                    final_phase=core.phase,
                    transitions=[tr.as_dict() for tr in core.transitions if tr.kind in ("planner", "safety")],
                )
                break
            clock.lap("scoring")
    finally:
        video.close()
    if result is None:
        result = RunResult(seed, towards, False, False, None, None, None, land_estimate_error, core.phase, [tr.as_dict() for tr in core.transitions if tr.kind in ("planner", "safety")])
    result.vision_frames, result.vision_fixes = frames, fixes
    result.max_offset_m = max_offset
    result.start_offset_m = start_offset
    result.end_offset_m = float(math.hypot(*sim.deck.to_pad(sim.state.position)[:2]))
    result.end_surface = sim.flight.surface_below(sim.state.position, sim.deck).kind
    result.battery_percent = float(sim.state.battery_percent)
    result.wall_s = time.perf_counter() - wall
    return result


def _run_job(job: tuple) -> RunResult:
    return run_once(*job)


def summarise(runs: list[RunResult], pad_radius: float) -> dict:
    errors = [r.touchdown_error_m for r in runs if r.touchdown_error_m is not None]
    estimate_errors = [r.estimate_error_m for r in runs if r.estimate_error_m is not None]
    on_pad = sum(r.on_pad for r in runs)
    return {
        "runs": len(runs),
        "landed": sum(r.landed for r in runs),
        "on_pad": on_pad,
        "on_pad_percent": 100.0 * on_pad / len(runs) if runs else 0.0,
        "outside_pad": sum(1 for r in runs if r.landed and not r.on_pad),
        "median_error_m": statistics.median(errors) if errors else None,
        "max_error_m": max(errors) if errors else None,
        "median_estimate_error_m": statistics.median(estimate_errors) if estimate_errors else None,  # the filter's, at the land command
        "mean_time_s": statistics.fmean([r.time_s for r in runs if r.time_s is not None]) if errors else None,
        "pad_radius_m": pad_radius,
        "targets": {"on_pad_percent": 95.0, "median_error_m": 0.05, "outside_pad": 0},
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--runs", type=int, default=20, help="number of seeded runs (default 20)")
    parser.add_argument("--seed", type=int, default=1, help="first seed; run i uses seed + i")
    parser.add_argument("--planner", choices=("autonomous", "thesis"), default="autonomous")
    parser.add_argument("--estimator", choices=("ekf", "baseline"), default="ekf", help="what the controller flies on")
    parser.add_argument("--pipeline", choices=("default", "thesis"), default=None, help="vision pipeline (default: [vision] pipeline)")
    parser.add_argument("--scenario", metavar="FILE", default=str(SCENARIO), help="scenario TOML (default: thesis start at sea)")
    parser.add_argument("--max-time", type=float, default=90.0, metavar="S", help="simulated seconds before a run counts as not landed")
    parser.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (each run is deterministic either way)")


def run(args: argparse.Namespace) -> dict:
    if args.runs < 1:
        raise CommandError("--runs must be at least 1")
    if args.max_time <= 0:
        raise CommandError("--max-time must be positive")
    if args.jobs < 1:
        raise CommandError("--jobs must be at least 1")
    settings = load_settings(args.config)
    scenario = load_scenario(args.scenario)
    jobs = [(settings, landing_scenario(scenario, args.seed + i), args.seed + i, args.planner, args.estimator, args.pipeline, args.max_time) for i in range(args.runs)]
    if args.jobs == 1:
        runs = [run_once(*job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=args.jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            runs = list(pool.map(_run_job, jobs))
    return {
        "evaluation": "landing",
        "scenario": scenario.name,
        "start": {"position": list(scenario.start.position), "yaw_deg": scenario.start.yaw_deg},
        "planner": args.planner,
        "estimator": args.estimator,
        "summary": summarise(runs, settings.pad.disc_radius),
        "runs": [asdict(r) for r in runs],
    }


def markdown(result: dict) -> str:
    s = result["summary"]
    lines = [
        f"# Landing evaluation — {result['scenario']}, planner {result['planner']}, estimator {result['estimator']}",
        "",
        "| seed | wind → (deg) | on pad | error (cm) | time (s) | phases |",
        "|---:|---:|:---:|---:|---:|---|",
    ]
    for r in result["runs"]:
        err = "—" if r["touchdown_error_m"] is None else f"{100 * r['touchdown_error_m']:.1f}"
        tim = "—" if r["time_s"] is None else f"{r['time_s']:.1f}"
        phases = " → ".join(tr["to"] for tr in r["transitions"] if tr["from"] != tr["to"])
        lines.append(f"| {r['seed']} | {r['wind_towards_deg']:.0f} | {'yes' if r['on_pad'] else 'NO'} | {err} | {tim} | {phases} |")
    med = "—" if s["median_error_m"] is None else f"{100 * s['median_error_m']:.1f} cm"
    mx = "—" if s["max_error_m"] is None else f"{100 * s['max_error_m']:.1f} cm"
    lines += ["", f"On the pad: {s['on_pad']}/{s['runs']} ({s['on_pad_percent']:.0f} %), outside the pad: {s['outside_pad']}, median error {med}, max {mx}."]
    return "\n".join(lines) + "\n"
