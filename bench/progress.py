"""How far a grid run in slices has got, and an estimate of what is left (``videodrive progress``).

For every run of a profile's plan it reads the store: a finished run counts with its wall time
(:meth:`~videodrive.bench.store.Run.seconds`) and its last-``window`` mean; an unfinished one with the episodes
and env steps its training log holds. What is left is estimated from a *reference* store that holds the same
runs at a shorter budget (the paper-fast grid's reference is ``results/default``, 300 episodes of the same
preset, env config and seeds): a run's env steps per second there, and its steps to come taken as the reference's
steps plus, for the episodes past the reference's budget, the reference's last-``window`` mean episode length.
That is an estimate, and it says so: learning changes episode lengths, and the machine's speed varies.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from videodrive.bench.runner import RunSpec
from videodrive.bench.store import ResultStore, Run


@dataclass(frozen=True)
class RunProgress:
    """Where one run of the plan stands."""

    spec: RunSpec
    finished: bool
    episodes: int  # training episodes in its log
    steps: int  # env steps of those episodes
    seconds: float  # wall time so far (finished: over all attempts)
    last_mean: float | None  # finished: the mean reward of its last ``window`` episodes
    remaining: float | None  # estimated run-seconds still to come (None: no reference run to estimate from)


def remaining_seconds(reference: Run, episodes: int, steps_done: int, window: int) -> float | None:
    """Run-seconds still to come for a run of ``episodes`` episodes that has played ``steps_done`` env steps,
    estimated from the same run in a reference store (None when the reference has not finished it)."""
    if not reference.finished:
        return None
    rows = reference.train_rows()
    lengths = [int(r["length"]) for r in rows]
    seconds = reference.seconds()
    if not lengths or seconds <= 0:
        return None
    rate = sum(lengths) / seconds
    expected = sum(lengths[:episodes]) + max(0, episodes - len(lengths)) * float(np.mean(lengths[-window:]))
    return max(0.0, expected - steps_done) / rate


def progress(specs: Sequence[RunSpec], store: ResultStore, reference: ResultStore | None, window: int) -> list[RunProgress]:
    """Each run of ``specs`` as ``store`` holds it, with its estimated remaining run-seconds from ``reference``."""
    out = []
    for spec in specs:
        run = store.run(spec.key)
        rows = run.train_rows()  # the final log of a finished run, else the partial one
        episodes, steps = len(rows), sum(int(r["length"]) for r in rows)
        if run.finished:
            last = float(np.mean([float(r["reward"]) for r in rows[-window:]]))
            out.append(RunProgress(spec, True, episodes, steps, run.seconds(), last, 0.0))
            continue
        ref = reference.run(spec.key) if reference is not None else None
        left = remaining_seconds(ref, spec.episodes, steps, window) if ref is not None else None
        out.append(RunProgress(spec, False, episodes, steps, run.seconds() if episodes else 0.0, None, left))
    return out


def summary(runs: Sequence[RunProgress], workers: int) -> str:
    """The progress as text: finished runs and their run-seconds, the estimate of what is left per env (and on
    ``workers`` workers), and the finished seeds' last-window means per env and agent (interim, not a table)."""
    done = [r for r in runs if r.finished]
    lines = [f"{len(done)} of {len(runs)} runs finished, {sum(r.seconds for r in done):,.0f} run-seconds"]
    envs = list(dict.fromkeys(r.spec.key.env for r in runs))
    left_total, unknown = 0.0, 0
    for env in envs:
        mine = [r for r in runs if r.spec.key.env == env]
        todo = [r for r in mine if not r.finished]
        if not todo:
            lines.append(f"  {env}: all {len(mine)} finished")
            continue
        left = sum(r.remaining for r in todo if r.remaining is not None)
        missing = sum(r.remaining is None for r in todo)
        left_total, unknown = left_total + left, unknown + missing
        started = sum(r.episodes > 0 for r in todo)
        head = f"  {env}: {len(mine) - len(todo)} of {len(mine)} finished, {started} under way; "
        if missing == len(todo):
            lines.append(head + "not estimated")
        else:
            lines.append(head + f"about {left:,.0f} run-seconds left"
                         + (f" (+ {missing} run(s) with no reference run)" if missing else ""))
    todo = [r for r in runs if not r.finished]
    if todo and unknown == len(todo):
        lines.append(f"{unknown} unfinished run(s), not estimated: no reference run for them (--reference)")
    elif todo:
        lines.append(f"estimated left: about {left_total:,.0f} run-seconds, {left_total / workers / 3600:.1f} h on "
                     f"{workers} worker(s)" + (f", and {unknown} run(s) not estimated" if unknown else "")
                     + " (an estimate from the reference store's steps/s and episode lengths)")
    lines.append("interim last-window means of the finished seeds (no table is drawn from an unfinished grid):")
    for env in envs:
        for agent in dict.fromkeys(r.spec.key.agent for r in runs if r.spec.key.env == env):
            means = [r.last_mean for r in done if r.spec.key.env == env and r.spec.key.agent == agent]
            if means:
                lines.append(f"  {env} {agent}: {min(means):.1f} to {max(means):.1f} ({len(means)} seeds)")
    return "\n".join(lines) + "\n"
