"""The paper's Table 1, Table 2 and Figure 5 (and Table 3), computed from the result store alone.

Nothing here runs an env or an agent: :func:`load_grid` reads the runs of a
:class:`~videodrive.bench.store.ResultStore` into a :class:`Grid`, and the functions here write, into ``reports/``
(all of a store's reports together: :func:`videodrive.bench.reports.write_reports`):

* ``table1.{md,csv,tex}`` — rows: envs (clip stem, adapter name, ``synthetic:<scenario>``); columns: agents by
  display name; cell: mean ± std of the training reward over the last ``window`` episodes pooled over seeds,
  with the IQM over seeds and its 95 % bootstrap interval (:mod:`videodrive.bench.stats`);
* ``table2.{md,csv,tex}`` — the total test reward over the whole video with the fixed initialisation (mean ±
  std over seeds), and the frames the test episode played;
* ``table3.{md,csv,tex}`` — only when the store holds clip collections that hold a clip out: the test reward per
  100 frames on the clip no training episode saw, one row per held-out clip, Table 1's statistics over seeds;
* ``figure5.png`` — one panel per env: rolling mean (``window``) of the training reward, MA vs SA for PG and
  A2C, mean over seeds with a band from the lowest to the highest seed;

The driving tables are :mod:`videodrive.bench.driving_tables`'s, the claims :mod:`videodrive.bench.claims`'s.

A cell with no finished run shows as ``—`` (never as zero); a failed run is counted and named.
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.agents import AGENTS, IntelligentAgent, RandomAgent, display_name, ma_sa_pairs
from videodrive.bench import driving_record, stats
from videodrive.bench.env_specs import env_label, parse_env_spec
from videodrive.bench.slices import read_slices
from videodrive.bench.store import NO_PRESET, ResultStore, Run, RunKey
from videodrive.envs.errors import ConfigError

# Agent columns come in the registry's order under each class's ``display_name``; the paper's learners and their
# (MA, SA) pairs are what their classes say (videodrive.agents: display_name, paper_learners, ma_sa_pairs), asked
# when a report is made, so an agent registered after this import is in it too.
#: The paper's two baselines, which the learners are compared with.
BASELINES = (RandomAgent.name, IntelligentAgent.name)
#: A claim's test is significant below this p-value.
ALPHA = 0.05
MISSING = "—"


@dataclass
class RunData:
    """What the report needs of one run."""

    key: RunKey
    status: str
    rewards: list[float]
    test: dict[str, Any] | None
    config: dict[str, Any]
    seconds: float  # wall time over all attempts (store.Run.seconds)
    error: str | None = None
    sealed: bool = False  # finished with a seal (runs finished before sealing existed have none)
    corrupt: dict[str, str] = field(default_factory=dict)  # sealed file → how it no longer matches (Run.seal_problems)
    test_driving: dict[str, Any] | None = None
    train_driving: dict[str, list[float | None]] = field(default_factory=dict)
    #: The test episode played again in the closed loop of a synthetic clip's world (test_closed_loop.json; None
    #: for a run without one): its reward, steps, … and ``driving``, the metrics the closed loop recorded.
    closed_loop_test: dict[str, Any] | None = None

    @classmethod
    def read(cls, run: Run, sidecar: Mapping[str, Any] | None = None) -> RunData:
        """The run as the report counts it. A run whose files no longer match its seal is read as failed, with
        what is wrong as its error, and none of its damaged files is read (no cell counts it). Its driving metrics
        are what the store gives of them (:mod:`videodrive.bench.driving_record`), with ``sidecar`` the store's
        replayed test metrics (:func:`~videodrive.bench.driving_record.read_sidecar`; read from the run's store
        when not given)."""
        st = run.status()
        problems = run.seal_problems()
        if problems:
            error = (f"corrupt since it finished ({'; '.join(problems.values())}): delete its directory and rerun it "
                     "with --resume")
            config = {} if "config.json" in problems else run.config()
            return cls(run.key, "failed", [], None, config, float(st.get("seconds", 0.0)), error, True, problems)
        rows, test, config = run.train_rows(), run.test(), run.config()
        if sidecar is None:
            sidecar = driving_record.read_sidecar(run.path.parents[len(run.key.relpath.parts) - 1])
        entry = sidecar.get(run.key.relpath.as_posix())
        sha = driving_record.sealed_test_sha256(st, run.path / "test.json") if entry is not None else None
        return cls(run.key, st["status"], [float(r["reward"]) for r in rows], test, config, run.seconds(),
                   st.get("error"), problems is not None,
                   test_driving=driving_record.test_driving(test, config, entry, sha),
                   train_driving=driving_record.train_driving(rows, config), closed_loop_test=run.closed_loop_test())


@dataclass
class Grid:
    """The runs of a store arranged by (env, agent), with the store-wide facts the reports state."""

    runs: list[RunData]
    window: int
    envs: list[str] = field(default_factory=list)
    agents: list[str] = field(default_factory=list)
    slices: list[dict[str, Any]] = field(default_factory=list)  # the store's slice log (videodrive.bench.slices)

    def __post_init__(self) -> None:
        order = [e for r in self.runs for e in r.config.get("profile", {}).get("envs", [])]
        rank = {e: i for i, e in enumerate(dict.fromkeys(order))}
        self.envs = sorted(dict.fromkeys(r.key.env for r in self.runs), key=lambda e: (rank.get(e, len(rank)), e))
        present = {r.key.agent for r in self.runs}
        self.agents = [a for a in AGENTS if a in present] + sorted(a for a in present if a not in AGENTS)

    def finished(self, env: str, agent: str) -> list[RunData]:
        return sorted((r for r in self.runs if r.key.env == env and r.key.agent == agent and r.status == "finished"),
                      key=lambda r: r.key.seed)

    def failed(self) -> list[RunData]:
        return [r for r in self.runs if r.status == "failed"]

    def training_rewards(self, env: str, agent: str) -> list[list[float]]:
        """Each finished seed's training rewards, episode by episode (seeds that logged no episode left out): what
        Table 1's cells, the claims and Figure 5's curves are computed from."""
        return [r.rewards for r in self.finished(env, agent) if r.rewards]

    def per_seed_final(self, env: str, agent: str) -> list[float]:
        """Each finished seed's mean training reward over its last ``window`` episodes."""
        return [float(stats.last_window(rewards, self.window).mean()) for rewards in self.training_rewards(env, agent)]

    def per_seed_auc(self, env: str, agent: str) -> list[float]:
        """Each finished seed's mean training reward over all its episodes (the area under its learning curve)."""
        return [float(np.mean(rewards)) for rewards in self.training_rewards(env, agent)]

    def facts(self) -> dict[str, Any]:
        profiles = sorted({r.config.get("profile", {}).get("name", "?") for r in self.runs})
        presets = sorted({r.key.preset for r in self.runs if r.key.preset != NO_PRESET})
        seeds = sorted({r.key.seed for r in self.runs})
        revisions = sorted({str(r.config.get("git")) for r in self.runs})
        return {
            "profiles": profiles, "presets": presets, "seeds": seeds, "runs": len(self.runs),
            "finished": sum(r.status == "finished" for r in self.runs), "failed": len(self.failed()),
            "wall_s": sum(r.seconds for r in self.runs), "revisions": revisions, "window": self.window,
        }


def load_grid(store: ResultStore, window: int | None = None, preset: str | None = None) -> Grid:
    """The runs of ``store`` for one learners' preset (and every baseline run); ``window`` defaults to the one the
    runs' profile used (50 when none says). A store with several presets needs ``preset``: results of different
    presets are never pooled into one cell."""
    sidecar = driving_record.read_sidecar(store.root)  # the replayed test metrics, read once for every run
    runs = [RunData.read(r, sidecar) for r in store.runs()]
    presets = sorted({r.key.preset for r in runs} - {NO_PRESET})
    if preset is not None and presets:  # (a store of baselines only has no preset to choose)
        if preset not in presets:
            raise ConfigError(f"the result store {store.root} has no runs of preset {preset!r}; it has {presets}")
    elif len(presets) > 1:
        raise ConfigError(f"the result store {store.root} holds runs of the presets {presets}; report one at a time "
                          "with --preset, since cells of different presets are never pooled")
    chosen = preset if preset in presets else (presets[0] if presets else NO_PRESET)
    runs = [r for r in runs if r.key.preset in (NO_PRESET, chosen)]
    if window is None:
        windows = {r.config.get("profile", {}).get("window") for r in runs} - {None}
        window = min(windows) if windows else 50
    return Grid(runs, int(window), slices=read_slices(store.root))


# ------------------------------------------------------------------ formatting
def _num(x: float | None, digits: int = 2) -> str:
    return MISSING if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}f}"


def header(grid: Grid, what: str) -> str:
    """What a table says about its runs. Only what the runs' results decide: no wall times or revisions (those
    are in ``bench.md``), so the same seeds give byte-identical tables, resumed or not, locally or on Ray."""
    f = grid.facts()
    lines = [
        f"Generated by `videodrive report` from the result store; {what}",
        f"Profile {', '.join(f['profiles'])}; preset {', '.join(f['presets']) or '—'}; seeds {f['seeds']}; "
        f"{f['finished']}/{f['runs']} runs finished, {f['failed']} failed.",
    ]
    if f["failed"]:
        lines.append("Failed runs (their cells are missing unless other seeds finished; tracebacks in their "
                     "status.json): " + "; ".join(f"{r.key} — {_last_line(r.error)}" for r in grid.failed()))
    return "\n\n".join(lines)


def _last_line(error: str | None) -> str:
    lines = (error or "").strip().splitlines()
    return lines[-1] if lines else "no message"


def write_table(out: Path, name: str, title: str, intro: str, columns: list[str], rows: list[list[str]],
                records: list[dict[str, Any]]) -> list[Path]:
    """``<name>.md`` (title, intro, table), ``<name>.csv`` (one record a cell) and ``<name>.tex`` (a tabular)."""
    out.mkdir(parents=True, exist_ok=True)
    md = out / f"{name}.md"
    table = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)] + ["| " + " | ".join(r) + " |" for r in rows]
    md.write_text(f"# {title}\n\n{intro}\n\n" + "\n".join(table) + "\n")
    path_csv = out / f"{name}.csv"
    fields = list(dict.fromkeys(k for rec in records for k in rec)) or ["env"]
    with open(path_csv, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields)
        writer.writeheader()
        writer.writerows(records)
    tex = out / f"{name}.tex"
    # Every LaTeX special character escaped (in one pass, so an inserted backslash is not escaped again), then the
    # markup this module writes itself: <br> a space, ± in math mode, — an en dash pair.
    latex = {"&": r"\&", "#": r"\#", "$": r"\$", "_": r"\_", "%": r"\%", "{": r"\{", "}": r"\}",
             "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "\\": r"\textbackslash{}",
             "<": r"\textless{}", ">": r"\textgreater{}"}

    def esc(text: str) -> str:
        text = re.sub(r"[&#$_%{}~^\\<>]", lambda m: latex[m.group()], text.replace("<br>", " "))
        return text.replace("±", r"$\pm$").replace("—", "--")

    body = [r"\begin{tabular}{l" + "c" * (len(columns) - 1) + "}", r"\hline", " & ".join(esc(c) for c in columns) + r" \\",
            r"\hline"] + [" & ".join(esc(c) for c in r) + r" \\" for r in rows] + [r"\hline", r"\end{tabular}"]
    tex.write_text(f"% {title} — generated by videodrive report\n" + "\n".join(body) + "\n")
    return [md, path_csv, tex]


# ---------------------------------------------------------------------- tables
def cell_text(s: stats.CellSummary) -> str:
    """A Table 1 (and Table 3) cell: mean ± std, and below it the IQM over seeds with its 95 % interval."""
    ci = f" [{_num(s.low)}, {_num(s.high)}]" if s.low is not None else ""
    return f"{s.mean:.2f} ± {s.std:.2f}<br>IQM {s.iqm:.2f}{ci}"


def cell_record(s: stats.CellSummary) -> dict[str, Any]:
    """A Table 1 (and Table 3) cell's CSV fields."""
    return {"seeds": s.seeds, "episodes": s.episodes, "mean": s.mean, "std": s.std, "iqm": s.iqm,
            "iqm_ci_low": s.low, "iqm_ci_high": s.high}


def table1(grid: Grid, out: Path) -> list[Path]:
    columns = ["env"] + [display_name(a) for a in grid.agents]
    rows, records = [], []
    for env in grid.envs:
        row = [env_label(env)]
        for agent in grid.agents:
            runs = grid.training_rewards(env, agent)
            if not runs:
                row.append(MISSING)
                records.append({"env": env_label(env), "agent": display_name(agent), "seeds": 0})
                continue
            s = stats.summarise_cell(runs, grid.window)
            row.append(cell_text(s))
            records.append({"env": env_label(env), "agent": display_name(agent), **cell_record(s)})
        rows.append(row)
    intro = (header(grid, "Table 1 of the paper.") + "\n\n"
             f"Each cell: mean ± std of the training reward over the last {grid.window} episodes of every seed pooled "
             "(the paper's statistic); below it the interquartile mean (IQM) of the per-seed means with its 95 % "
             "percentile-bootstrap interval over seeds (scipy.stats). — : no finished run.")
    return write_table(out, "table1", "Table 1: training reward over the last episodes", intro, columns, rows, records)


def video_frame_counts(grid: Grid, env: str) -> list[int]:
    """The frame counts of the videos ``env``'s test episodes played (sorted; [] for a simulator)."""
    return sorted({int(r.test["video_frames"]) for a in grid.agents for r in grid.finished(env, a)
                   if r.test and "video_frames" in r.test})


def table2(grid: Grid, out: Path) -> list[Path]:
    columns = ["env", "frames"] + [display_name(a) for a in grid.agents]
    rows, records = [], []
    for env in grid.envs:
        frames = video_frame_counts(grid, env)
        row = [env_label(env), "/".join(map(str, frames)) or "n/a"]
        for agent in grid.agents:
            totals = [float(r.test["reward"]) for r in grid.finished(env, agent) if r.test]
            if not totals:
                row.append(MISSING)
                continue
            std = float(np.std(totals, ddof=1)) if len(totals) > 1 else 0.0
            row.append(f"{np.mean(totals):.2f} ± {std:.2f}")
            records.append({"env": env_label(env), "agent": display_name(agent), "seeds": len(totals),
                            "video_frames": frames[0] if frames else None,
                            "test_frames": " ".join(str(int(r.test["frames"])) for r in grid.finished(env, agent) if r.test),
                            "mean": float(np.mean(totals)), "std": std,
                            "per_seed": " ".join(f"{t:.3f}" for t in totals)})
        rows.append(row)
    intro = (header(grid, "Table 2 of the paper.") + "\n\n"
             "Each cell: the total reward of one test episode over the whole video (train and unseen test chunks) with "
             "the paper's fixed initialisation (f = 0, θ = 90°, x = (l_lane + r_lane)/2), mean ± std over seeds. "
             "*frames*: the video's frame count (an episode that ends early plays fewer; table2.csv has each "
             "test episode's). For the highway adapters (n/a) the test episode is one more episode from a fixed seed. "
             "— : no finished run.")
    return write_table(out, "table2", "Table 2: test reward over the whole video", intro, columns, rows, records)


def held_out_clip(grid: Grid, env: str) -> str | None:
    """The clip a collection env holds out whole and tests on (Table 3's row), as its test episodes name it; None
    for an env that holds no clip out."""
    collection = parse_env_spec(env).collection
    if collection is None or not collection.held_out:
        return None
    played = [r.test["clip"] for a in grid.agents for r in grid.finished(env, a) if r.test and "clip" in r.test]
    return played[0] if played else collection.held_out[0]


def generalisation_envs(grid: Grid) -> list[str]:
    """The envs of Table 3: collections that hold a clip out (trained on the others, tested on it whole)."""
    return [env for env in grid.envs if held_out_clip(grid, env) is not None]


def per_seed_unseen_clip(grid: Grid, env: str, agent: str) -> list[float]:
    """Each finished seed's test reward per 100 frames of the held-out clip (total test reward ÷ the clip's frame
    count × 100; an episode that ends early loses the rest), so clips of different lengths compare. [] for an env
    that holds no clip out."""
    if held_out_clip(grid, env) is None:
        return []
    return [100.0 * float(r.test["reward"]) / int(r.test["video_frames"]) for r in grid.finished(env, agent)
            if r.test and r.test.get("video_frames")]


def table3_rows(grid: Grid) -> dict[str, str]:
    """Table 3's row name of each of its envs: the held-out clip, with the collection's label where two envs hold
    out the same clip."""
    clips = {env: held_out_clip(grid, env) for env in generalisation_envs(grid)}
    twice = {c for c in clips.values() if list(clips.values()).count(c) > 1}
    return {env: f"{c} ({env_label(env)})" if c in twice else c for env, c in clips.items()}


def table3(grid: Grid, out: Path) -> list[Path]:
    """Table 3 (not in the paper): the test reward per 100 frames on a clip no training episode saw, one row per
    held-out clip, with Table 1's statistics over seeds (:func:`cell_text`)."""
    columns = ["held-out clip", "frames"] + [display_name(a) for a in grid.agents]
    rows, records = [], []
    for env, name in table3_rows(grid).items():
        frames = video_frame_counts(grid, env)
        row = [name, "/".join(map(str, frames)) or "n/a"]
        for agent in grid.agents:
            per_seed = per_seed_unseen_clip(grid, env, agent)
            if not per_seed:
                row.append(MISSING)
                continue
            s = stats.summarise_cell([[v] for v in per_seed], 1)  # one value a seed: Table 1's statistics over seeds
            row.append(cell_text(s))
            records.append({"env": env_label(env), "clip": name, "agent": display_name(agent), "video_frames":
                            frames[0] if frames else None, **cell_record(s),
                            "per_seed": " ".join(f"{v:.3f}" for v in per_seed)})
        rows.append(row)
    intro = (header(grid, "Table 3 (not in the paper): generalisation to an unseen clip.") + "\n\n"
             "Each row: a clip collection trained on every clip but the held-out one (its training episodes never see "
             "it), then tested on the held-out clip whole with the paper's fixed initialisation. Each cell: the test "
             "reward per 100 frames of that clip (total test reward ÷ the clip's frames × 100, so clips of different "
             "lengths compare; an episode that ends early loses the rest), mean ± std over seeds; below it the IQM "
             "over seeds with its 95 % percentile-bootstrap interval. *frames*: the held-out clip's frame count. "
             "— : no finished run.")
    return write_table(out, "table3", "Table 3: test reward per 100 frames on an unseen clip", intro, columns, rows,
                       records)


@dataclass(frozen=True)
class SeedBand:
    """Rolling-mean learning curves of several seeds, cut to the shortest: their mean and lowest–highest band."""

    episodes: np.ndarray  # 1 … length
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    seeds: int


def seed_band(rewards: Sequence[Sequence[float]], window: int) -> SeedBand | None:
    """The :class:`SeedBand` of each seed's training rewards (rolling mean over ``window``); None for no seed."""
    curves = [stats.rolling_mean(r, window) for r in rewards]
    if not curves:
        return None
    length = min(len(c) for c in curves)
    stack = np.stack([c[:length] for c in curves])
    return SeedBand(np.arange(1, length + 1), stack.mean(0), stack.min(0), stack.max(0), len(curves))


#: How the baselines' reference lines are drawn in every learning-curve panel: colour, line style.
BASELINE_STYLES = {RandomAgent.name: ("0.45", "--"), IntelligentAgent.name: ("0.1", ":")}


def plot_learning_curves(ax, grid: Grid, env: str, styles: dict[str, tuple[Any, str]], band_alpha: float = 0.12) -> None:
    """One env's panel: each agent of ``styles`` (agent → colour, line style) as the mean over seeds of its
    rolling-mean training reward with a lowest–highest-seed band, and the baselines' mean training reward
    (over seeds and episodes) as horizontal reference lines."""
    for agent, (colour, style) in styles.items():
        band = seed_band(grid.training_rewards(env, agent), grid.window)
        if band is None:
            continue
        ax.plot(band.episodes, band.mean, color=colour, ls=style, lw=1.4, label=f"{display_name(agent)} ({band.seeds})")
        if band.seeds > 1:
            ax.fill_between(band.episodes, band.low, band.high, color=colour, alpha=band_alpha if style == "-" else band_alpha / 2, lw=0)
    for agent, (colour, style) in BASELINE_STYLES.items():
        means = grid.per_seed_auc(env, agent)
        if means:
            ax.axhline(float(np.mean(means)), color=colour, ls=style, lw=1.1, label=f"{display_name(agent)} mean")
    ax.set_title(env_label(env))
    ax.set_xlabel("episode")
    ax.set_ylabel(f"reward, rolling mean of {grid.window}")


def figure5(grid: Grid, out: Path) -> Path:
    import matplotlib  # deferred: matplotlib's start-up, paid only when figures are drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = ("tab:blue", "tab:red", "tab:green", "tab:purple")
    styles = {agent: (colour, style) for (ma, sa), colour in zip(ma_sa_pairs(), colours) for agent, style in ((ma, "-"), (sa, "--"))}
    n = max(1, len(grid.envs))
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3.4 * rows), squeeze=False)
    for ax, env in zip(axes.flat, grid.envs):
        plot_learning_curves(ax, grid, env, styles)
        if ax.lines:
            ax.legend(fontsize=7, loc="lower right", ncol=2)
        else:
            ax.text(0.5, 0.5, "no PG / A2C run", ha="center", va="center", transform=ax.transAxes)
    for ax in list(axes.flat)[len(grid.envs):]:
        ax.axis("off")
    fig.suptitle("Figure 5: training reward, multi-agent (solid) vs single-agent (dashed); band: lowest–highest seed; "
                 "grey: the baselines' mean", fontsize=10)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "figure5.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


__all__ = ["ALPHA", "BASELINES", "Grid", "MISSING", "RunData", "env_label", "header", "load_grid", "table1", "table2",
           "table3", "figure5", "write_table"]
