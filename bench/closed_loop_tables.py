"""The open-loop gap: how far a policy learned on a recorded synthetic clip drives in the closed loop of its world.

A run on ``synthetic:<scenario>`` of a profile with ``closed_loop_test`` plays its test episode twice: on the
recorded clip (VideoDrive-v0, open loop: the view does not follow the agent) and in ``loop:<scenario>`` (SynthLoop-v0:
the same world, rendered from where the agent drives; ``test_closed_loop.json``). Runs trained in the closed loop
itself (``loop:<scenario>``) are tested there. From a :class:`~videodrive.bench.tables.Grid` this module writes
``closed_loop.{md,csv,tex}``: one row per (scenario, agent), three columns —

* *open loop*: trained on the clip, tested on the clip (Table 2's test episode);
* *clip → closed loop*: the same policies tested in the closed loop;
* *closed loop*: trained in the closed loop, tested there;

each cell the test reward, route completion (RC) and driving score (DS), mean ± std over seeds with the IQM over
seeds and its 95 % bootstrap interval (:class:`~videodrive.bench.driving_tables.Metric`). The claim "a policy learned
on recorded video drives when the world answers" is tested on the same numbers (:func:`gap_comparisons`, used by
:func:`videodrive.bench.claims.claims`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from videodrive.agents import display_name, paper_learners
from videodrive.bench import stats
from videodrive.bench.driving_tables import Metric, episode_metric
from videodrive.bench.env_specs import loop_spec, parse_env_spec
from videodrive.bench.tables import MISSING, Grid, RunData, header, write_table

#: The metrics of a cell: (short name in the cell, test-record key; "reward" is the episode's test reward).
METRICS = (("R", "reward"), ("RC", "route_completion"), ("DS", "driving_score"))
#: The three columns: the test episodes each reads.
OPEN, CLIP_TO_LOOP, LOOP = "open loop", "clip → closed loop", "closed loop"
#: The table's title.
TITLE = "The open-loop gap: recorded clip → closed loop"


@dataclass(frozen=True)
class Scenario:
    """One synthetic world of the grid: its recorded clip's env and its closed loop's env (either may be absent)."""

    name: str
    clip_env: str | None
    loop_env: str | None


def scenarios(grid: Grid) -> list[Scenario]:
    """The scenarios whose clip runs were tested in the closed loop, or whose closed loop was trained on, in the
    grid's env order."""
    found: dict[str, dict[str, str]] = {}
    for env in grid.envs:
        spec = parse_env_spec(env)
        if spec.kind == "synthetic" and any(r.closed_loop_test for r in grid.runs if r.key.env == env):
            found.setdefault(spec.scenario, {})["clip"] = env
        elif spec.kind == "loop":
            found.setdefault(spec.scenario, {})["loop"] = env
    return [Scenario(name, envs.get("clip"), envs.get("loop")) for name, envs in found.items()]


def applies(grid: Grid) -> bool:
    """Whether the grid has a closed-loop test to report."""
    return any(s.clip_env is not None for s in scenarios(grid))


def _value(run: RunData, column: str, key: str) -> float | None:
    """One metric of one run's test episode of ``column`` (None where the run has none)."""
    if column == CLIP_TO_LOOP:
        test = run.closed_loop_test
        if test is None:
            return None
        value = test.get("reward") if key == "reward" else (test.get("driving") or {}).get(key)
        return None if value is None else float(value)
    if key == "reward":
        return None if run.test is None else float(run.test["reward"])
    return episode_metric(run, key)


def per_seed(grid: Grid, scenario: Scenario, agent: str, column: str, key: str) -> tuple[list[int], list[float | None]]:
    """The seeds of (scenario, agent) in ``column`` and each one's ``key``: the clip's runs for the first two
    columns, the closed loop's for the third."""
    env = scenario.loop_env if column == LOOP else scenario.clip_env
    runs = [r for r in grid.finished(env, agent) if r.test] if env is not None else []
    return [r.key.seed for r in runs], [_value(r, column, key) for r in runs]


def metric(grid: Grid, scenario: Scenario, agent: str, column: str, key: str) -> Metric | None:
    """The :class:`Metric` of one cell's ``key``; None when no seed has a test episode there."""
    seeds, values = per_seed(grid, scenario, agent, column, key)
    return Metric.of(seeds, values) if seeds else None


#: The three columns in their order, with the prefix of their CSV fields.
COLUMNS = ((OPEN, "open"), (CLIP_TO_LOOP, "clip_to_loop"), (LOOP, "loop"))
#: A cell: each of :data:`METRICS`' names → its :class:`Metric` (None: no seed has it).
Cell = dict[str, Metric | None]


def rows(grid: Grid) -> list[tuple[str, str, dict[str, Cell]]]:
    """``(scenario, agent, {column: cell})`` for each (scenario, agent) with a test episode in some column."""
    out = []
    for sc in scenarios(grid):
        for agent in grid.agents:
            cells = {col: {name: metric(grid, sc, agent, col, key) for name, key in METRICS} for col, _ in COLUMNS}
            if any(m is not None for cell in cells.values() for m in cell.values()):
                out.append((sc.name, agent, cells))
    return out


def cell_mean(cell: Cell, name: str) -> float | None:
    """The mean over seeds of a cell's metric ``name`` (None where no seed has it)."""
    m = cell[name]
    return None if m is None else m.mean


def cell_lines(cell: Cell) -> list[str]:
    """A cell's text lines (``R …``, ``RC …``, ``DS …``); ``[—]`` when it has none of them."""
    if all(m is None for m in cell.values()):
        return [MISSING]
    return [MISSING if m is None else m.text(name) for name, m in cell.items()]


def intro(grid: Grid) -> str:
    """What the table shows (without the store header)."""
    return ("Each synthetic scenario is a world the recorded clip was rendered from. *open loop*: agents trained on "
            "the recorded clip (VideoDrive-v0 on `synthetic:<scenario>`), tested on it; *clip → closed loop*: the "
            f"same policies tested in the closed loop of that world (SynthLoop-v0, `{loop_spec('<scenario>')}`: the "
            "view is rendered from where the agent drives and the traffic reacts as its config says); *closed loop*: "
            "agents trained in the closed loop, tested there. Each test episode plays the scenario's whole length "
            "from frame 0 with the fixed initialisation. *R* the test reward, *RC* the route completion, *DS* the "
            "driving score: mean ± std over seeds, the IQM over seeds and its 95 % percentile-bootstrap interval. "
            f"{MISSING}: no finished run with that test episode.")


def closed_loop_table(grid: Grid, out: Path) -> list[Path]:
    """``closed_loop.{md,csv,tex}``: each (scenario, agent) in the open loop, clip → closed loop and closed loop."""
    table, records = [], []
    for scenario, agent, cells in rows(grid):
        table.append([scenario, display_name(agent)] + ["<br>".join(cell_lines(cells[col])) for col, _ in COLUMNS])
        record: dict[str, Any] = {"scenario": scenario, "agent": display_name(agent)}
        for col, prefix in COLUMNS:
            for name, key in METRICS:
                m = cells[col][name]
                record.update(m.record(f"{prefix}_{key}") if m is not None else {f"{prefix}_{key}_seeds": 0})
        records.append(record)
    text = header(grid, "the open-loop gap (not in the paper).") + "\n\n" + intro(grid)
    return write_table(out, "closed_loop", TITLE, text, ["scenario", "agent"] + [col for col, _ in COLUMNS], table, records)


def gap_comparisons(grid: Grid, key: str) -> list[tuple[str, stats.Comparison]]:
    """For each scenario and paper learner, the clip-trained policies' ``key`` in the closed loop against the same
    policies' on the recorded clip (:func:`stats.compare`, closed loop first), where both have values."""
    out = []
    for sc in scenarios(grid):
        for agent in paper_learners():
            closed = [v for v in per_seed(grid, sc, agent, CLIP_TO_LOOP, key)[1] if v is not None]
            open_ = [v for v in per_seed(grid, sc, agent, OPEN, key)[1] if v is not None]
            if closed and open_:
                out.append((f"{sc.name}: {display_name(agent)} closed loop vs recorded clip", stats.compare(closed, open_)))
    return out


__all__ = ["CLIP_TO_LOOP", "COLUMNS", "LOOP", "OPEN", "Scenario", "applies", "cell_lines", "cell_mean", "closed_loop_table",
           "gap_comparisons", "intro", "rows", "scenarios"]
