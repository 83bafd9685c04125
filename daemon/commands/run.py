"""``helideck run``: the flight daemon with the operator console, against a drone or the built-in simulator."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import signal
from pathlib import Path

from daemon.errors import CommandError
from daemon.settings import command_line_overrides, default_config_path, load_settings


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("run", help="fly: the daemon, the console and (without --drone) the built-in simulator")
    target = parser.add_mutually_exclusive_group()
    target.add_argument("--drone", metavar="HOST", help="fly the AR.Drone 2.0 at HOST (its Wi-Fi address, e.g. 192.168.1.1)")
    target.add_argument("--sim", action="store_true", help="fly the built-in simulator (the default unless [daemon] target = \"drone\")")
    parser.add_argument("--scenario", metavar="FILE", help="simulator scenario: a TOML file or a built-in name")
    parser.add_argument("--seed", type=int, help="simulator random seed")
    parser.add_argument("--headless", action="store_true", help="no web console")
    parser.add_argument("--host", help="console bind address (default [web] host; off loopback a token is required)")
    parser.add_argument("--port", type=int, help="console port (default [web] port; 0 picks a free one)")
    parser.add_argument("--no-record", action="store_true", help="do not write a flight recording")
    parser.add_argument("--no-gamepad", action="store_true", help="do not read a gamepad")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # --host/--port are the command-line layer's web.host/web.port: the same checks, the same error naming the key.
    console = [f"web.{name}={value}" for name, value in (("host", args.host), ("port", args.port)) if value is not None]
    settings = load_settings(args.config, overrides=[*command_line_overrides(), *console])
    if args.drone and (args.scenario or args.seed is not None):
        raise CommandError("--scenario and --seed apply to the simulator, not to --drone")
    simulated = not args.drone and (args.sim or settings.daemon.target == "sim")
    if not simulated and (args.scenario or args.seed is not None):
        raise CommandError("--scenario and --seed need the simulator ([daemon] target = \"drone\"; pass --sim)")
    try:
        return asyncio.run(_main(args, settings, settings.web, simulated))
    except KeyboardInterrupt:
        return 130


async def _main(args: argparse.Namespace, settings, web, simulated: bool) -> int:  # noqa: ANN001
    from daemon.runtime import FlightDaemon, LinkTarget
    from daemon.sim_process import SimulatorProcess

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)

    async with contextlib.AsyncExitStack() as stack:
        if simulated:
            scenario = args.scenario  # None: [sim] scenario
            sim = await stack.enter_async_context(SimulatorProcess(args.config, scenario=scenario, seed=args.seed))
            target = LinkTarget("127.0.0.1", sim.ports, simulated=True, truth_port=sim.truth_port)
            print(f"helideck: simulator running (scenario {scenario or 'default'}, pid {sim.pid})", flush=True)
        else:
            target = LinkTarget(args.drone or settings.driver.host, settings.driver.ports, simulated=False)
        daemon = FlightDaemon(settings, target, record=False if args.no_record else None, gamepad=False if args.no_gamepad else None)
        print(f"helideck: connecting to {'the simulator' if simulated else 'the drone'} at {target.host}", flush=True)
        await stack.enter_async_context(daemon)
        gc.freeze()  # start-up objects never need collecting again: shorter GC pauses in the control loop
        if daemon.recorder is not None:
            print(f"helideck: recording to {daemon.recorder.path}", flush=True)
        server_task = None
        if not args.headless:
            from web.app import create_app
            from web.security import resolve_token
            from web.server import serve

            token = resolve_token(web)
            app = create_app(daemon, web, token=token, pad=settings.pad)
            # The file this daemon was started with: the Tuning tab saves colour profiles into it, never elsewhere.
            app.state.config_path = Path(args.config).resolve() if args.config else default_config_path()

            def listening(port: int) -> None:
                host = f"[{web.host}]" if ":" in web.host else web.host
                print(f"helideck: console on http://{host}:{port}/", flush=True)
                if token:
                    print(f"helideck: API token {token} (send as 'Authorization: Bearer <token>' or ?token=)", flush=True)

            server_task = asyncio.create_task(serve(app, web.host, web.port, on_listening=listening), name="web")
        waiters = [asyncio.create_task(stop.wait())]
        if server_task is not None:
            waiters.append(server_task)
        done, _ = await asyncio.wait(waiters, return_when=asyncio.FIRST_COMPLETED)
        if server_task is not None and server_task in done and server_task.exception() is not None:
            raise server_task.exception()
        print("helideck: stopping…", flush=True)
        stop.clear()
        shutdown = asyncio.create_task(daemon.shutdown())
        second = asyncio.create_task(stop.wait())  # a second Ctrl-C stops waiting for the landing
        await asyncio.wait({shutdown, second}, return_when=asyncio.FIRST_COMPLETED)
        second.cancel()
        outcome = shutdown.result() if shutdown.done() else "not waiting for the landing (second interrupt)"
        shutdown.cancel()
        print(f"helideck: drone {outcome}", flush=True)
        if server_task is not None:
            server_task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await server_task
    if daemon.recorder is not None and daemon.recorder.path is not None:
        print(f"helideck: recording closed: {daemon.recorder.path} ({daemon.recorder.messages} messages)", flush=True)
    return 0

