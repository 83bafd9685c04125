"""``helideck run``: the flight daemon with its REST API, WebSockets and console, against a drone or the built-in simulator.

The API is always served — REST calls are how a mission's users trigger an
automated landing. ``--headless`` leaves out only the console page (``/`` and
its static files), for a daemon driven by other programs.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import signal
from pathlib import Path

from daemon.commands.target import TargetChoice, add_target_arguments, choose_target, open_target
from daemon.settings import command_line_overrides, default_config_path, load_settings

DESCRIPTION = (
    "Fly: the flight daemon, its REST API and WebSockets on --host:--port (with the operator console page "
    "unless --headless) and, without --drone, the built-in simulator as a child process. Off loopback every "
    "API call needs the token printed at start."
)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("run", help="fly: the daemon, its REST API and console and (without --drone) the built-in simulator", description=DESCRIPTION)
    add_target_arguments(parser)
    parser.add_argument("--headless", action="store_true", help="serve the REST API and WebSockets only, without the console page")
    parser.add_argument("--host", help="API and console bind address (default [web] host; off loopback a token is required)")
    parser.add_argument("--port", type=int, help="API and console port (default [web] port; 0 picks a free one)")
    parser.add_argument("--no-record", action="store_true", help="do not write a flight recording")
    parser.add_argument("--no-gamepad", action="store_true", help="do not read a gamepad")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # --host/--port are the command-line layer's web.host/web.port: the same checks, the same error naming the key.
    console = [f"web.{name}={value}" for name, value in (("host", args.host), ("port", args.port)) if value is not None]
    settings = load_settings(args.config, overrides=[*command_line_overrides(), *console])
    choice = choose_target(args, settings)
    try:
        return asyncio.run(_main(args, settings, settings.web, choice))
    except KeyboardInterrupt:
        return 130


async def _main(args: argparse.Namespace, settings, web, choice: TargetChoice) -> int:  # noqa: ANN001
    from daemon.runtime import FlightDaemon
    from web.app import create_app
    from web.security import resolve_token
    from web.server import serve

    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)

    async with contextlib.AsyncExitStack() as stack:
        target = await stack.enter_async_context(open_target(choice, settings, args.config))
        daemon = FlightDaemon(settings, target, record=False if args.no_record else None, gamepad=False if args.no_gamepad else None)
        await stack.enter_async_context(daemon)
        gc.freeze()  # start-up objects never need collecting again: shorter GC pauses in the control loop
        if daemon.recorder is not None:
            print(f"helideck: recording to {daemon.recorder.path}", flush=True)
        token = resolve_token(web)
        app = create_app(daemon, web, token=token, pad=settings.pad, console_page=not args.headless)
        # The file this daemon was started with: the Tuning tab saves colour profiles into it, never elsewhere.
        app.state.config_path = Path(args.config).resolve() if args.config else default_config_path()

        def listening(port: int) -> None:
            host = f"[{web.host}]" if ":" in web.host else web.host
            if args.headless:
                print(f"helideck: API on http://{host}:{port}/api/ (headless: no console page)", flush=True)
            else:
                print(f"helideck: console on http://{host}:{port}/", flush=True)
            if token:
                print(f"helideck: API token {token} (send as 'Authorization: Bearer <token>' or ?token=)", flush=True)

        server_task = asyncio.create_task(serve(app, web.host, web.port, on_listening=listening), name="web")
        stopped = asyncio.create_task(stop.wait())
        done, _ = await asyncio.wait({stopped, server_task}, return_when=asyncio.FIRST_COMPLETED)
        stopped.cancel()
        if server_task in done and server_task.exception() is not None:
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
        server_task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await server_task
    if daemon.recorder is not None and daemon.recorder.path is not None:
        print(f"helideck: recording closed: {daemon.recorder.path} ({daemon.recorder.messages} messages)", flush=True)
    return 0
