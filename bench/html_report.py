"""The benchmark as one page a person looks at: ``reports/index.html`` (and ``reports/perception.html``).

:func:`write_html_report` is the last step of :func:`videodrive.bench.reports.write_reports`: from the same
:class:`~videodrive.bench.tables.Grid` it writes

* ``index.html`` — Tables 1 and 2, and Table 3 when the store has it, and the two driving tables
  (:mod:`videodrive.bench.driving_tables`; each sortable by a header click, the best cell of each row marked: the
  highest mean, the highest driving score in a driving table), Figure 5 and
  one learning-curve panel per env with every learner (mean over seeds, band lowest–highest seed) and the
  random and intelligent agents' means as reference lines, the §7 claims as verdict lines (on the reward and on
  the driving score) with their evidence folded in ``<details>``, for each video env the test episode of the best
  learner and of the intelligent agent replayed side by side (:mod:`videodrive.bench.replay`), each captioned
  with how far it got, why it stopped and its driving numbers, and the run facts;
* ``perception.html`` — ``perception.md`` (``videodrive perceive --evaluate``) with its contact sheets;
* ``media/`` — the curve panels (PNG) and the replayed videos, referenced by relative paths.

The pages are Jinja2 templates (``bench/templates/``) with their style and script inline: nothing is fetched
from a network or a server, so they open from the file system offline. Everything on them is a function of the
result store (no time stamps, no absolute paths), and the media are encoded on one thread with fixed options
(:mod:`videodrive.bench.web_video`). The same store gives the same pages, curve panels and videos, byte for byte, on
one machine.
"""

from __future__ import annotations

import csv
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.agents import IntelligentAgent, display_name
from videodrive.bench import closed_loop_tables as cl
from videodrive.bench import driving_tables as dt
from videodrive.bench import replay
from videodrive.bench.paper import page_data as paper_page_data
from videodrive.bench.slices import machine_speed_summary
from videodrive.bench.store import ResultStore, slug
from videodrive.bench.claims import claims
from videodrive.bench.tables import (BASELINES, MISSING, Grid, RunData, env_label, generalisation_envs,
                                     plot_learning_curves, table3_rows, video_frame_counts)
from videodrive.envs.errors import VideoDriveError

#: The subfolder of the reports directory that holds the page's media.
MEDIA = "media"
#: File-name prefixes of what this module writes into ``media/`` (anything else there is left alone).
MEDIA_PREFIXES = ("curves-", "replay-")


# ---------------------------------------------------------------- tables
@dataclass
class Cell:
    """One table cell: its text lines, the number it sorts by (None: missing) and whether it is its row's best."""

    lines: list[str]
    value: float | None = None
    best: bool = False


@dataclass
class TableView:
    key: str
    title: str
    intro: str
    columns: list[str]
    rows: list[list[Cell]]


def mark_best(row: Sequence[Cell]) -> None:
    """Mark the cell(s) with the highest value of ``row`` (ties all marked)."""
    values = [c.value for c in row if c.value is not None]
    if values:
        top = max(values)
        for c in row:
            c.best = c.value is not None and c.value == top


def table_records(path: Path) -> dict[tuple[str, str], dict[str, str]]:
    """The cells of a table's CSV (``table1.csv``, ``table2.csv``: one record a cell) by (env label, agent name)."""
    if not path.is_file():
        return {}
    with open(path, newline="") as fh:
        return {(rec["env"], rec["agent"]): rec for rec in csv.DictReader(fh) if rec.get("agent")}


def number(record: dict[str, str] | None, key: str) -> float | None:
    """A record's number (None when the record or its value is missing)."""
    value = (record or {}).get(key) or ""
    return float(value) if value else None


def table_view(grid: Grid, out: Path, key: str, title: str, intro: str, frames: bool,
               rows_of: dict[str, str] | None = None, first: str = "env") -> TableView:
    """A table as its CSV (written just before by :mod:`~videodrive.bench.tables`) has it: the same numbers,
    with the value each cell sorts by (the mean) and its row's best cell marked. ``rows_of``: the envs it has
    rows for and each row's name (default: every env, by its label); ``first``: the first column's title."""
    records = table_records(out / f"{key}.csv")
    rows = []
    for env, row_name in (rows_of or {env: env_label(env) for env in grid.envs}).items():
        cells = []
        for agent in grid.agents:
            rec = records.get((env_label(env), display_name(agent)))
            mean, std, iqm = number(rec, "mean"), number(rec, "std"), number(rec, "iqm")
            if mean is None or std is None:
                cells.append(Cell([MISSING]))
                continue
            lines = [f"{mean:.2f} ± {std:.2f}"]
            if iqm is not None:
                low, high = number(rec, "iqm_ci_low"), number(rec, "iqm_ci_high")
                lines.append(f"IQM {iqm:.2f}" + (f" [{low:.2f}, {high:.2f}]" if low is not None and high is not None else ""))
            cells.append(Cell(lines, mean))
        mark_best(cells)
        head = [Cell([row_name])]
        if frames:
            counts = video_frame_counts(grid, env)
            head.append(Cell(["/".join(map(str, counts)) or "n/a"], float(counts[-1]) if counts else None))
        rows.append(head + cells)
    columns = [first] + (["frames"] if frames else []) + [display_name(a) for a in grid.agents]
    return TableView(key, title, intro, columns, rows)


def driving_views(grid: Grid) -> list[TableView]:
    """The two driving tables (:mod:`videodrive.bench.driving_tables`), their cells as the markdown has them, each
    sorting by its mean driving score, the highest of a row marked."""
    test_rows, train_rows = [], []
    for env in grid.envs:
        head, u = [Cell([dt.row_label(grid, env)])], dt.unit(grid, env)
        tested, trained = [], []
        for agent in grid.agents:
            cell, train = dt.driving_cell(grid, env, agent), dt.training_cell(grid, env, agent)
            tested.append(Cell(cell.lines(u), cell.driving_score.mean) if cell else Cell([MISSING]))
            trained.append(Cell(train.lines(), train.driving_score.mean) if train else Cell([MISSING]))
        mark_best(tested)
        mark_best(trained)
        test_rows.append(head + tested)
        train_rows.append(list(head) + trained)
    columns = ["env"] + [display_name(a) for a in grid.agents]
    return [
        TableView("driving_test", "Driving on the test episode: route completion and driving score",
                  "The test episode (whole video, fixed initialisation; a simulator's fixed-seed episode) scored by how "
                  "far and how well it drove: RC the route completion (the share of the road ahead it covered), DS "
                  "the driving score in [0, 1], each mean ± std over seeds with the IQM over seeds and its 95 % "
                  "bootstrap interval; then the advance per step (frames, or metres in a simulator) and the "
                  "infractions per 1,000 frames (metres) advanced, the advance a mean over seeds and the infractions "
                  "pooled over them. ★: the row's highest mean driving "
                  f"score. — : no finished run, or {dt.NO_TEST_METRICS.replace('`', '')}.", columns, test_rows),
        TableView("driving_train", "Driving in training: driving score and route completion over the last episodes",
                  f"Each seed's mean driving score (DS) and route completion (RC) over its last {grid.window} "
                  "training episodes, then mean ± std over seeds and the IQM over seeds with its 95 % bootstrap "
                  f"interval. ★: the row's highest mean driving score. — : no finished run, or {dt.NO_TRAIN_METRICS}.",
                  columns, train_rows),
    ]


def closed_loop_views(grid: Grid) -> list[TableView]:
    """The open-loop gap (:mod:`videodrive.bench.closed_loop_tables`) when the store has closed-loop tests: its cells
    as the markdown has them, each sorting by its mean driving score, the highest of a row marked."""
    if not cl.applies(grid):
        return []
    rows = []
    for scenario, agent, cells in cl.rows(grid):
        row = [Cell(cl.cell_lines(cells[col]), cl.cell_mean(cells[col], "DS")) for col, _ in cl.COLUMNS]
        mark_best(row)
        rows.append([Cell([scenario]), Cell([display_name(agent)])] + row)
    return [TableView("closed_loop", cl.TITLE, cl.intro(grid).replace("`", "") + " ★: the row's highest mean driving "
                      "score.", ["scenario", "agent"] + [col for col, _ in cl.COLUMNS], rows)]


def table_views(grid: Grid, out: Path) -> list[TableView]:
    """Tables 1 and 2, Table 3 when the store holds collections that hold a clip out, the driving tables and the
    open-loop gap when the store has closed-loop tests."""
    table3 = [] if not generalisation_envs(grid) else [
        table_view(grid, out, "table3", "Table 3: test reward per 100 frames on an unseen clip",
                   "Trained on every clip of a collection but one, tested on that held-out clip whole with the fixed "
                   "initialisation: test reward per 100 frames of the clip (so clips of different lengths compare), "
                   "mean ± std over seeds, and below it the IQM over seeds with its 95 % bootstrap interval; frames: "
                   "the held-out clip's frame count.", frames=True, rows_of=table3_rows(grid), first="held-out clip")]
    return [
        table_view(grid, out, "table1", "Table 1: training reward over the last episodes",
                   f"Training reward over the last {grid.window} episodes of every seed pooled: mean ± std, and below "
                   "it the IQM of the per-seed means with its 95 % bootstrap interval over seeds.", frames=False),
        table_view(grid, out, "table2", "Table 2: test reward over the whole video",
                   "Total reward of the test episode over the whole video with the fixed initialisation, mean ± std "
                   "over seeds; frames: the video's frame count (n/a: a simulator, whose test is one fixed-seed "
                   "episode).", frames=True),
    ] + table3 + driving_views(grid) + closed_loop_views(grid)


# ---------------------------------------------------------------- curves
@dataclass
class Panel:
    env: str
    image: str  # relative to the reports directory


def curve_panels(grid: Grid, out: Path) -> list[Panel]:
    """One PNG per env: every learner's rolling-mean training reward (mean over seeds, band lowest–highest seed)
    and the baselines' mean training reward as horizontal reference lines."""
    import matplotlib  # deferred: matplotlib's start-up, paid only when figures are drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {a: (plt.get_cmap("tab10")(k % 10), "-") for k, a in enumerate(a for a in grid.agents if a not in BASELINES)}
    panels = []
    for env in grid.envs:
        fig, ax = plt.subplots(figsize=(5.2, 3.3))
        plot_learning_curves(ax, grid, env, colours)
        ax.set_title(env_label(env), fontsize=10)
        ax.set_xlabel("episode", fontsize=8)
        ax.set_ylabel(f"reward, rolling mean of {grid.window}", fontsize=8)
        ax.tick_params(labelsize=7)
        if ax.lines:
            ax.legend(fontsize=6, loc="best", ncol=2)
        else:
            ax.text(0.5, 0.5, "no finished run", ha="center", va="center", transform=ax.transAxes)
        fig.tight_layout()
        name = f"{MEDIA}/curves-{slug(env)}.png"
        (out / MEDIA).mkdir(parents=True, exist_ok=True)
        fig.savefig(out / name, dpi=90, metadata={"Software": None})
        plt.close(fig)
        panels.append(Panel(env_label(env), name))
    return panels


# ---------------------------------------------------------------- claims
@dataclass
class ClaimView:
    """A claim as the page shows it: its verdict on ``basis`` and, for the paper's claims, on the driving score."""

    claim: str
    verdict: str
    test: str
    lines: list[str]
    basis: str = "the reward"
    driving_verdict: str | None = None
    driving_test: str = ""
    driving_lines: list[str] = field(default_factory=list)


def claim_views(grid: Grid) -> list[ClaimView]:
    """The claims as the page shows them: evidence lines without their markdown (list dashes, code backticks)."""
    bare = lambda lines: [line.removeprefix("- ").replace("`", "") for line in lines]  # noqa: E731
    return [ClaimView(v.claim, v.verdict, v.test, bare(v.lines), v.basis, v.driving_verdict,
                      v.driving_test.replace("`", ""), bare(v.driving_lines)) for v in claims(grid)]


# ---------------------------------------------------------------- driving
@dataclass
class Side:
    """One of the two videos of a clip: whose episode, and the video or why there is none."""

    title: str
    video: str | None = None  # relative to the reports directory
    mime: str = ""
    caption: str = ""
    outcome: str = ""  # how far the episode got, why it stopped, its driving numbers (driving_tables.episode_outcome)
    note: str = ""  # what is missing or wrong, shown instead of (or under) the video
    ok: bool = True  # False: the note is a problem (a missing video, a diverged replay)


@dataclass
class ClipView:
    env: str
    sides: list[Side] = field(default_factory=list)
    #: The best learner's test episode in both views: as the store's env drew it (its side above) and from the other
    #: view (a camera riding with the agent for a recorded-view store, the recorded camera for an agent-view one).
    views: list[Side] = field(default_factory=list)
    note: str = ""
    driving: list[str] = field(default_factory=list)  # each shown agent's test driving numbers over seeds


def median_run(runs: Sequence[RunData]) -> RunData:
    """The run whose test reward is the (lower) median of ``runs`` (the lowest seed among equals)."""
    ranked = sorted(runs, key=lambda r: (float(r.test["reward"]), r.key.seed))
    return ranked[(len(ranked) - 1) // 2]


def is_video_env(grid: Grid, env: str) -> bool:
    """Whether ``env`` plays a video (its test episodes record the video's frame count)."""
    return any(r.test and "video_frames" in r.test for a in grid.agents for r in grid.finished(env, a))


def best_learner(grid: Grid, env: str) -> str | None:
    """The learner with the highest mean test reward on ``env`` (None when no learner has a test episode)."""
    scored = [(float(np.mean([r.test["reward"] for r in tested])), a) for a in grid.agents if a not in BASELINES
              for tested in [[r for r in grid.finished(env, a) if r.test]] if tested]
    return max(scored, key=lambda s: (s[0], -grid.agents.index(s[1])))[1] if scored else None


#: What each of VideoDrive-v0's views shows, for a caption.
VIEW_TITLES = {"recorded": "as the recorded camera saw it", "agent": "from a camera riding with the agent"}


def run_view(run: RunData) -> str:
    """The view the run's env was played in (VideoDrive-v0's ``view`` key; a store made before the key: recorded)."""
    return str((run.config.get("env_config") or {}).get("view", "recorded"))


def replay_side(run: RunData, title: str, out: Path, cache_dir: str | os.PathLike[str] | None,
                data: Path | None, view: str | None = None) -> Side:
    """Replay ``run``'s test episode into ``media/`` (see :func:`videodrive.bench.replay.replay_test_episode`),
    drawn in its env's own view or in ``view``."""
    side = Side(f"{title}, seed {run.key.seed}: test reward {float(run.test['reward']):.2f}")
    spec = run.config.get("env_spec", run.key.env)
    if "step_actions" not in run.test:
        side.note, side.ok = "This store has no stored actions: rerun with a newer videodrive.", False
        return side
    source = replay.clip_source(spec, data)
    if source is None:
        missing = replay.missing_clips(spec, data)
        what = f"The clip {missing[0]} is" if len(missing) == 1 else f"The clips {', '.join(missing)} are"
        side.note, side.ok = (f"{what} not on this machine: put {'it' if len(missing) == 1 else 'them'} in the data "
                              "folder's videos/ ($VIDEODRIVE_DATA) and run `videodrive report` again."), False
        return side
    stem = out / MEDIA / f"replay-{slug(run.key.env)}-{run.key.agent}-seed-{run.key.seed}{f'-{view}-view' if view else ''}"
    try:
        rep = replay.replay_test_episode(source, run.config.get("env_config", {}), run.test, stem, cache_dir, data=data,
                                         view=view)
    except (VideoDriveError, OSError, ValueError) as exc:
        side.note, side.ok = f"The replay failed: {type(exc).__name__}: {_first_line(exc)}", False
        return side
    side.video, side.mime = f"{MEDIA}/{rep.path.name}", rep.mime
    shown = "every step" if rep.shown == rep.steps else f"the first {rep.shown} of {rep.steps} steps"
    side.caption = f"{shown} at {rep.fps} steps/s; replayed from the {rep.steps} stored actions"
    if not rep.matches:
        side.note, side.ok = f"The replay diverged from the stored episode at {rep.detail}.", False
    else:
        side.note = f"Replayed rewards equal the stored ones (total {rep.reward:.2f})."
    return side


def clip_views(grid: Grid, out: Path, cache_dir: str | os.PathLike[str] | None = None) -> list[ClipView]:
    """For each video env: the median-seed test episode of the best learner (by test reward) and of the intelligent
    agent, each captioned with how far it got and why it stopped, and both agents' driving numbers over seeds."""
    data = replay.data_folder()
    views = []
    for env in grid.envs:
        if not is_video_env(grid, env):
            continue
        view = ClipView(env_label(env))
        learner = best_learner(grid, env)
        for agent, what in ((learner, "best learner"), (IntelligentAgent.name, "intelligent agent")):
            tested = [r for r in grid.finished(env, agent) if r.test] if agent else []
            if not tested:
                view.sides.append(Side(f"{what}: {display_name(agent) if agent else 'none'}",
                                       note=f"No finished test episode of the {what} on this env.", ok=False))
                continue
            run = median_run(tested)
            side = replay_side(run, f"{display_name(agent)} ({what})", out, cache_dir, data)
            side.outcome = f"Test episode: {dt.episode_outcome(run.test, run.test_driving)}."
            view.sides.append(side)
            if agent == learner:
                view.views = both_views(run, side, out, cache_dir, data)
            view.driving.append(f"{display_name(agent)} ({what}): {dt.cell_summary(dt.driving_cell(grid, env, agent))}")
        views.append(view)
    return views


def both_views(run: RunData, side: Side, out: Path, cache_dir: str | os.PathLike[str] | None,
               data: Path | None) -> list[Side]:
    """``run``'s test episode in both of VideoDrive-v0's views: ``side`` (its replay in the run's own view) and the
    same episode drawn in the other view, each titled by its view."""
    own = run_view(run)
    other = next(v for v in VIEW_TITLES if v != own)
    first = Side("", side.video, side.mime, side.caption, note=side.note, ok=side.ok)
    second = replay_side(run, "", out, cache_dir, data, view=other)
    for shown, view in ((first, own), (second, other)):
        shown.title = f"{display_name(run.key.agent)}, seed {run.key.seed}, {VIEW_TITLES[view]}"
    return [first, second]


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or ["no message"])[0]


# ---------------------------------------------------------------- facts
def strip_paths(value: Any) -> Any:
    """A stored config with every path reduced to its file name (the page names no machine's folders)."""
    if isinstance(value, dict):
        return {k: strip_paths(v) for k, v in value.items()}
    if isinstance(value, list):
        return [strip_paths(v) for v in value]
    return Path(value).name if isinstance(value, str) and os.sep in value else value


def describe_perception(perception: Any) -> str:
    """One line for a perception config: ``objects yolo (model.onnx), lanes hough, depth ground-plane``."""
    if not isinstance(perception, dict):
        return str(perception if perception is not None else "auto")
    parts = []
    for part, spec in strip_paths(perception).items():
        if isinstance(spec, dict):
            extra = ", ".join(str(v) for k, v in spec.items() if k != "name")
            parts.append(f"{part} {spec.get('name', '?')}" + (f" ({extra})" if extra else ""))
        else:
            parts.append(f"{part} {spec}")
    return ", ".join(parts)


def store_name(store: ResultStore) -> str:
    """The store as the command named it when that was a relative path, else its folder name."""
    return store.root.as_posix() if not store.root.is_absolute() else store.root.name


def run_facts(grid: Grid, store: ResultStore) -> list[tuple[str, str]]:
    """(what, value) rows: the store, profile, preset, seeds, episodes, runs, wall time, revisions, package
    versions and the perception used per env."""
    f = grid.facts()
    episodes = sorted({str(r.config.get("episodes", "?")) for r in grid.runs})
    versions: dict[str, set[str]] = {}
    for r in grid.runs:
        for name, version in (r.config.get("versions") or {}).items():
            versions.setdefault(name, set()).add(str(version))
    rows = [("result store", store_name(store)), ("profile", ", ".join(f["profiles"])),
            ("preset", ", ".join(f["presets"]) or MISSING), ("seeds", ", ".join(map(str, f["seeds"]))),
            ("training episodes per run", ", ".join(episodes)), ("Table 1 window", f"last {f['window']} episodes"),
            ("runs", f"{f['runs']} ({f['finished']} finished, {f['failed']} failed)"),
            *([("machine speed", speeds)] if (speeds := machine_speed_summary(grid.slices)) else []),
            ("wall time", f"{f['wall_s'] / 3600:.2f} h summed over the runs"),
            ("code revision", ", ".join(f["revisions"]))]
    rows += [(f"version of {name}", ", ".join(sorted(v))) for name, v in sorted(versions.items())]
    for env in grid.envs:
        perceptions = sorted({describe_perception(r.config.get("env_config", {}).get("perception"))
                              for r in grid.runs if r.key.env == env and "perception" in r.config.get("env_config", {})})
        if perceptions:
            rows.append((f"perception of {env_label(env)}", "; ".join(perceptions)))
    return rows


def failed_runs(grid: Grid) -> list[str]:
    """Each failed run and the last line of its traceback (the whole one is in its status.json)."""
    return [f"{r.key}: {((r.error or '').strip().splitlines() or ['no message'])[-1]}" for r in grid.failed()]


# ---------------------------------------------------------------- perception page
#: A markdown link (not an image) to a PNG under perception/: the contact sheets of ``perception.md``.
SHEET_LINK = re.compile(r"(?<!!)\[([^\]]+)\]\((perception/[^)\s]+\.png)\)")


def perception_page_data(out: Path) -> dict[str, Any]:
    """The perception page: ``perception.md`` as HTML and its contact sheets, or a note that there is none."""
    import markdown  # deferred (with markupsafe, jinja2): paid only when the page is written
    from markupsafe import Markup

    md = out / "perception.md"
    if not md.is_file():
        return {"body": None, "sheets": []}
    text = md.read_text()
    sheets = [{"title": t, "src": src} for t, src in dict.fromkeys(SHEET_LINK.findall(text)) if (out / src).is_file()]
    return {"body": Markup(markdown.markdown(text, extensions=["tables"])), "sheets": sheets}


# ---------------------------------------------------------------- writing
def templates():
    """The Jinja2 environment of ``bench/templates`` (autoescaped: names in the store are text, never markup)."""
    import jinja2

    return jinja2.Environment(loader=jinja2.PackageLoader("videodrive.bench", "templates"),
                              autoescape=jinja2.select_autoescape(default=True, default_for_string=True),
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                              undefined=jinja2.StrictUndefined)


def write_html_report(grid: Grid, store: ResultStore, out: str | os.PathLike[str],
                      cache_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """``index.html``, ``perception.html`` and their media from ``grid`` into ``out``; returns the paths written.
    Media of an earlier report that this one does not write any more are removed."""
    out = Path(out)
    (out / MEDIA).mkdir(parents=True, exist_ok=True)
    before = {p for p in (out / MEDIA).iterdir() if p.name.startswith(MEDIA_PREFIXES)}
    panels = curve_panels(grid, out)
    clips = clip_views(grid, out, cache_dir)
    media = [out / p.image for p in panels] + list(dict.fromkeys(out / s.video for c in clips for s in c.sides + c.views if s.video))
    for stale in before - set(media):
        stale.unlink()
    env = templates()
    index = out / "index.html"
    index.write_text(env.get_template("index.html.j2").render(
        title="videodrive benchmark", tables=table_views(grid, out),
        figure5="figure5.png" if (out / "figure5.png").is_file() else None, panels=panels, claims=claim_views(grid),
        clips=clips, facts=run_facts(grid, store), failed=failed_runs(grid), paper=paper_page_data(grid)))
    perception = out / "perception.html"
    perception.write_text(env.get_template("perception.html.j2").render(title="videodrive perception",
                                                                        **perception_page_data(out)))
    return [index, perception] + media


__all__ = ["write_html_report", "table_views", "clip_views", "run_facts", "mark_best"]
