"""Emergency-stop latency: call → the EMERGENCY REF bit on the AT socket, with the vision worker saturated.

The daemon flies the built-in simulator (a separate process, real sockets)
while its vision worker runs a deliberately heavy pipeline (the thesis
pipeline, whose colour denoising alone costs ~0.3 s per frame, so the worker
is never idle). An out-of-process UDP tap between the daemon and the
simulator timestamps the first datagram carrying the emergency bit; the
latency is that time minus the moment the stop was requested. Three paths
are measured: the daemon API, the REST call through the console, and the
gamepad button (a virtual SDL joystick) when SDL offers virtual joysticks.
"""

from __future__ import annotations

import argparse
import asyncio
import time

import numpy as np

SAMPLES = 40


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--samples", type=int, default=SAMPLES, help="emergency stops per path")
    parser.add_argument("--pipeline", default="thesis", choices=("thesis", "default"), help="vision pipeline loading the worker")
    parser.add_argument("--paths", default="api,rest,gamepad", help="comma-separated subset of api,rest,gamepad")


def run(args: argparse.Namespace) -> dict:
    from daemon.settings import load_settings

    settings = load_settings(getattr(args, "config", None))
    paths = [p.strip() for p in args.paths.split(",") if p.strip()]
    return asyncio.run(measure(settings, getattr(args, "config", None), args.samples, args.pipeline, paths))


def distribution(latencies_s: list[float]) -> dict:
    if not latencies_s:
        return {"n": 0}
    ms = np.array(latencies_s) * 1000.0
    return {
        "n": int(ms.size),
        "min_ms": float(ms.min()),
        "median_ms": float(np.median(ms)),
        "p90_ms": float(np.percentile(ms, 90)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
    }


async def measure(settings, config_path, samples: int, pipeline: str, paths: list[str]) -> dict:  # noqa: ANN001
    from daemon.bench.at_probe import AtProbe
    from daemon.runtime import FlightDaemon, LinkTarget
    from daemon.sim_process import SimulatorProcess
    from daemon.vision_factory import pipeline_factory
    from drivers.ardrone2.navdata import DroneState

    results: dict = {"pipeline": pipeline, "samples_per_path": samples}
    # The simulator stands in for the drone, whose computing is not ours: it runs at a lower
    # priority, so the figures measure the daemon under its own saturated vision worker.
    async with SimulatorProcess(config_path, nice=10) as sim:
        with AtProbe(("127.0.0.1", sim.ports.at)) as probe:
            ports = sim.ports.model_copy(update={"at": probe.port})
            target = LinkTarget("127.0.0.1", ports, simulated=True)
            factory = pipeline_factory(settings, pipeline)
            async with FlightDaemon(settings, target, factory=factory, pipeline_name=pipeline, record=False, gamepad="gamepad" in paths) as daemon:
                await daemon.worker.wait_ready()
                # Let the worker fill up: it must be busy when the stop comes.
                deadline = time.monotonic() + 20.0
                while daemon.worker.frames_submitted < 10 and time.monotonic() < deadline:
                    await asyncio.sleep(0.1)

                async def cycle(trigger) -> float | None:  # noqa: ANN001
                    drone = daemon.drone
                    if drone.latest is not None and DroneState.EMERGENCY in drone.latest.state:
                        # REF's emergency bit toggles on a rising edge: let a few bit-clear REFs go out first.
                        await asyncio.sleep(0.1)
                        await drone.reset_emergency()
                        await drone.wait_for(lambda n: DroneState.EMERGENCY not in n.state, 3.0)
                    await asyncio.sleep(0.15)  # let any reset datagram drain past the tap
                    probe.emergency_times()
                    t0 = time.monotonic()
                    started = await trigger()
                    if started is not None:
                        t0 = started  # the trigger ran in another process and timed itself
                    arrived = await asyncio.to_thread(probe.first_emergency_after, t0, 1.0)
                    await drone.wait_for(lambda n: DroneState.EMERGENCY in n.state, 3.0)
                    return None if arrived is None else arrived - t0

                async def collect(name: str, trigger) -> None:  # noqa: ANN001
                    latencies, missed = [], 0
                    for _ in range(samples):
                        latency = await cycle(trigger)
                        if latency is None:
                            missed += 1
                        else:
                            latencies.append(latency)
                    results[name] = {**distribution(latencies), "missed": missed}

                if "api" in paths:
                    await collect("api", daemon.emergency)
                if "rest" in paths:
                    await _rest_path(daemon, settings, collect)
                if "gamepad" in paths:
                    await _gamepad_path(daemon, settings, collect, results)
                worker = daemon.worker
                results["vision_worker"] = {
                    "frames_submitted": worker.frames_submitted,
                    "frames_skipped": worker.frames_skipped,
                    "fps": worker.fps(asyncio.get_running_loop().time(), 10.0),
                    "saturated": worker.frames_skipped > worker.frames_submitted // 2,
                }
    results["p99_ms_worst_path"] = max((v["p99_ms"] for v in results.values() if isinstance(v, dict) and "p99_ms" in v), default=None)
    return results


def _rest_client_main(port: int, requests, replies) -> None:  # noqa: ANN001 - multiprocessing connections
    """A console stand-in in its own process: POST /api/emergency on request, reply with the send time."""
    import http.client

    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    try:
        while requests.recv() is not None:
            sent_at = time.monotonic()
            connection.request("POST", "/api/emergency", body=b"", headers={"Content-Length": "0"})
            response = connection.getresponse()
            response.read()
            replies.send((sent_at, response.status))
    except (EOFError, OSError, KeyboardInterrupt):
        return
    finally:
        connection.close()


async def _rest_path(daemon, settings, collect) -> None:  # noqa: ANN001
    """The REST call comes from another process, as from a browser: the daemon's loop does only the server side."""
    import multiprocessing as mp

    import httpx

    from web.app import create_app
    from web.server import bind_socket, serve

    web = settings.web.model_copy(update={"host": "127.0.0.1", "port": 0})
    app = create_app(daemon, web, token=None, pad=settings.pad)
    sock = bind_socket("127.0.0.1", 0)
    port = sock.getsockname()[1]
    server = asyncio.create_task(serve(app, "127.0.0.1", 0, sock=sock))
    context = mp.get_context("spawn")
    requests_r, requests_w = context.Pipe(duplex=False)
    replies_r, replies_w = context.Pipe(duplex=False)
    client = context.Process(target=_rest_client_main, args=(port, requests_r, replies_w), daemon=True)
    try:
        async with httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}") as probe_client:
            for _ in range(100):  # wait until uvicorn answers
                try:
                    await probe_client.get("/api/state")
                    break
                except httpx.TransportError:
                    await asyncio.sleep(0.05)
        client.start()

        async def trigger() -> float:
            requests_w.send(True)
            sent_at, status = await asyncio.to_thread(replies_r.recv)
            if status != 200:
                raise RuntimeError(f"POST /api/emergency answered {status}")
            return sent_at

        await collect("rest", trigger)
    finally:
        requests_w.send(None)
        client.join(2.0)
        if client.is_alive():
            client.kill()
        server.cancel()
        try:
            await server
        except (asyncio.CancelledError, Exception):
            pass


async def _gamepad_path(daemon, settings, collect, results: dict) -> None:  # noqa: ANN001
    try:
        from daemon.bench.virtual_pad import SDL, VirtualPad
    except ImportError:
        SDL = None
    if SDL is None or daemon.gamepad is None:
        results["gamepad"] = {"n": 0, "skipped": "SDL without virtual joysticks"}
        return
    pad = VirtualPad()
    try:
        for _ in range(100):
            if daemon.gamepad.connected:
                break
            await asyncio.sleep(0.02)
        button = settings.gamepad.buttons.emergency

        async def trigger() -> None:
            pad.press(button)  # the daemon's own poll loop picks it up

        await collect("gamepad", trigger)
    finally:
        pad.unplug()
