"""The store's slice log: one record per ``videodrive bench`` that wrote into the store (a *slice* of its grid).

A long grid is run in slices, each resumed from the last (``--resume``), on whatever day and code revision it
happens to run. ``slices.json`` in the store's root says, for each slice: when it started and ended (UTC), the
code revision, the executor and workers, the profile, how many runs it ran, finished and failed, and the machine's
speed (:mod:`videodrive.bench.machine_speed`) measured at its start and at its end. A slice stopped by Ctrl-C or SIGTERM is
ended there (``interrupted``, with the runs it finished and no end reading); one whose process was killed (SIGKILL) keeps
``ended: null`` and shows as cut off. ``bench.md`` lists the slices, so that a store's wall
time is read beside the speed of the machine on the days it ran.

The log is the store's own history, not part of any run: rewritten atomically, never sealed, and read by the
report only to describe how the store was made.
"""

from __future__ import annotations

import fcntl
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from videodrive.bench.machine_speed import REFERENCE_ENV, SpeedReading, utc_now
from videodrive.bench.store import read_json, write_json

SLICE_LOG = "slices.json"
#: The lock file beside the log: two ``videodrive bench`` on one store update the log one after the other.
SLICE_LOCK = ".slices.lock"


def read_slices(root: str | Path) -> list[dict[str, Any]]:
    """The slice records of the store at ``root``, oldest first (none for a store made before the log existed)."""
    path = Path(root) / SLICE_LOG
    return list(read_json(path).get("slices", [])) if path.is_file() else []


def _write(root: Path, slices: Sequence[dict[str, Any]]) -> None:
    write_json(root / SLICE_LOG, {"slices": list(slices)})


@contextmanager
def _updating(root: Path) -> Iterator[list[dict[str, Any]]]:
    """The log's records, to change in place, written back on leaving; the store's slice lock is held throughout
    (an exclusive ``flock``), so that two processes updating the log at once lose neither's record."""
    with open(root / SLICE_LOCK, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        slices = read_slices(root)
        yield slices
        _write(root, slices)


def begin_slice(root: str | Path, *, profile: str, executor: str, workers: int, runs: int, todo: int,
                revision: str | None, reading: SpeedReading | None) -> int:
    """Append the record of a slice that starts now, or with its machine-speed ``reading`` when it has one (``runs``
    in its grid, ``todo`` of them not finished yet); returns its index for :func:`end_slice`."""
    with _updating(Path(root)) as slices:
        slices.append({"started": reading.at if reading is not None else utc_now(), "ended": None, "revision": revision,
                       "profile": profile, "executor": executor, "workers": workers, "runs": runs, "todo": todo,
                       "ran": None, "failed": None,
                       "speed_start": None if reading is None else reading.to_dict(), "speed_end": None})
        return len(slices) - 1


def end_slice(root: str | Path, index: int, *, ran: int, failed: int, reading: SpeedReading | None,
              interrupted: bool = False) -> None:
    """Complete slice ``index``'s record: it ended now, having run ``ran`` runs to their end, ``failed`` of them
    failed; ``interrupted`` when it stopped before its last run (Ctrl-C, SIGTERM)."""
    with _updating(Path(root)) as slices:
        slices[index].update({"ended": utc_now(), "ran": ran, "failed": failed, "interrupted": interrupted,
                              "speed_end": None if reading is None else reading.to_dict()})


def speed_of(record: dict[str, Any], which: str) -> float | None:
    """The steps/s of a slice's ``speed_start`` or ``speed_end`` reading, None when it has none."""
    reading = record.get(which)
    return None if not reading else SpeedReading.from_dict(reading).steps_per_s


def machine_speed_summary(slices: Sequence[dict[str, Any]]) -> str | None:
    """``N slice(s) logged, DAY to DAY, the machine at their start: highway-fast-v0 with random actions at A–B
    steps/s``: the run facts' line on the machine (the report page; the README's block states the range alone,
    ``bench/readme.py``); None without readings."""
    speeds = [v for s in slices if (v := speed_of(s, "speed_start")) is not None]
    if not speeds:
        return None
    days = sorted({str(s["started"])[:10] for s in slices})
    span = days[0] if len(days) == 1 else f"{days[0]} to {days[-1]}"
    values = f"{min(speeds):.1f}" if len(speeds) == 1 else f"{min(speeds):.1f}–{max(speeds):.1f}"
    return (f"{len(slices)} slice(s) logged, {span}, the machine at their start: {REFERENCE_ENV} with random "
            f"actions at {values} steps/s")


def slice_lines(slices: Sequence[dict[str, Any]]) -> list[str]:
    """``bench.md``'s section on the slices: one table row per slice (nothing for a store without a log)."""
    if not slices:
        return []
    env = next((s[w]["env"] for s in slices for w in ("speed_start", "speed_end") if s.get(w)), None)
    lines = [f"Slices (the `videodrive bench` invocations that wrote this store, from `{SLICE_LOG}`)"
             + (f", with the machine's speed at the start and the end of each: `{env}` stepped with random actions, "
                "in steps/s (this machine's speed varies from day to day, so read a wall time beside it):"
                if env else ":"), "",
             "| started (UTC) | ended (UTC) | revision | executor × workers | runs ran (failed) of those left | "
             "steps/s at start | at end |",
             "|---|---|---|---|---|---|---|"]
    for s in slices:
        start, end = speed_of(s, "speed_start"), speed_of(s, "speed_end")
        ran = ("cut off" if s.get("ended") is None
               else f"{s.get('ran')} ({s.get('failed')}){', interrupted' if s.get('interrupted') else ''}")
        lines.append(f"| {s.get('started')} | {s.get('ended') or '—'} | {(s.get('revision') or '—')[:12]} | "
                     f"{s.get('executor')} × {s.get('workers')} | {ran} of {s.get('todo')} | "
                     f"{'—' if start is None else f'{start:.1f}'} | {'—' if end is None else f'{end:.1f}'} |")
    return lines + [""]


__all__ = ["SLICE_LOG", "begin_slice", "end_slice", "machine_speed_summary", "read_slices", "slice_lines", "speed_of"]
