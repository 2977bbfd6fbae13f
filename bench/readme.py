"""The README's Results block, written by ``videodrive report --readme README.md`` from the same grid as the reports.

A README quotes the committed tables; copied by hand, the quote drifts from them. The block between the two
markers below is therefore the tool's: the store's facts (profile, preset, seeds, episodes, runs, run time), Table 1
in its compact form (mean ± std, one decimal; the full table with the IQM intervals is ``reports/table1.md``) and
the verdict of each §7 claim. Everything outside the markers is the author's and is left as it is::

    <!-- videodrive report: results -->
    … written by the tool …
    <!-- /videodrive report: results -->
"""

from __future__ import annotations

from pathlib import Path

from videodrive.agents import display_name
from videodrive.bench import stats
from videodrive.bench.env_specs import env_label
from videodrive.bench.store import write_atomically
from videodrive.bench.tables import MISSING, Grid, claims
from videodrive.envs.errors import ConfigError

BEGIN = "<!-- videodrive report: results -->"
END = "<!-- /videodrive report: results -->"


def results_block(grid: Grid, reports: str) -> str:
    """The block's text (without the markers): the store's facts, Table 1 compact, the claims' verdicts; links
    point into ``reports`` (the reports folder as the README sees it)."""
    f = grid.facts()
    episodes = sorted({int(r.config["episodes"]) for r in grid.runs if r.config.get("episodes") is not None})
    lines = [f"*Written by `videodrive report` from the result store: profile {', '.join(f['profiles'])}, preset "
             f"{', '.join(f['presets']) or '—'}, seeds {f['seeds']}, {'/'.join(map(str, episodes)) or '?'} training "
             f"episodes per run; {f['finished']} of {f['runs']} runs finished, {f['failed']} failed; "
             f"{f['wall_s'] / 3600:.2f} h summed over the runs.*", "",
             f"Table 1 (training reward over the last {grid.window} episodes, mean ± std of the pooled episodes of "
             f"every seed; [`{reports}/table1.md`]({reports}/table1.md) adds the IQM over seeds with its 95 % "
             "bootstrap interval):", "",
             "| env | " + " | ".join(display_name(a) for a in grid.agents) + " |",
             "|---" * (len(grid.agents) + 1) + "|"]
    for env in grid.envs:
        cells = []
        for agent in grid.agents:
            runs = [r.rewards for r in grid.finished(env, agent) if r.rewards]
            cells.append("{:.1f} ± {:.1f}".format(*stats.pooled_mean_std(runs, grid.window)) if runs else MISSING)
        lines.append(f"| {env_label(env)} | " + " | ".join(cells) + " |")
    lines += ["", f"The paper's §7 claims on this store ([`{reports}/claims.md`]({reports}/claims.md) has each test "
              "and its p-values):", ""]
    lines += [f"- {v.claim}: **{v.verdict}**" for v in claims(grid)]
    return "\n".join(lines)


def readme_ready(readme: Path) -> tuple[str, str]:
    """The text of ``readme`` before :data:`BEGIN` and after :data:`END`.

    :raises ConfigError: the file is missing, or does not hold each marker exactly once, in order.
    """
    if not readme.is_file():
        raise ConfigError(f"--readme {readme}: no such file; give the README that holds the results block")
    text = readme.read_text()
    if text.count(BEGIN) != 1 or text.count(END) != 1 or text.index(BEGIN) > text.index(END):
        raise ConfigError(f"--readme {readme}: it must hold the lines {BEGIN!r} and {END!r} once each, in that "
                          "order; put them where the tool's Results block goes")
    head, rest = text.split(BEGIN, 1)
    return head, rest.split(END, 1)[1]


def update_readme(readme: Path, grid: Grid, reports: str) -> bool:
    """Replace the block between :data:`BEGIN` and :data:`END` in ``readme`` with :func:`results_block`; True when
    the file changed. The file is replaced whole in one step, so a failure leaves it as it was.

    :raises ConfigError: as :func:`readme_ready`.
    """
    head, tail = readme_ready(readme)
    new = f"{head}{BEGIN}\n{results_block(grid, reports)}\n{END}{tail}"
    if new == readme.read_text():
        return False
    write_atomically(readme, lambda tmp: tmp.write_text(new))
    return True
