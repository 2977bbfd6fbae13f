"""How far a grid run in slices has got, and an estimate of what is left (``videodrive progress``).

For every run of a profile's plan it reads the store: a finished run counts with its wall time
(:meth:`~videodrive.bench.store.Run.seconds`) and its last-``window`` mean; an unfinished one with the episodes
and env steps its training log holds, and whether a live `videodrive bench` holds its claim (in flight,
:mod:`videodrive.bench.run_claim`). What is left of an unfinished run is estimated, in this order of preference:

1. from the *same store's finished seeds of the same env and agent* (the same budget, config and code): their
   mean env steps at their mean steps per second, less the steps the run has played;
2. else from a *reference* store that holds the same runs at a shorter budget (the paper-fast grid's reference is
   ``results/default-fast``, 300 episodes of the same preset, env config and seeds): the run's env steps per second
   there, and its steps to come taken as the reference's steps plus, for the episodes past the reference's budget,
   the reference's last-``window`` mean episode length.

That is an estimate, and it says so: seeds learn differently, learning changes episode lengths, and the machine's
speed varies. The reference errs most where the longer budget changes the episodes most (on TorcsOval the agents
learn to lap the oval, and episodes run to the time limit).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from videodrive.bench.run_claim import live_holder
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
    remaining: float | None  # estimated run-seconds still to come (None: nothing to estimate it from)
    estimated_from: str | None = None  # unfinished: "seeds" (this store's finished seeds) or "reference"
    in_flight: str | None = None  # unfinished and claimed by a live `videodrive bench`: who holds it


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


def remaining_from_seeds(finished: Sequence[tuple[int, float]], steps_done: int) -> float:
    """Run-seconds still to come for a run that has played ``steps_done`` env steps, from finished runs of the
    same env and agent (each ``(env steps, run-seconds)``): their mean steps at their mean steps per second."""
    steps = float(np.mean([n for n, _ in finished]))
    seconds = float(np.mean([t for _, t in finished]))
    return max(0.0, steps - steps_done) * seconds / steps if steps > 0 else 0.0


def progress(specs: Sequence[RunSpec], store: ResultStore, reference: ResultStore | None, window: int) -> list[RunProgress]:
    """Each run of ``specs`` as ``store`` holds it; an unfinished one with its estimated remaining run-seconds,
    from the store's finished seeds of its env and agent, else from ``reference`` (see the module docstring)."""
    runs = [(spec, store.run(spec.key)) for spec in specs]
    logs = {spec.key: run.train_rows() for spec, run in runs}  # the final log of a finished run, else the partial one
    finished: dict[tuple[str, str], list[tuple[int, float]]] = {}
    for spec, run in runs:
        if run.finished:
            steps = sum(int(r["length"]) for r in logs[spec.key])
            finished.setdefault((spec.key.env, spec.key.agent), []).append((steps, run.seconds()))
    out = []
    for spec, run in runs:
        rows = logs[spec.key]
        episodes, steps = len(rows), sum(int(r["length"]) for r in rows)
        if run.finished:
            last = float(np.mean([float(r["reward"]) for r in rows[-window:]])) if rows else None
            out.append(RunProgress(spec, True, episodes, steps, run.seconds(), last, 0.0))
            continue
        seeds = finished.get((spec.key.env, spec.key.agent))
        ref = reference.run(spec.key) if reference is not None else None
        if seeds:
            left, source = remaining_from_seeds(seeds, steps), "seeds"
        else:
            left = remaining_seconds(ref, spec.episodes, steps, window) if ref is not None else None
            source = "reference" if left is not None else None
        holder = live_holder(run.path)
        out.append(RunProgress(spec, False, episodes, steps, run.seconds() if episodes else 0.0, None, left, source,
                               None if holder is None else str(holder)))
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
        flying = sum(r.in_flight is not None for r in todo)
        head = (f"  {env}: {len(mine) - len(todo)} of {len(mine)} finished, {started} under way"
                + (f" ({flying} in flight)" if flying else "") + "; ")
        if missing == len(todo):
            lines.append(head + "not estimated")
        else:
            lines.append(head + f"about {left:,.0f} run-seconds left"
                         + (f" (+ {missing} run(s) with nothing to estimate from)" if missing else ""))
    todo = [r for r in runs if not r.finished]
    flying = [r for r in todo if r.in_flight is not None]
    if flying:
        lines.append(f"{len(flying)} run(s) in flight, claimed by a live `videodrive bench`: "
                     + "; ".join(f"{r.spec.key} ({r.in_flight})" for r in flying))
    if todo and unknown == len(todo):
        lines.append(f"{unknown} unfinished run(s), not estimated: no finished seed of their env and agent here, "
                     "and no reference run for them (--reference)")
    elif todo:
        sources = [r.estimated_from for r in todo]
        lines.append(f"estimated left: about {left_total:,.0f} run-seconds, {left_total / workers / 3600:.1f} h on "
                     f"{workers} worker(s)" + (f", and {unknown} run(s) not estimated" if unknown else "")
                     + f" (an estimate: {sources.count('seeds')} run(s) from this store's finished seeds of the same "
                     f"env and agent, {sources.count('reference')} from the reference store's steps/s and episode "
                     "lengths)")
    if todo:
        lines.append("interim last-window means of the finished seeds (no table is drawn from an unfinished grid):")
    else:
        lines.append("the grid is complete: `videodrive report` draws its tables; last-window means of its seeds:")
    for env in envs:
        for agent in dict.fromkeys(r.spec.key.agent for r in runs if r.spec.key.env == env):
            means = [r.last_mean for r in done if r.spec.key.env == env and r.spec.key.agent == agent
                     and r.last_mean is not None]
            if means:
                lines.append(f"  {env} {agent}: {min(means):.1f} to {max(means):.1f} ({len(means)} seeds)")
    return "\n".join(lines) + "\n"
