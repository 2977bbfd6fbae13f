"""The committed store `results/default` is what issue 16 asks of the default run, and the README quotes it as it is:
≥ 300 training episodes per learner run and ≥ 5 seeds; on every real clip PG-MA's and A2C-MA's last-50 IQM interval
over seeds lies above random's mean; the README's Results block is the one `videodrive report --readme` writes."""

from __future__ import annotations

from pathlib import Path

import pytest

from videodrive.agents import paper_learners
from videodrive.bench import stats
from videodrive.bench.readme import markers, results_block
from videodrive.bench.store import ResultStore
from videodrive.bench.tables import load_grid

REPO = Path(__file__).resolve().parents[1]
REAL_CLIPS = ("solidWhiteRight", "desert", "night")


@pytest.fixture(scope="module")
def grid():
    return load_grid(ResultStore(REPO / "results" / "default"))


def test_every_learner_run_is_long_enough_and_every_cell_has_five_seeds(grid):
    assert not grid.failed()
    for env in grid.envs:
        for agent in grid.agents:
            runs = grid.finished(env, agent)
            assert len(runs) >= 5, f"{env} × {agent}: {len(runs)} seeds"
            if agent in paper_learners():
                assert all(len(r.rewards) >= 300 for r in runs), f"{env} × {agent}: a run under 300 episodes"


@pytest.mark.parametrize("clip", REAL_CLIPS)
@pytest.mark.parametrize("learner", ["pg-ma", "a2c-ma"])
def test_the_learner_ends_above_random_on_every_real_clip(grid, clip, learner):
    assert clip in grid.envs
    random_mean = stats.summarise_cell([r.rewards for r in grid.finished(clip, "random")], grid.window).mean
    cell = stats.summarise_cell([r.rewards for r in grid.finished(clip, learner)], grid.window)
    assert cell.mean > random_mean and cell.low > random_mean, (clip, learner, cell, random_mean)


def test_the_readme_quotes_the_store_as_the_tool_writes_it(grid):
    begin, end = markers("default")
    block = (REPO / "README.md").read_text().split(begin, 1)[1].split(end, 1)[0].strip("\n")
    assert block == results_block(grid, "reports"), "run `make report` to rewrite the README's Results block"
