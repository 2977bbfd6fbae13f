"""`videodrive probe`: whether the trained policies of a store read their state.

::

    videodrive probe --results STORE [--data DIR] [--cache-dir DIR]

Each finished learner run with a checkpoint on a video env is asked for its deterministic action at a grid of
states of its test clip (frames spread over it × places across its lane; :mod:`videodrive.bench.probe`), and a
table says, per env and agent, how many policies give one action at every state. Checkpoints stay beside a store's
runs on the machine that trained them (git ignores them), so this reads a store trained here.
"""

from __future__ import annotations

import argparse
from pathlib import Path

# Each command's own imports are deferred into its functions: the CLI imports every command module to build
# its parser, and pays only for the command it runs (start-up time).


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("probe", help="ask each trained policy of a store for its action at a grid of states of its "
                                     "clip: does it act on where it is?")
    p.add_argument("--results", type=Path, required=True, metavar="STORE", help="the result store, with its checkpoints")
    p.add_argument("--data", type=Path, default=None,
                   help="the data folder with the real clips (default: $VIDEODRIVE_DATA, else ./data, else the current directory)")
    p.add_argument("--cache-dir", type=Path, default=None, help="perception cache directory (default: $VIDEODRIVE_CACHE_DIR or ~/.cache/videodrive)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from videodrive.bench import probe
    from videodrive.envs.errors import ConfigError
    from videodrive.envs.paths import find_data_dir_or_none

    if not (args.results / "store.json").is_file():
        raise ConfigError(f"no result store at {args.results}; give a directory `videodrive bench --results` wrote")
    found = find_data_dir_or_none(args.data)
    probes, skipped = probe.probe_store(args.results, args.cache_dir, found.path if found is not None else None)
    print(f"Greedy actions at {probe.PROBE_FRAMES} frames × {probe.PROBE_POSITIONS} places across the lane of each run's "
          f"test clip (speed {probe.PROBE_SPEED}, heading {probe.PROBE_HEADING:.0f}°): {len(probes)} run(s) probed.")
    if probes:
        print()
        print("\n".join(probe.probe_table(probes)))
    for reason, n in sorted(skipped.items()):
        print(f"skipped {n} run(s): {reason}")
    return 0 if probes else 1
