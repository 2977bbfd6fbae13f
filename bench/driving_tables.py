"""How far and how well the agents drive, from the result store: the driving tables and what the claims ask of them.

The paper's reward pays a lane term every step, so an agent that crawls, or that leaves the road early after a
slow start, can rank first on it. The driving metrics of :mod:`videodrive.envs.driving` say instead how far an
agent drove and how well. From a :class:`~videodrive.bench.tables.Grid` (its runs' ``test_driving`` and
``train_driving``) this module writes, into ``reports/``:

* ``driving_test.{md,csv,tex}`` — rows: envs; columns: agents; cell: the test episode's route completion and
  driving score, each mean ± std over seeds with the IQM over seeds and its 95 % bootstrap interval (Table 3's
  statistics, one value a seed), the mean advance per step and the infractions per 1,000 units advanced (frames
  in a video, metres in a simulator; the advance a mean over seeds, the infractions pooled over them);
* ``driving_train.{md,csv,tex}`` — Table 1's training counterpart: each seed's mean driving score and route
  completion over its last ``window`` training episodes, then mean ± std and the IQM with its interval over seeds.

A value the store cannot give (a run made before the metrics existed whose test episode was not replayed, a
training log without them) shows as ``—``, never as a guess. The same numbers serve the claims' driving-score
verdicts (:func:`videodrive.bench.claims.claims`), the page (:mod:`videodrive.bench.html_report`) and the README's
block (:mod:`videodrive.bench.readme`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.agents import display_name
from videodrive.bench import stats
from videodrive.bench.driving_record import TRAIN_COLUMNS
from videodrive.bench.env_specs import env_label, parse_env_spec
from videodrive.bench.tables import MISSING, Grid, RunData, header, video_frame_counts, write_table
from videodrive.envs import SYNTH_LOOP_ID, driving
from videodrive.envs.registry import NAMESPACE
from videodrive.envs.mdp import COLLISION, END_OF_CHUNK, OFF_ROAD, REST

#: What each source of a test episode's metrics means (``RunData.test_driving["source"]``).
SOURCES = {
    "recorded": "recorded by the test episode when it ran",
    "replayed": "replayed from the test episode's stored actions (`videodrive rescore`)",
    "derived": ("derived from what the run's files give by themselves (a video's frames reached and steps: route "
                "completion and speed, no driving score)"),
}

#: Why a store's test episodes have no driving metrics, and what gives them.
NO_TEST_METRICS = ("the store cannot give them (a store made before test episodes recorded their driving metrics, "
                   "whose test episodes were not replayed from their stored actions by `videodrive rescore`)")
#: Why a store's training logs have no driving metrics.
NO_TRAIN_METRICS = ("the training logs hold no driving metrics (runs trained before the training log recorded "
                    "them; unlike a test episode, a training episode cannot be replayed)")

#: How a test episode's ending reads in a caption.
ENDINGS = {COLLISION: "collided", OFF_ROAD: "left the road", REST: "stopped (rest limit)"}


# ---------------------------------------------------------------- per-seed values
def _number(value: Any) -> float | None:
    """``value`` as a float; None for a missing or non-finite one."""
    if value is None or isinstance(value, (str, bool)):
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def episode_metric(run: RunData, key: str) -> float | None:
    """One metric of ``run``'s test episode (``route_completion``, ``driving_score``, …; None where the store
    cannot give it)."""
    return _number((run.test_driving or {}).get(key)) if run.test else None


def train_metric_mean(run: RunData, key: str, window: int | None) -> float | None:
    """The mean of one driving column of ``run``'s training log over its last ``window`` episodes (all of them for
    None); None unless every one of those episodes has a value."""
    column = list(run.train_driving.get(key) or [])
    tail = column[-window:] if window is not None else column
    values = [_number(v) for v in tail]
    if not values or any(v is None for v in values):
        return None
    return float(np.mean(values))


def tested_runs(grid: Grid, env: str, agent: str) -> list[RunData]:
    """The finished runs of (env, agent) that have a test episode, by seed."""
    return [r for r in grid.finished(env, agent) if r.test]


def per_seed_test(grid: Grid, env: str, agent: str, key: str = "driving_score") -> list[float]:
    """Each finished seed's test-episode ``key`` (seeds whose store cannot give it left out)."""
    return [v for r in tested_runs(grid, env, agent) if (v := episode_metric(r, key)) is not None]


def per_seed_train_final(grid: Grid, env: str, agent: str, key: str = "driving_score") -> list[float]:
    """Each finished seed's mean training ``key`` over its last ``window`` episodes (the driving side of
    :meth:`Grid.per_seed_final`; seeds whose log cannot give it left out)."""
    return [v for r in grid.finished(env, agent) if (v := train_metric_mean(r, key, grid.window)) is not None]


def per_seed_train_auc(grid: Grid, env: str, agent: str, key: str = "driving_score") -> list[float]:
    """Each finished seed's mean training ``key`` over all its episodes (the driving side of
    :meth:`Grid.per_seed_auc`)."""
    return [v for r in grid.finished(env, agent) if (v := train_metric_mean(r, key, None)) is not None]


def is_simulator(grid: Grid, env: str) -> bool:
    """Whether ``env`` is a simulator (an adapter: its advance is metres), not a video or SynthLoop-v0 (frames: it
    advances its synthetic world by video frames, as VideoDrive-v0 its clip)."""
    return (not video_frame_counts(grid, env) and parse_env_spec(env).kind == "registered"
            and SYNTH_LOOP_ID not in (env, f"{NAMESPACE}/{env}"))


def video_envs(grid: Grid) -> list[str]:
    """The envs whose test episodes play a video."""
    return [env for env in grid.envs if video_frame_counts(grid, env)]


def unit(grid: Grid, env: str) -> str:
    """What ``env`` advances in: ``frames`` (a video) or ``m`` (a simulator)."""
    return "m" if is_simulator(grid, env) else "frames"


# ---------------------------------------------------------------- cells
@dataclass
class Metric:
    """One metric of one (env, agent) over its seeds: each seed's value (None where the store cannot give it)
    and the statistics over the seeds that have one (None when none has)."""

    seeds: list[int]
    values: list[float | None]
    summary: stats.CellSummary | None

    @classmethod
    def of(cls, seeds: Sequence[int], values: Sequence[float | None]) -> Metric:
        known = [v for v in values if v is not None]
        summary = stats.summarise_cell([[v] for v in known], 1) if known else None  # one value a seed
        return cls(list(seeds), list(values), summary)

    @property
    def known(self) -> int:
        return sum(v is not None for v in self.values)

    @property
    def mean(self) -> float | None:
        return self.summary.mean if self.summary else None

    def text(self, name: str) -> str:
        """``RC 0.40 ± 0.05, IQM 0.41 [0.35, 0.45]`` (``RC —`` without a value)."""
        s = self.summary
        if s is None:
            return f"{name} {MISSING}"
        ci = f" [{s.low:.2f}, {s.high:.2f}]" if s.low is not None else ""
        return f"{name} {s.mean:.2f} ± {s.std:.2f}, IQM {s.iqm:.2f}{ci}"

    def record(self, prefix: str) -> dict[str, Any]:
        """The metric's CSV fields, each named ``<prefix>_…``; per_seed aligned with the cell's seeds, — where a
        seed has no value."""
        s = self.summary
        return {f"{prefix}_mean": s.mean if s else None, f"{prefix}_std": s.std if s else None,
                f"{prefix}_iqm": s.iqm if s else None, f"{prefix}_iqm_ci_low": s.low if s else None,
                f"{prefix}_iqm_ci_high": s.high if s else None, f"{prefix}_seeds": self.known,
                f"{prefix}_per_seed": per_seed_text(self.values)}


def per_seed_text(values: Sequence[float | None]) -> str:
    """Per-seed values for a CSV field: space-separated, 6 decimals, — for a seed without one."""
    return " ".join(MISSING if v is None else f"{v:.6f}" for v in values)


@dataclass
class DrivingCell:
    """One cell of ``driving_test``: the test episodes of one (env, agent), one a finished seed."""

    seeds: list[int]
    route_completion: Metric
    driving_score: Metric
    speed: Metric
    infractions_per_1000: Metric  # each seed's own rate
    infractions_pooled: float | None  # Σ infractions ÷ Σ advance × 1,000 over the seeds that give both
    sources: list[str]  # the sources of the seeds' metrics (recorded, replayed, derived), each once

    @property
    def empty(self) -> bool:
        return not any(m.known for m in (self.route_completion, self.driving_score, self.speed,
                                         self.infractions_per_1000))

    def lines(self, unit_: str) -> list[str]:
        """The cell's text lines; ``[—]`` when the store gives none of its numbers."""
        if self.empty:
            return [MISSING]
        rate = lambda m, fmt: MISSING if m.mean is None else format(m.mean, fmt)  # noqa: E731
        lines = [self.route_completion.text("RC"), self.driving_score.text("DS"),
                 f"{rate(self.speed, '.2f')} {unit_}/step; "
                 f"{MISSING if self.infractions_pooled is None else format(self.infractions_pooled, '.1f')} "
                 f"infractions/1,000 {unit_}"]
        known = max(m.known for m in (self.route_completion, self.driving_score))
        if known < len(self.seeds):
            lines.append(f"({known} of {len(self.seeds)} seeds)")
        return lines


def driving_cell(grid: Grid, env: str, agent: str) -> DrivingCell | None:
    """The ``driving_test`` cell of (env, agent); None when it has no finished test episode."""
    runs = tested_runs(grid, env, agent)
    if not runs:
        return None
    seeds = [r.key.seed for r in runs]
    metric = lambda key: Metric.of(seeds, [episode_metric(r, key) for r in runs])  # noqa: E731
    sources = list(dict.fromkeys(str(r.test_driving["source"]) for r in runs
                                 if r.test_driving and r.test_driving.get("source")))
    counted = [(n, a) for r in runs if (n := episode_metric(r, "infractions")) is not None
               and (a := episode_metric(r, "advanced")) is not None]
    pooled = driving.per_thousand(sum(n for n, _ in counted), sum(a for _, a in counted)) if counted else None
    return DrivingCell(seeds, metric("route_completion"), metric("driving_score"), metric("speed"),
                       metric("infractions_per_1000"), pooled, sources)


@dataclass
class TrainingCell:
    """One cell of ``driving_train``: each finished seed's last-window means of its training log."""

    seeds: list[int]
    driving_score: Metric
    route_completion: Metric

    @property
    def empty(self) -> bool:
        return not (self.driving_score.known or self.route_completion.known)

    def lines(self) -> list[str]:
        if self.empty:
            return [MISSING]
        lines = [self.driving_score.text("DS"), self.route_completion.text("RC")]
        known = max(self.driving_score.known, self.route_completion.known)
        if known < len(self.seeds):
            lines.append(f"({known} of {len(self.seeds)} seeds)")
        return lines


def training_cell(grid: Grid, env: str, agent: str) -> TrainingCell | None:
    """The ``driving_train`` cell of (env, agent); None when it has no finished run with a training log."""
    runs = [r for r in grid.finished(env, agent) if r.rewards]
    if not runs:
        return None
    seeds = [r.key.seed for r in runs]
    metric = lambda key: Metric.of(seeds, [train_metric_mean(r, key, grid.window) for r in runs])  # noqa: E731
    return TrainingCell(seeds, metric("driving_score"), metric("route_completion"))


# ---------------------------------------------------------------- tables
def row_label(grid: Grid, env: str) -> str:
    """A driving table's row name: the env's label, with ``(simulator)`` for an adapter."""
    return env_label(env) + (" (simulator)" if is_simulator(grid, env) else "")


def driving_test_intro(grid: Grid) -> str:
    """What ``driving_test`` shows, where its numbers come from and what — means."""
    counts: dict[str | None, int] = {}
    for env in grid.envs:
        for agent in grid.agents:
            for r in tested_runs(grid, env, agent):
                source = (r.test_driving.get("source") or "of unknown source") if r.test_driving else None
                counts[source] = counts.get(source, 0) + 1
    without = counts.pop(None, 0)
    sources = "; ".join(f"{n} {SOURCES.get(s, s)}" for s, n in counts.items())
    where = ((f"Test episodes with driving metrics: {sources}" if sources else "No test episode has driving metrics")
             + (f"; {without} without" if without else "") + ".")
    return (header(grid, "the driving metrics of the test episodes (not in the paper).") + "\n\n"
            "The test episode (the whole video from the paper's fixed initialisation; a simulator's fixed-seed "
            "episode) scored by how far and how well it drove (videodrive.envs.driving; docs/design.md, Driving "
            "score). Each cell: *RC* the route completion, the share of the road ahead that the episode covered "
            "(1: it drove to the video's last frame); *DS* the driving score in [0, 1], route completion × the "
            "collision penalty × a progress gate × a weighted mean of progress, clearance and lane keeping (the form "
            "of CARLA's and NAVSIM's scores): each mean ± std over seeds, then the interquartile mean (IQM) over "
            "seeds with its 95 % percentile-bootstrap interval; then the mean advance per step (frames a step in a "
            "video, metres a step in a simulator) and the infractions (near-miss steps, and a collision, off-road or "
            "rest-limit ending) per 1,000 frames (metres) advanced, pooled over seeds (all their infractions over all "
            "their advance, so an episode that barely moved does not swamp the rate). Where only some seeds "
            "have the metrics, the cell says how many. "
            f"— : no finished run, or {NO_TEST_METRICS}. " + where)


def cell_table(grid: Grid, out: Path, name: str, title: str, intro: str, cell_of: Callable[[str, str], Any],
               lines_of: Callable[[str, Any], list[str]], fields_of: Callable[[str, Any], dict[str, Any]]) -> list[Path]:
    """A table of ``grid`` (rows envs, columns agents) through :func:`~videodrive.bench.tables.write_table`: each
    cell ``cell_of(env, agent)`` (None: no finished run, —), shown as ``lines_of(env, cell)`` and recorded in the CSV
    as its seeds and ``fields_of(env, cell)``."""
    columns = ["env"] + [display_name(a) for a in grid.agents]
    rows, records = [], []
    for env in grid.envs:
        row = [row_label(grid, env)]
        for agent in grid.agents:
            cell = cell_of(env, agent)
            base = {"env": env_label(env), "agent": display_name(agent)}
            if cell is None:
                row.append(MISSING)
                records.append({**base, "seeds": 0})
                continue
            row.append("<br>".join(lines_of(env, cell)))
            records.append({**base, "seeds": len(cell.seeds), "seed_list": " ".join(map(str, cell.seeds)),
                            **fields_of(env, cell)})
        rows.append(row)
    return write_table(out, name, title, intro, columns, rows, records)


def driving_test(grid: Grid, out: Path) -> list[Path]:
    """``driving_test.{md,csv,tex}``: the test episodes' route completion, driving score, speed and infractions."""
    def fields(env: str, cell: DrivingCell) -> dict[str, Any]:
        return {"source": " ".join(cell.sources), "unit": unit(grid, env),
                **cell.route_completion.record("rc"), **cell.driving_score.record("ds"),
                "speed_mean": cell.speed.mean, "speed_per_seed": per_seed_text(cell.speed.values),
                "infractions_per_1000_pooled": cell.infractions_pooled,
                "infractions_per_1000_mean": cell.infractions_per_1000.mean,
                "infractions_per_1000_per_seed": per_seed_text(cell.infractions_per_1000.values)}

    return cell_table(grid, out, "driving_test", "Driving on the test episode: route completion and driving score",
                      driving_test_intro(grid), lambda env, agent: driving_cell(grid, env, agent),
                      lambda env, cell: cell.lines(unit(grid, env)), fields)


def driving_train_intro(grid: Grid) -> str:
    """What ``driving_train`` shows and what — means."""
    return (header(grid, "the driving metrics of the training episodes (not in the paper).") + "\n\n"
            f"Table 1's training episodes scored by how far and how well they drove (videodrive.envs.driving). Each "
            f"cell: *DS* the driving score and *RC* the route completion (the share of the chunk ahead of the "
            f"episode's start that it covered), each first averaged over a seed's last {grid.window} training "
            "episodes, then mean ± std over seeds and the interquartile mean (IQM) over seeds with its 95 % "
            "percentile-bootstrap interval (unlike Table 1, whose std is over the pooled episodes). A seed counts "
            "only when each of its last episodes has the metric; where only some seeds do, the cell says how many. "
            f"— : no finished run, or {NO_TRAIN_METRICS}.")


def driving_train(grid: Grid, out: Path) -> list[Path]:
    """``driving_train.{md,csv,tex}``: the last-window training driving score and route completion."""
    return cell_table(grid, out, "driving_train", "Driving in training: driving score and route completion over the "
                      "last episodes", driving_train_intro(grid), lambda env, agent: training_cell(grid, env, agent),
                      lambda env, cell: cell.lines(),
                      lambda env, cell: {"window": grid.window, **cell.driving_score.record("ds"),
                                         **cell.route_completion.record("rc")})


def write_driving_tables(grid: Grid, out: Path) -> list[Path]:
    """Both driving tables of ``grid`` into ``out``."""
    return driving_test(grid, out) + driving_train(grid, out)


# ---------------------------------------------------------------- captions
def episode_outcome(test: dict[str, Any], driving: dict[str, Any] | None = None) -> str:
    """How far a test episode got and why it stopped, with its route completion and driving score when known:
    ``left the road at frame 257 of 627; route completion 0.41, driving score 0.33`` (a video), ``collided at
    step 40`` (a simulator, whose test.json has no video frame count)."""
    termination = test.get("termination")
    n = test.get("video_frames")
    if n is not None:
        frames = test.get("step_frames") or []
        last = int(frames[-1]) if frames else int(test.get("frames", 0))
        where, end = f"frame {last} of {int(n)}", "drove to the end"
    else:
        where, end = f"step {int(test.get('steps', len(test.get('step_rewards', []))))}", "drove to the time limit"
    if termination in ENDINGS:
        text = f"{ENDINGS[termination]} at {where}"
    elif termination in (END_OF_CHUNK, "end_of_episode"):
        text = f"{end} ({where})"
    elif termination is None:
        text = f"ended with no termination recorded at {where}"
    else:
        text = f"ended ({termination}) at {where}"
    known = [(name, v) for name, key in (("route completion", "route_completion"), ("driving score", "driving_score"))
             if (v := _number((driving or {}).get(key))) is not None]
    return text + ("; " + ", ".join(f"{name} {v:.2f}" for name, v in known) if known else "")


def cell_summary(cell: DrivingCell | None) -> str:
    """A test cell in a few words: ``route completion 0.40 ± 0.05, driving score 0.31 ± 0.04 over 5 seeds``."""
    if cell is None or cell.empty:
        return f"route completion {MISSING}, driving score {MISSING}"
    part = lambda m: MISSING if m.summary is None else f"{m.summary.mean:.2f} ± {m.summary.std:.2f}"  # noqa: E731
    return (f"route completion {part(cell.route_completion)}, driving score {part(cell.driving_score)} over "
            f"{max(cell.route_completion.known, cell.driving_score.known)} seed(s)")


__all__ = ["TRAIN_COLUMNS", "DrivingCell", "TrainingCell", "driving_cell", "training_cell", "driving_test", "driving_train",
           "write_driving_tables", "episode_outcome", "per_seed_test", "per_seed_train_final", "per_seed_train_auc",
           "video_envs"]
