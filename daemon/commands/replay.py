"""``helideck replay FILE``: re-run estimation offline on a flight recording and print a summary."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from daemon.settings import load_settings


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("replay", help="re-run vision and estimation on a recorded flight (MCAP) and compare")
    parser.add_argument("file", type=Path, help="an MCAP recording written by `helideck run`")
    parser.add_argument("--pipeline", choices=("default", "thesis"), help="vision pipeline to replay with (default: [vision] pipeline)")
    parser.add_argument("--profile", help="colour profile (default: [vision] profile)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from daemon.replay import replay

    settings = load_settings(args.config)
    if args.profile is not None and args.profile not in settings.vision.hsv_profiles:
        from daemon.errors import CommandError

        raise CommandError(f"unknown colour profile {args.profile!r}; configured: {', '.join(sorted(settings.vision.hsv_profiles))}")
    summary = replay(args.file, settings, args.pipeline, args.profile)
    print(json.dumps(summary) if args.json else json.dumps(summary, indent=2))
    return 0
