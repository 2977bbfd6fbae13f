"""The README's quoted results, written by ``videodrive report --readme README.md`` from the same grid as the reports.

A README quotes the committed tables; copied by hand, the quote drifts from them. So each store's quote is a block
of the tool's, between two markers named after the store's profile, and everything outside the markers is the
author's and is left as it is::

    <!-- videodrive report: default -->
    … written by the tool from a store of the default profile …
    <!-- /videodrive report: default -->

A block is compact, since the README is read in minutes and the reports folder holds the rest: the store's facts
(profile, preset, seeds, episodes, runs, run-seconds and, where the store logged its slices, the machine's speed at
their start; no days, which the store's own README and ``bench.md`` give), the wall time that its run-seconds
estimate on 2 and on 8 workers, its main table (mean ± std, one decimal; the full tables with the IQM intervals are in
the reports folder), links to the driving tables (the test episodes' route completion and driving score) and the
other reports, and the verdicts of each claim, on the reward and on the driving score. The main table is
the test drive's (route completion / driving score) for a store trained on a reward other than the paper's (the
``driving`` profile), whose Table 1 is on another scale; Table 3 for a store whose collections hold a clip out (the
``generalise`` profile); the open-loop gap for a store with closed-loop tests (the ``closed-loop`` profile); else
Table 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from videodrive.agents import display_name
from videodrive.bench import closed_loop_tables, driving_tables, stats
from videodrive.bench.env_specs import env_label
from videodrive.bench.machine_speed import REFERENCE_ENV
from videodrive.bench.slices import speed_of
from videodrive.bench.store import write_atomically
from videodrive.bench.claims import claims
from videodrive.bench.tables import (MISSING, Grid, generalisation_envs, per_seed_unseen_clip, table3_rows,
                                     video_frame_counts)
from videodrive.envs.config import DEFAULT_CONFIG
from videodrive.envs.errors import ConfigError

#: The reward VideoDrive-v0 trains on unless its config names another: the paper's.
PAPER_REWARD = DEFAULT_CONFIG["reward"]


def block_name(grid: Grid) -> str:
    """The name of the store's block: its profile's (``+``-joined if the store mixes profiles)."""
    return "+".join(grid.facts()["profiles"])


def markers(name: str) -> tuple[str, str]:
    """The opening and closing marker lines of the block ``name``."""
    return f"<!-- videodrive report: {name} -->", f"<!-- /videodrive report: {name} -->"


def mean_std(runs: list[list[float]], window: int) -> str:
    """``mean ± std`` to one decimal of :func:`stats.pooled_mean_std` (never ``-0.0``)."""
    return " ± ".join(f"{0.0 if abs(x) < 0.05 else x:.1f}" for x in stats.pooled_mean_std(runs, window))


#: The worker counts whose wall time the block estimates from the store's run-seconds.
ESTIMATED_WORKERS = (2, 8)


def link(reports: str, name: str, text: str | None = None) -> str:
    """A markdown link to ``reports/name``, its text the file's name (or ``text``)."""
    return f"[{text or f'`{name}`'}]({reports}/{name})"


def table1_lines(grid: Grid, reports: str) -> list[str]:
    lines = [f"**Table 1**, training reward over the last {grid.window} episodes, mean ± std "
             f"({link(reports, 'table1.md')}: the IQM over seeds, its 95 % interval):", "",
             "| env | " + " | ".join(display_name(a) for a in grid.agents) + " |",
             "|---" * (len(grid.agents) + 1) + "|"]
    for env in grid.envs:
        cells = []
        for agent in grid.agents:
            runs = grid.training_rewards(env, agent)
            cells.append(mean_std(runs, grid.window) if runs else MISSING)
        lines.append(f"| {env_label(env)} | " + " | ".join(cells) + " |")
    return lines


def table3_lines(grid: Grid, reports: str) -> list[str]:
    lines = ["**Table 3**, test reward per 100 frames of the held-out clip, mean ± std over seeds "
             f"({link(reports, 'table3.md')}: the IQM, its 95 % interval):", "",
             "| held-out clip | frames | " + " | ".join(display_name(a) for a in grid.agents) + " |",
             "|---" * (len(grid.agents) + 2) + "|"]
    for env, name in table3_rows(grid).items():
        cells = []
        for agent in grid.agents:
            per_seed = [[v] for v in per_seed_unseen_clip(grid, env, agent)]  # one value a seed, as in Table 3
            cells.append(mean_std(per_seed, 1) if per_seed else MISSING)
        frames = "/".join(map(str, video_frame_counts(grid, env))) or "n/a"
        lines.append(f"| {name} | {frames} | " + " | ".join(cells) + " |")
    return lines


def mean_pair(metrics: Sequence[driving_tables.Metric | None]) -> str:
    """The metrics' means joined by `` / `` to two decimals (``0.40 / 0.31``), — for one without a value."""
    return " / ".join(MISSING if m is None or m.mean is None else f"{m.mean:.2f}" for m in metrics)


def driving_lines(grid: Grid, reports: str) -> list[str]:
    """The test episodes' route completion / driving score, mean over seeds (``0.40 / 0.31``; — where the store
    cannot give one), or one line saying that no test episode of the store has them. A store with held-out clips
    names each row by its held-out clip, as Table 3 does."""
    cells = {(env, agent): driving_tables.driving_cell(grid, env, agent) for env in grid.envs for agent in grid.agents}
    test_link = link(reports, "driving_test.md")
    if all(c is None or c.empty for c in cells.values()):
        return [f"Test route completion and driving score ({test_link}): {MISSING}, {driving_tables.NO_TEST_METRICS}."]
    pair = lambda c: mean_pair((c.route_completion, c.driving_score))  # noqa: E731
    held_out = table3_rows(grid) if generalisation_envs(grid) else {}
    lines = [f"**Test drive**, route completion / driving score in [0, 1], mean over seeds ({test_link} adds the "
             f"spread, speed and infractions; {link(reports, 'driving_train.md')} the training episodes'):", "",
             f"| {'held-out clip' if held_out else 'env'} | " + " | ".join(display_name(a) for a in grid.agents) + " |",
             "|---" * (len(grid.agents) + 1) + "|"]
    for env in grid.envs:
        row = [MISSING if (c := cells[env, agent]) is None or c.empty else pair(c) for agent in grid.agents]
        lines.append(f"| {held_out.get(env) or env_label(env)} | " + " | ".join(row) + " |")
    return lines


def closed_loop_lines(grid: Grid, reports: str) -> list[str]:
    """The open-loop gap (:mod:`~videodrive.bench.closed_loop_tables`) compact: per scenario and agent, the test route
    completion / driving score, mean over seeds, on the recorded clip, of the same policies in its closed loop, and
    of policies trained in the closed loop."""
    pair = lambda cell: mean_pair((cell["RC"], cell["DS"]))  # noqa: E731
    lines = [f"**The open-loop gap**, test route completion / driving score in [0, 1], mean over seeds "
             f"({link(reports, 'closed_loop.md')} adds the test reward, the spread and the IQM intervals):", "",
             "| scenario | agent | " + " | ".join(col for col, _ in closed_loop_tables.COLUMNS) + " |",
             "|---" * (len(closed_loop_tables.COLUMNS) + 2) + "|"]
    for scenario, agent, cells in closed_loop_tables.rows(grid):
        lines.append(f"| {scenario} | {display_name(agent)} | "
                     + " | ".join(pair(cells[col]) for col, _ in closed_loop_tables.COLUMNS) + " |")
    return lines


def claim_line(v) -> str:
    """A claim's verdicts: ``- <claim>: **reproduced** on the reward, **inconclusive** on the driving score``."""
    driving = f", **{v.driving_verdict}** on the driving score" if v.driving_verdict else ""
    return f"- {v.claim}: **{v.verdict}** on {v.basis}{driving}"


def hours(seconds: float) -> str:
    return f"{seconds / 3600:.2f} h"


def facts_line(grid: Grid) -> str:
    """The store's facts in one line: what it ran, how long its runs took, the machine's speed at the slices' start
    (no days: the store's README and ``bench.md`` give them), and the wall time those run-seconds estimate on
    :data:`ESTIMATED_WORKERS` workers (their sum / N + the slowest run)."""
    f = grid.facts()
    episodes = sorted({int(r.config["episodes"]) for r in grid.runs if r.config.get("episodes") is not None})
    speeds = [v for s in grid.slices if (v := speed_of(s, "speed_start")) is not None]
    values = (f"{min(speeds):.1f}" if len(set(f"{v:.1f}" for v in speeds)) == 1
              else f"{min(speeds):.1f}–{max(speeds):.1f}") if speeds else ""
    machine = (f"; the machine at its slices' start: {REFERENCE_ENV}, random actions, {values} steps/s"
               if speeds else "")
    slowest = max((r.seconds for r in grid.runs), default=0.0)
    estimate = ", ".join(f"≈ {hours(f['wall_s'] / n + slowest)} on {n}" for n in ESTIMATED_WORKERS)
    return (f"*By `videodrive report` from the store: profile {', '.join(f['profiles'])}, preset "
            f"{', '.join(f['presets']) or '—'}, seeds {f['seeds']}, {'/'.join(map(str, episodes)) or '?'} training "
            f"episodes a run; {f['finished']} of {f['runs']} runs finished, {f['failed']} failed; "
            f"{hours(f['wall_s'])} summed over the runs{machine}. Wall time estimated from the run-seconds "
            f"(sum / N + the slowest run, {hours(slowest)}): {estimate} workers.*")


def other_rewards(grid: Grid) -> list[str]:
    """The VideoDrive-v0 rewards other than the paper's that the store's runs were trained on (their config's
    ``env_config.reward``; the adapters' runs have none), sorted; empty for a store on the paper's reward."""
    rewards = {r.config.get("env_config", {}).get("reward") for r in grid.runs}
    return sorted(str(name) for name in rewards - {None, PAPER_REWARD})


def results_block(grid: Grid, reports: str) -> str:
    """The block's text (without the markers): the store's facts, its main table compact, links to the test and
    training episodes' driving tables and the other reports, the claims' verdicts; links point into ``reports`` (the
    reports folder as the README sees it). :func:`driving_lines` is the driving table in the same compact form, for
    a page that quotes it; the block links it instead, to stay short."""
    lines = [facts_line(grid), ""]
    if closed_loop_tables.applies(grid):
        lines += closed_loop_lines(grid, reports)
        lines += ["", f"Also {link(reports, 'table1.md')}, {link(reports, 'driving_test.md')}, "
                  f"{link(reports, 'index.html', 'the page')}. Claims ({link(reports, 'claims.md')}):", ""]
    elif other_rewards(grid):
        lines += driving_lines(grid, reports)
        lines += ["", f"Reward ({', '.join(other_rewards(grid))}, not the paper's): {link(reports, 'table1.md')}, "
                  f"{link(reports, 'table2.md')}, {link(reports, 'index.html', 'the page')}. "
                  f"Claims ({link(reports, 'claims.md')}):", ""]
    else:
        lines += table3_lines(grid, reports) if generalisation_envs(grid) else table1_lines(grid, reports)
        lines += ["", f"Driving: {link(reports, 'driving_test.md')} (test route completion, driving score), "
                  f"{link(reports, 'driving_train.md')}; also {link(reports, 'table2.md')}, "
                  f"{link(reports, 'index.html', 'the page')}. Claims ({link(reports, 'claims.md')}):", ""]
    lines += [claim_line(v) for v in claims(grid)]
    return "\n".join(lines)


def readme_ready(readme: Path, name: str) -> tuple[str, str]:
    """The text of ``readme`` before and after the block ``name``.

    :raises ConfigError: the file is missing, or does not hold each of the block's markers exactly once, in order.
    """
    if not readme.is_file():
        raise ConfigError(f"--readme {readme}: no such file; give the README that holds the results block")
    begin, end = markers(name)
    text = readme.read_text()
    if text.count(begin) != 1 or text.count(end) != 1 or text.index(begin) > text.index(end):
        raise ConfigError(f"--readme {readme}: it must hold the lines {begin!r} and {end!r} once each, in that "
                          f"order; put them where the {name} store's results go")
    head, rest = text.split(begin, 1)
    return head, rest.split(end, 1)[1]


def update_readme(readme: Path, grid: Grid, reports: str) -> bool:
    """Replace the store's block in ``readme`` (:func:`block_name`) with :func:`results_block`; True when the file
    changed. The file is replaced whole in one step, so a failure leaves it as it was.

    :raises ConfigError: as :func:`readme_ready`.
    """
    name = block_name(grid)
    head, tail = readme_ready(readme, name)
    begin, end = markers(name)
    new = f"{head}{begin}\n{results_block(grid, reports)}\n{end}{tail}"
    if new == readme.read_text():
        return False
    write_atomically(readme, lambda tmp: tmp.write_text(new))
    return True
