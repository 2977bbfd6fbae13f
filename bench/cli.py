"""The `videodrive` command line.

Each subcommand lives in its own module under ``videodrive.bench.commands``
with a ``register(subparsers)`` function that adds its parser and sets
``func``; :data:`COMMANDS` lists them in the order ``--help`` shows.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from videodrive.envs.errors import VideoDriveError

#: Subcommand modules (videodrive.bench.commands.<name>), in --help order.
COMMANDS = ("synth", "perceive", "render", "bench", "rescore", "progress", "machine_speed", "cache", "envs",
            "view_check", "probe")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="videodrive",
        description="Dashcam videos as RL driving environments: perceive, synthesise, render, benchmark.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"videodrive.bench.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"videodrive.bench.commands.{name}":
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except VideoDriveError as exc:
        print(f"videodrive {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
