"""`videodrive view-check`: how well the agent's view of a recorded clip stands for a camera truly moved.

::

    videodrive view-check [--scenarios straight-day curved-day curved-night] [--frames 12] [-o reports/view_check.md]

On each synthetic scenario it re-projects the ground truth of the clip's camera by each offset and compares it with
the truth rendered at the moved pose (:mod:`videodrive.bench.view_check`), prints the table and writes it, with
what each column means, to the output file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from videodrive.envs.synth.scenarios import SCENARIOS

# The measurement's own imports are deferred into run(): the CLI imports every command module to build its
# parser, and pays only for the command it runs (start-up time).

#: Where the table goes unless told.
DEFAULT_OUTPUT = Path("reports/view_check.md")
SCENARIO_NAMES = tuple(SCENARIOS)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``view-check`` subcommand."""
    p = sub.add_parser(
        "view-check",
        help="check the agent's view (view=\"agent\") against the synthetic world rendered at the moved pose",
        description=(
            "Re-project the synthetic clips' ground truth to a camera moved d m across the road and compare it with "
            "the ground truth rendered at that pose: IoU of the free ground and of the vehicles, inverse-depth "
            "error and unknown share over the maps, and the lanes' and boxes' x error; writes a markdown table."
        ),
    )
    p.add_argument("--scenarios", nargs="+", choices=SCENARIO_NAMES, default=list(SCENARIO_NAMES), metavar="NAME",
                   help=f"the synthetic scenarios to check (default: all: {', '.join(SCENARIO_NAMES)})")
    p.add_argument("--frames", type=int, default=None, metavar="N",
                   help="frames checked per scenario, spread evenly over its clip (default: 12)")
    p.add_argument("-o", "--output", type=Path, default=DEFAULT_OUTPUT, metavar="FILE.md",
                   help=f"where to write the table (default: {DEFAULT_OUTPUT})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Measure, print the table and whether the goal is met, and write them with their legend."""
    from videodrive.bench import view_check
    from videodrive.envs.errors import ConfigError

    frames = view_check.FRAMES if args.frames is None else args.frames
    if frames < 1:
        raise ConfigError(f"--frames {frames}: give the number of frames to check per scenario, ≥ 1")
    rows = view_check.measure(args.scenarios, frames=frames)
    table = view_check.markdown(rows)
    met = view_check.goal_met(rows)
    verdict = ", ".join(f"{name}: {'met' if ok else 'not met'}" for name, ok in met.items())
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(view_check.report(table, verdict, frames))
    print(table, end="")
    print(f"free ground IoU ≥ {view_check.GOAL_IOU} within half a lane: {verdict}")
    print(f"written to {args.output}")
    return 0
