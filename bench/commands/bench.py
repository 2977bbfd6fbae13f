"""`videodrive bench` (run a profile's grid into the result store, then the report) and `videodrive report`.

::

    videodrive bench [--profile smoke|default|paper|FILE.toml] [--envs ...] [--agents ...] [--seeds N]
                     [--episodes N] [--preset P] [--device cpu|cuda|auto] [--executor local|ray] [--workers N|auto]
                     [--resume] [--retries N] [--results DIR] [--reports DIR] [--data DIR] [--cache-dir DIR] [--speed-check SECONDS]
    videodrive report [--results DIR] [--reports DIR] [--preset P] [--strict] [--paper FILE]
    videodrive report --compare STORE_A STORE_B [--output FILE] [--preset P]

Every name (profile, profile key, env, agent, preset, executor) is checked before anything runs.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from videodrive.agents import AGENTS
from videodrive.agents.presets import PRESETS
from videodrive.bench.executors import EXECUTORS
from videodrive.bench.profiles import builtin_profiles, load_profile
from videodrive.bench.workers import machine_workers, parse_workers

# Each command's own imports are deferred into its functions: the CLI imports every command module to build
# its parser, and pays only for the command it runs (start-up time).

if TYPE_CHECKING:
    from videodrive.bench.store import ResultStore, Run
    from videodrive.bench.tables import Grid

DEFAULT_RESULTS = Path("results")
DEFAULT_REPORTS = Path("reports")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a profile's grid of env × agent × seed into the result store and write reports/",
                       epilog="exit status: 0 when every run finished; N (at most 100) when N runs failed, their "
                              "reports written all the same; 2 for a bad argument, profile or store; 130 when "
                              "stopped by Ctrl-C, 143 by SIGTERM (the finished runs stay in the store: rerun with "
                              "--resume to go on)")
    p.add_argument("--profile", default="default",
                   help=f"a built-in profile ({', '.join(builtin_profiles())}) or a FILE.toml (default: default)")
    p.add_argument("--envs", nargs="+", default=None,
                   help="override the profile's envs: clip stems of the data folder, video paths, synthetic:<scenario>, "
                        "or env names such as TorcsOval-v0 (`videodrive envs` lists them)")
    p.add_argument("--agents", nargs="+", default=None, help=f"override the profile's agents, of {', '.join(AGENTS)}")
    p.add_argument("--preset", default=None, help=f"override the learners' preset, of {', '.join(PRESETS)}")
    p.add_argument("--seeds", type=int, default=None, help="override the number of seeds (seeds 0..N-1)")
    p.add_argument("--episodes", type=int, default=None, help="override the training episodes per run")
    p.add_argument("--device", default=None,
                   help="where the learners' networks run: cpu, cuda (cuda:N) or auto (CUDA when torch sees it); sets "
                        "the profile's agent_options device (default: the profile's, else cpu)")
    p.add_argument("--executor", choices=EXECUTORS, default="local", help="local processes or Ray tasks (default: local)")
    p.add_argument("--workers", type=parse_workers, default=1,
                   help="runs at a time, or auto: the usable cores at 1 thread a run, capped by the memory the "
                        "grid's agents need (bench/workers.py; `make bench` gives auto) (default: 1)")
    p.add_argument("--resume", action="store_true", help="skip finished runs, continue unfinished ones from their checkpoints")
    p.add_argument("--retries", type=int, default=1,
                   help="how often a run whose worker process died (a signal, out of memory) is tried again from its "
                        "last checkpoint (default: 1)")
    p.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="the result store directory (default: results/)")
    p.add_argument("--reports", type=Path, default=DEFAULT_REPORTS, help="where the tables go (default: reports/)")
    p.add_argument("--data", type=Path, default=None,
                   help="the data folder with the real clips (default: $VIDEODRIVE_DATA, else ./data, else the current directory)")
    p.add_argument("--cache-dir", type=Path, default=None, help="perception cache directory (default: $VIDEODRIVE_CACHE_DIR or ~/.cache/videodrive)")
    p.add_argument("--no-progress", action="store_true", help="no progress display")
    p.add_argument("--speed-check", type=float, default=None, metavar="SECONDS",
                   help="measure the machine's speed (highway-fast-v0 with random actions) for this long before the "
                        "first run and after the last, and log it with the slice in the store (default: "
                        "$VIDEODRIVE_SPEED_CHECK, else 10; 0: off)")
    p.set_defaults(func=run)

    r = sub.add_parser("report", help="regenerate the tables in reports/ from the result store (nothing is run)")
    r.add_argument("--results", type=Path, default=DEFAULT_RESULTS, help="the result store to read (default: results/)")
    r.add_argument("--reports", type=Path, default=DEFAULT_REPORTS, help="where the tables go (default: reports/)")
    r.add_argument("--preset", default=None, help="the learners' preset to report, when the store holds several")
    r.add_argument("--strict", action="store_true",
                   help="refuse a store with runs whose files no longer match their seal (default: warn, and count "
                        "those runs as failed)")
    r.add_argument("--compare", nargs=2, type=Path, default=None, metavar=("STORE_A", "STORE_B"),
                   help="instead of the tables: whether two result stores agree cell by cell within their intervals, "
                        "which runs differ in config and which are bitwise identical (markdown on stdout; exit "
                        "status 1 when a cell differs)")
    r.add_argument("--output", type=Path, default=None, help="with --compare: also write the comparison to this file")
    r.add_argument("--readme", type=Path, default=None, metavar="README.md",
                   help="also rewrite this README's block of the store (between its `<!-- videodrive report: "
                        "PROFILE -->` markers) from the same store: run facts, Table 1 (Table 3 for held-out "
                        "clips), the claims' verdicts")
    r.add_argument("--paper", type=Path, default=None, metavar="FILE",
                   help="also write the paper's Tables 1 and 2 beside the store's (ratios to the intelligent agent, "
                        "reward a frame, rankings and Kendall's tau per video) to this markdown file")
    r.set_defaults(func=report)


class Stopped(KeyboardInterrupt):
    """The grid was stopped by a signal (SIGTERM, what a scheduler or a session's end sends): raised in the main
    thread so that it unwinds as Ctrl-C does, ending the slice and the workers and releasing the claims."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def sigterm_stops_the_grid() -> Iterator[None]:
    """While the grid runs, SIGTERM raises :class:`Stopped` instead of ending the process where it stands."""
    if threading.current_thread() is not threading.main_thread():  # signal handlers belong to the main thread
        yield
        return

    def stop(signum: int, frame: object) -> None:
        raise Stopped(signum)

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run(args: argparse.Namespace) -> int:
    try:
        with sigterm_stops_the_grid(), disk_faults_said(args.results):
            return _run(args)
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Stopped) else signal.SIGINT
        print(f"videodrive bench: stopped by {signal.Signals(signum).name}; the finished runs stay in {args.results}: "
              "rerun with --resume to go on", file=sys.stderr, flush=True)
        return 128 + signum


def _run(args: argparse.Namespace) -> int:
    from videodrive.bench.harness import plan, run_grid
    from videodrive.bench.store import ResultStore
    from videodrive.bench.machine_speed import speed_check_seconds
    from videodrive.envs.paths import find_data_dir_or_none

    speed_check_s = speed_check_seconds(args.speed_check)
    profile = load_profile(args.profile).with_overrides(envs=args.envs, agents=args.agents, preset=args.preset,
                                                        seeds=args.seeds, episodes=args.episodes)
    if args.device is not None:
        profile = profile.with_overrides(agent_options={**profile.agent_options, "device": checked_device(args.device)})
    data = find_data_dir_or_none(args.data)
    specs, notes = plan(profile, data, args.cache_dir)  # every name is checked here, before any work
    for note in notes:
        print(f"note: {note}", flush=True)
    store = ResultStore(args.results)
    store.check_version()
    print(f"profile {profile.name}: {len(specs)} runs ({len({s.key.env for s in specs})} envs × {len(profile.agents)} agents "
          f"× {profile.seeds} seeds, {profile.episodes} episodes each, preset {profile.preset}); data: {data or 'none'}",
          flush=True)
    workers = args.workers
    if workers == "auto":
        choice = machine_workers(profile.agents, runs=len(specs))
        print(choice.describe(), flush=True)
        workers = choice.workers
    result = run_grid(specs, store, args.executor, workers, args.resume, progress=not args.no_progress,
                      speed_check_s=speed_check_s, retries=args.retries)
    print(f"ran {result.ran} run(s) in {result.seconds:.1f} s ({result.skipped} finished before); "
          f"{len(result.failed)} failed{': ' + ', '.join(map(str, result.failed)) if result.failed else ''}; "
          f"results in {args.results}", flush=True)
    if result.claimed:
        print(f"skipped {len(result.claimed)} run(s) that another live `videodrive bench` on this store was training "
              f"(claimed): {', '.join(map(str, result.claimed))}", flush=True)
    if result.elsewhere:
        print(f"skipped {len(result.elsewhere)} run(s) that another `videodrive bench` on this store took meanwhile: "
              f"{', '.join(map(str, result.elsewhere))}", flush=True)
    with disk_faults_said(args.reports):
        status = write(args.results, args.reports, profile.preset)  # the report of this grid: its learners' preset
    print(f"reports of this run in {args.reports}", flush=True)
    return failures_exit_status(len(result.failed)) or status


#: The highest exit status that counts failed runs: more failures still exit with it.
MAX_FAILURES_STATUS = 100


def failures_exit_status(failed: int) -> int:
    """``videodrive bench``'s exit status for a grid that got to its end: the number of its runs that failed
    (0: all finished), at most :data:`MAX_FAILURES_STATUS`, so that a script or ``make`` sees a failed run."""
    return min(failed, MAX_FAILURES_STATUS)


@contextmanager
def disk_faults_said(where: Path) -> Iterator[None]:
    """Turn an OSError of a full or unwritable disk under ``where`` into one line
    (:func:`~videodrive.bench.store.disk_fault`), which the CLI prints in place of a traceback."""
    from videodrive.bench.store import disk_fault, disk_fault_of

    try:
        yield
    except OSError as exc:
        fault = disk_fault_of(exc)
        if fault is None:
            raise
        raise disk_fault(fault, where) from None


def checked_device(name: str) -> str:
    """``--device``'s value when torch can run on it here; a :class:`ConfigError` naming the choices otherwise."""
    import torch

    from videodrive.envs.errors import ConfigError

    try:
        device = torch.device(name) if name != "auto" else None
    except RuntimeError:
        raise ConfigError(f"--device {name!r} is no torch device; give cpu, cuda, cuda:N or auto") from None
    if device is not None and device.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"--device {name}: torch sees no CUDA device here; give cpu, or auto (CUDA where there is one)")
    if device is not None and device.type not in ("cpu", "cuda"):
        raise ConfigError(f"--device {name!r}: the learners run on cpu or cuda; give cpu, cuda, cuda:N or auto")
    return name


def report(args: argparse.Namespace) -> int:
    if args.compare is not None:
        return compare(*args.compare, args.output, args.preset)
    with disk_faults_said(args.reports):
        return write(args.results, args.reports, args.preset, args.strict, args.readme, args.paper)


def write(results: Path, reports: Path, preset: str | None, strict: bool = False, readme: Path | None = None,
          paper: Path | None = None) -> int:
    """Write the report of the store at ``results`` into ``reports``, after saying which runs are damaged (with
    ``strict``: refusing them) and how the store's record differs from this code; with ``readme``, also that
    README's block of the store (:mod:`videodrive.bench.readme`); with ``paper``, also the paper's Tables 1 and 2
    beside the store's into that file (:mod:`videodrive.bench.paper`)."""
    from videodrive.bench.provenance import store_notes
    from videodrive.bench.store import ResultStore, StoreError
    from videodrive.bench.readme import block_name, readme_ready, update_readme
    from videodrive.bench.reports import write_grid_reports
    from videodrive.bench.run_claim import live_holder
    from videodrive.bench.tables import load_grid

    store = ResultStore(results)
    damaged = check_seals(store)
    if damaged and strict:
        raise StoreError(f"{len(damaged)} run(s) of {results} no longer match their seal (see the warnings above); "
                         "delete their directories and rerun them with `videodrive bench --resume`, or report "
                         "without --strict to count them as failed")
    grid = load_grid(store, preset=preset)
    if readme is not None and grid.runs:  # a README without the store's block fails before any report file is written
        readme_ready(readme, block_name(grid))
    if paper is not None:
        check_paper_clips(grid, results)
    for path in write_grid_reports(grid, store, reports):
        print(f"wrote {path}")
    if paper is not None:
        from videodrive.bench.paper import write_paper

        print(f"wrote {write_paper(grid, paper)}")
    if readme is not None:
        changed = update_readme(readme, grid, os.path.relpath(reports, readme.resolve().parent))
        print(f"{'wrote' if changed else 'unchanged:'} the {block_name(grid)} block of {readme}")
    in_flight = [(run, holder) for run in store.runs() if (holder := live_holder(run.path)) is not None]
    if in_flight:
        print(f"note: {len(in_flight)} run(s) in flight, claimed by a live `videodrive bench`, not counted yet: "
              + "; ".join(f"{run.key} ({holder})" for run, holder in in_flight))
    damaged_keys = {run.key for run, _ in damaged}
    for note in store_notes(run.config() for run in store.runs() if run.key not in damaged_keys):
        print(f"note: {note}; see {Path(reports) / 'bench.md'}")
    return 0


def check_paper_clips(grid: Grid, results: Path) -> None:
    """Refuse ``--paper`` for a store that plays none of the clips standing in for the paper's videos."""
    from videodrive.bench.paper import VIDEOS, clip_env
    from videodrive.envs.errors import ConfigError

    if not any(clip_env(grid, v.clip) is not None for v in VIDEOS):
        raise ConfigError(f"--paper: the result store {results} plays none of the clips that stand in for the "
                          f"paper's videos ({', '.join(f'{v.clip} for {v.name}' for v in VIDEOS)})")


def check_seals(store: ResultStore) -> list[tuple[Run, dict[str, str]]]:
    """Warn (on stderr) of every run of ``store`` whose files no longer match its seal; returns them."""
    damaged = store.damaged()
    for run, problems in damaged:
        print(f"warning: {run.key}: {'; '.join(problems.values())} since it finished: not counted in any cell "
              f"(delete {run.path} and rerun it with `videodrive bench --resume`)", file=sys.stderr)
    return damaged


def compare(a: Path, b: Path, output: Path | None, preset: str | None) -> int:
    """Print (and with ``output`` write) the comparison of the stores ``a`` and ``b``; 1 when they disagree."""
    from videodrive.bench.compare import compare_stores, markdown
    from videodrive.bench.store import ResultStore

    for root in (a, b):
        check_seals(ResultStore(root))
    comparison = compare_stores(a, b, preset)
    text = markdown(comparison)
    print(text, end="")
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(text)
    return 0 if comparison.agrees else 1
