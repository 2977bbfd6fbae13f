"""`videodrive report --compare STORE_A STORE_B`: do two result stores agree, cell by cell, and how do their runs differ?

:func:`compare_grids` answers three questions and :func:`markdown` writes them as one page:

* **cells** — every Table 1 and Table 2 cell (env × agent) that either store holds is *identical* (every seed's run
  bitwise the same in what the table reads), *agree* (each store's statistic lies inside the other's 95 %
  percentile-bootstrap interval over seeds, :func:`videodrive.bench.stats.seed_interval`), *differ*, *untestable*
  (fewer than 2 seeds on a side, and not equal), or *only in A* / *only in B*. Table 1's statistic is the IQM of
  the per-seed means of the last ``window`` training episodes (the one Table 1 gives an interval for), Table 2's
  the mean of the per-seed test rewards;
* **configs** — runs paired by (env, agent, seed): the ``config.json`` fields in which they differ, with the fields
  expected to differ between machines and checkouts (:data:`EXPECTED`: revision, package versions, paths) apart;
* **bitwise** — which paired runs have the same status, the same training rewards episode by episode and the same
  test episode, and for the others how many leading episodes they share.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path
from typing import Any

from videodrive.agents import AGENTS, display_name
from videodrive.bench import stats
from videodrive.bench.env_specs import env_label
from videodrive.bench.store import ResultStore
from videodrive.bench.tables import Grid, RunData, load_grid
from videodrive.envs.errors import VideoDriveError

#: config.json fields (dotted, fnmatch patterns) that differ between checkouts and machines without changing what a
#: run computes: the git revision, the package versions (listed, since they can move floats), the paths of the
#: video, the cache and the model files (their SHA-256s are compared), and the profile's prose.
EXPECTED = ("git", "versions.*", "env_spec", "env_config.cache_dir", "*.model", "profile.description")
#: config.json fields added after runs were made, with what a record made before them had in effect: absent on
#: one side and this value on the other is no difference (it is how the code reads such a record, too).
ADDED_LATER: dict[str, Any] = {"agent_config.channels_last": False, "profile.agent_options": {},
                                "agent_config.actor_head_scale": 1.0,
                                "agent_config.network.conv_stride": 1, "agent_config.network.max_pool": True,
                                "device": "cpu", "env_config.reward": "paper", "env_config.lane_edges": "raw",
                                "env_config.lane_centre": "nearest", "env_config.train_episode": "chunk",
                                "env_config.view": "recorded", "env_config.steering": "image",
                                "profile.closed_loop_test": False}
#: Verdicts of a cell that do not make the stores disagree.
AGREEING = ("identical", "agree", "untestable")
ABSENT = "(absent)"


@dataclass(frozen=True)
class Estimate:
    """A cell's statistic over seeds with its 95 % bootstrap interval (None, None below 2 seeds)."""

    value: float
    low: float | None
    high: float | None
    seeds: int

    @classmethod
    def of(cls, per_seed: Sequence[float], statistic: Callable[[Sequence[float]], float]) -> Estimate | None:
        if not per_seed:
            return None
        low, high = stats.seed_interval(per_seed, statistic)
        return cls(float(statistic(per_seed)), low, high, len(per_seed))

    def contains(self, x: float) -> bool:
        return self.low is not None and self.high is not None and self.low <= x <= self.high

    def __str__(self) -> str:
        interval = f" [{self.low:.2f}, {self.high:.2f}]" if self.low is not None else ""
        return f"{self.value:.2f}{interval} ({self.seeds} seeds)"


def agreement(a: Estimate | None, b: Estimate | None, identical: bool) -> str:
    """The verdict of one cell from the two stores' estimates (see the module docstring)."""
    if a is None or b is None:
        return "only in B" if a is None else "only in A"
    if identical:
        return "identical"
    if a.low is None or b.low is None:
        return "agree" if a.value == b.value else "untestable"
    return "agree" if a.contains(b.value) and b.contains(a.value) else "differ"


@dataclass(frozen=True)
class CellComparison:
    table: str  # "Table 1" or "Table 2"
    env: str
    agent: str
    a: Estimate | None
    b: Estimate | None
    verdict: str


@dataclass(frozen=True)
class RunPair:
    """One run of each store with the same (env, agent, seed)."""

    a: RunData
    b: RunData

    @property
    def label(self) -> str:
        return f"{env_label(self.a.key.env)} × {display_name(self.a.key.agent)} seed {self.a.key.seed}"

    @property
    def same_episodes(self) -> int:
        """How many leading training episodes have the same reward in both."""
        n = 0
        for x, y in zip(self.a.rewards, self.b.rewards):
            if x != y:
                break
            n += 1
        return n

    @property
    def train_identical(self) -> bool:
        return self.a.rewards == self.b.rewards

    @property
    def test_identical(self) -> bool:
        return _test_episode(self.a.test) == _test_episode(self.b.test)

    @property
    def bitwise(self) -> bool:
        return self.a.status == self.b.status and self.train_identical and self.test_identical

    def config_differences(self) -> tuple[dict[str, tuple[Any, Any]], dict[str, tuple[Any, Any]]]:
        """(differing fields, differing fields of :data:`EXPECTED`): dotted field → (value in A, value in B)."""
        fa, fb = flatten(self.a.config), flatten(self.b.config)

        def in_effect(fields: dict[str, Any], k: str) -> Any:  # a field added later reads as the old code had it
            return fields.get(k, ADDED_LATER.get(k, ABSENT))

        differ = {k: (fa.get(k, ABSENT), fb.get(k, ABSENT)) for k in sorted(fa.keys() | fb.keys())
                  if in_effect(fa, k) != in_effect(fb, k)}
        expected = {k: v for k, v in differ.items() if any(fnmatch(k, p) for p in EXPECTED)}
        return {k: v for k, v in differ.items() if k not in expected}, expected


def _test_episode(test: Mapping[str, Any] | None) -> tuple[Any, Any] | None:
    return None if test is None else (test.get("reward"), test.get("step_rewards"))


def flatten(config: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config as dotted field → value (lists and empty dicts are values)."""
    out: dict[str, Any] = {}
    for k, v in config.items():
        if isinstance(v, Mapping) and v:
            out.update(flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@dataclass(frozen=True)
class Comparison:
    """Everything :func:`markdown` writes."""

    names: tuple[str, str]
    grids: tuple[Grid, Grid]
    cells: list[CellComparison]
    pairs: list[RunPair]
    only: tuple[list[RunData], list[RunData]]  # runs of A that B lacks, and of B that A lacks

    @property
    def agrees(self) -> bool:
        """Every cell identical, agreeing or untestable, and no cell in one store only."""
        return all(c.verdict in AGREEING for c in self.cells)


def _per_run(grid: Grid) -> dict[tuple[str, str, int], RunData]:
    return {(r.key.env, r.key.agent, r.key.seed): r for r in grid.runs}


def compare_grids(a: Grid, b: Grid, names: tuple[str, str] = ("A", "B")) -> Comparison:
    """Compare the cells and the runs of two grids (runs paired by env, agent and seed; presets may differ)."""
    runs_a, runs_b = _per_run(a), _per_run(b)
    pairs = [RunPair(runs_a[k], runs_b[k]) for k in sorted(runs_a.keys() & runs_b.keys())]
    only = ([runs_a[k] for k in sorted(runs_a.keys() - runs_b.keys())],
            [runs_b[k] for k in sorted(runs_b.keys() - runs_a.keys())])
    pair_of = {(p.a.key.env, p.a.key.agent, p.a.key.seed): p for p in pairs}
    envs = list(dict.fromkeys(a.envs + b.envs))
    agents = [x for x in AGENTS if x in a.agents or x in b.agents]
    agents += sorted((set(a.agents) | set(b.agents)) - set(agents))

    def test_rewards(grid: Grid, env: str, agent: str) -> list[float]:
        return [float(r.test["reward"]) for r in grid.finished(env, agent) if r.test]

    tables = (("Table 1", Grid.per_seed_final, stats.iqm, "train_identical"),
              ("Table 2", test_rewards, stats.mean, "test_identical"))
    cells = []
    for table, per_seed, statistic, same in tables:
        for env in envs:
            for agent in agents:
                seeds_a = [r.key.seed for r in a.finished(env, agent)]
                identical = (seeds_a == [r.key.seed for r in b.finished(env, agent)]
                             and all(getattr(pair_of[(env, agent, s)], same) for s in seeds_a))
                ea = Estimate.of(per_seed(a, env, agent), statistic)
                eb = ea if identical else Estimate.of(per_seed(b, env, agent), statistic)  # the same data: one bootstrap
                if ea is None and eb is None:
                    continue
                cells.append(CellComparison(table, env, agent, ea, eb, agreement(ea, eb, identical)))
    return Comparison(names, (a, b), cells, pairs, only)


# ------------------------------------------------------------------ markdown
def _value(value: Any, width: int = 60) -> str:
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True, default=str)
    text = text.replace("|", "\\|")
    return f"`{text[:width]}…`" if len(text) > width else f"`{text}`"


def _runs(labels: list[str], total: int) -> str:
    if len(labels) == total and total > 3:
        return f"all {total}"
    return f"{len(labels)}: " + ", ".join(labels[:3]) + (f", … ({len(labels) - 3} more)" if len(labels) > 3 else "")


def _field_table(diffs: list[tuple[RunPair, dict[str, tuple[Any, Any]]]], total: int, names: tuple[str, str]) -> list[str]:
    grouped: dict[tuple[str, str, str], list[str]] = {}
    for pair, fields in diffs:
        for field, (x, y) in fields.items():
            grouped.setdefault((field, _value(x), _value(y)), []).append(pair.label)
    if not grouped:
        return ["None.", ""]
    rows = [f"| `{field}` | {x} | {y} | {_runs(labels, total)} |" for (field, x, y), labels in grouped.items()]
    return [f"| field | {names[0]} | {names[1]} | runs |", "|---|---|---|---|", *rows, ""]


def _store_line(name: str, grid: Grid) -> str:
    f = grid.facts()
    return (f"- **{name}**: {f['runs']} runs ({f['finished']} finished, {f['failed']} failed or damaged); profile "
            f"{', '.join(f['profiles'])}; preset {', '.join(f['presets']) or '—'}; seeds {f['seeds']}; revision(s) "
            f"{', '.join(f['revisions'])}")


def markdown(c: Comparison) -> str:
    """The comparison as a markdown page."""
    (na, nb), (ga, gb) = c.names, c.grids
    configs = [(p, *p.config_differences()) for p in c.pairs]
    differing = [(p, d) for p, d, _ in configs if d]
    expected = [(p, e) for p, _, e in configs if e]
    bitwise = [p for p in c.pairs if p.bitwise]

    def counts(table: str) -> str:
        verdicts = [x.verdict for x in c.cells if x.table == table]
        found = ", ".join(f"{verdicts.count(v)} {v}" for v in dict.fromkeys(
            ("identical", "agree", "differ", "untestable", "only in A", "only in B")) if verdicts.count(v))
        return f"{table}: {found or 'no cells'} (of {len(verdicts)} cells)"

    lines = [f"# Result stores compared: {na} and {nb}", "",
             _store_line("A", ga) + f" — `{na}`", _store_line("B", gb) + f" — `{nb}`", "",
             f"A cell *agrees* when each store's statistic lies inside the other's 95 % percentile-bootstrap interval "
             f"over seeds (Table 1: the IQM of the per-seed means of the last {ga.window} training episodes; Table 2: the "
             "mean of the per-seed test rewards); *identical* when every seed's run is bitwise the same in what the "
             "table reads; *untestable* with fewer than 2 seeds on a side. Runs are paired by env, agent and seed.", "",
             f"**Summary.** {'The stores agree.' if c.agrees else 'The stores disagree.'} {counts('Table 1')}; "
             f"{counts('Table 2')}. Runs: {len(c.pairs)} paired, {len(bitwise)} bitwise identical; "
             f"{len(differing)} differ in config (beyond the expected fields); {len(c.only[0])} only in A, "
             f"{len(c.only[1])} only in B.", ""]
    for table in ("Table 1", "Table 2"):
        lines += [f"## {table}", "", "| env | agent | A | B | verdict |", "|---|---|---|---|---|"]
        lines += [f"| {env_label(x.env)} | {display_name(x.agent)} | {x.a or '—'} | {x.b or '—'} | "
                  f"{x.verdict if x.verdict in AGREEING else f'**{x.verdict}**'} |" for x in c.cells if x.table == table]
        lines.append("")
    lines += ["## Runs that differ in config", "", *_field_table(differing, len(c.pairs), c.names)]
    lines += ["### Fields expected to differ (not counted above)", "",
              "The revision, package versions and paths (`bench/compare.py` EXPECTED); a package version can still move "
              "floats.", "", *_field_table(expected, len(c.pairs), c.names)]
    lines += ["## Runs that are not bitwise identical", ""]
    others = [p for p in c.pairs if not p.bitwise]
    if others:
        lines += ["| run | status A / B | training rewards | test episode |", "|---|---|---|---|"]
        for p in others:
            n = p.same_episodes
            train = ("identical" if p.train_identical else f"first {n} of {len(p.a.rewards)} / {len(p.b.rewards)} "
                     "episodes identical" + (f", then {p.a.rewards[n]:g} vs {p.b.rewards[n]:g}"
                                             if n < min(len(p.a.rewards), len(p.b.rewards)) else ""))
            lines.append(f"| {p.label} | {p.a.status} / {p.b.status} | {train} | "
                         f"{'identical' if p.test_identical else 'differs'} |")
    else:
        lines.append("None: every paired run is bitwise identical." if c.pairs else "No run is in both stores.")
    lines.append("")
    for name, runs in zip(("A", "B"), c.only):
        if runs:
            lines += [f"Runs only in {name}: " + "; ".join(str(r.key) for r in runs) + ".", ""]
    return "\n".join(lines)


def compare_stores(a: str | Path, b: str | Path, preset: str | None = None) -> Comparison:
    """Load both stores (the learners of ``preset``, see :func:`~videodrive.bench.tables.load_grid`; B with A's
    window) and compare them."""
    grid_a = load_grid(ResultStore(a), preset=preset)
    grid_b = load_grid(ResultStore(b), grid_a.window, preset)
    for root, grid in ((a, grid_a), (b, grid_b)):
        if not grid.runs:
            raise VideoDriveError(f"no runs in the result store {root}; give the directory of a result store")
    return compare_grids(grid_a, grid_b, (str(a), str(b)))


__all__ = ["ADDED_LATER", "EXPECTED", "Comparison", "Estimate", "agreement", "compare_grids", "compare_stores", "markdown"]
