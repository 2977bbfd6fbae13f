"""The committed stores are what issue 16 asks of them, and the README quotes them as they are: `results/default`
has ≥ 300 training episodes per learner run and `results/paper-fast` the paper's 1500, every run finished and ≥ 5
seeds a cell; on every real clip of the default run PG-MA's and A2C-MA's last-50 IQM interval over seeds lies above
random's mean; each store's README block is the one `videodrive report --readme` writes."""

from __future__ import annotations

import csv
import functools
from dataclasses import asdict
from pathlib import Path

import pytest

from videodrive.agents import AGENTS, paper_learners
from videodrive.agents.presets import preset_config
from videodrive.bench import driving_tables, stats
from videodrive.bench.claims import write_claims
from videodrive.bench.closed_loop_tables import closed_loop_table
from videodrive.bench.compare import ADDED_LATER
from videodrive.bench.harness import agent_options
from videodrive.bench.profiles import load_profile
from videodrive.bench.readme import markers, results_block
from videodrive.bench.store import NO_PRESET, ResultStore
from videodrive.bench.tables import Grid, load_grid, table1, table2

REPO = Path(__file__).resolve().parents[1]
REAL_CLIPS = ("solidWhiteRight", "desert", "night")


#: The committed stores of five seeds on the five envs, with the training episodes each learner run must have, and the
#: reports folder of each.
STORES = {"default": (300, "reports"), "paper-fast": (1500, "reports/paper-fast"), "driving": (300, "reports/driving"),
          "driving-frames": (300, "reports/driving-frames")}

#: Every committed store's block: the README that quotes it, and the store's reports folder as that README sees it.
BLOCKS = {"default": ("README.md", "reports"), "paper-fast": ("README.md", "reports/paper-fast"),
          "driving": ("README.md", "reports/driving"),
          "generalise": ("results/generalise/README.md", "../../reports/generalise"),
          "closed-loop": ("results/closed-loop/README.md", "../../reports/closed-loop"),
          "closed-loop-agent-view": ("results/closed-loop-agent-view/README.md", "../../reports/closed-loop-agent-view"),
          "driving-lane": ("results/driving-lane/README.md", "../../reports/driving-lane")}


@functools.cache
def committed_grid(name: str) -> Grid:
    """results/NAME read once for the whole module (the default store is both fixtures' and 250 runs long)."""
    return load_grid(ResultStore(REPO / "results" / name))


@pytest.fixture(scope="module")
def grid():
    return committed_grid("default")


@pytest.fixture(scope="module", params=sorted(STORES))
def store(request):
    return request.param, committed_grid(request.param)


def test_the_default_store_is_what_make_bench_makes():
    """Every learner run of results/default is on the default profile's preset: the store `make bench` remakes."""
    profile = load_profile("default")
    runs = committed_grid("default").runs
    assert {r.key.preset for r in runs} - {NO_PRESET} == {profile.preset}


def test_every_learner_run_is_long_enough_and_every_cell_has_five_seeds(store):
    name, grid = store
    episodes = STORES[name][0]
    assert not grid.failed() and all(r.status == "finished" for r in grid.runs), name
    assert len(grid.envs) == 5 and grid.envs[:3] == list(REAL_CLIPS), (name, grid.envs)
    for env in grid.envs:
        for agent in grid.agents:
            runs = grid.finished(env, agent)
            assert len(runs) >= 5, f"{name}: {env} × {agent}: {len(runs)} seeds"
            if agent in paper_learners():
                assert all(len(r.rewards) >= episodes for r in runs), f"{name}: {env} × {agent}: a run under {episodes} episodes"


@pytest.mark.parametrize("clip", REAL_CLIPS)
@pytest.mark.parametrize("learner", ["pg-ma", "a2c-ma"])
def test_the_learner_ends_above_random_on_every_real_clip(grid, clip, learner):
    assert clip in grid.envs
    random_mean = stats.summarise_cell([r.rewards for r in grid.finished(clip, "random")], grid.window).mean
    cell = stats.summarise_cell([r.rewards for r in grid.finished(clip, learner)], grid.window)
    assert cell.mean > random_mean and cell.low > random_mean, (clip, learner, cell, random_mean)


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_the_readme_quotes_the_store_as_the_tool_writes_it(name):
    readme, reports = BLOCKS[name]
    begin, end = markers(name)
    block = (REPO / readme).read_text().split(begin, 1)[1].split(end, 1)[0].strip("\n")
    assert block == results_block(committed_grid(name), reports), f"run `make report` to rewrite {readme}'s {name} block"


def test_the_driving_store_is_on_the_driving_profile_and_its_block_leads_with_the_test_drive():
    """results/driving's video runs are all on the driving profile's reward, lane edges and steering, every run of
    an agent the profile gives options to has them (on every env), and its block quotes the test drive (route
    completion / driving score), not a Table 1 of another reward."""
    grid = committed_grid("driving")
    profile = load_profile("driving")
    video_runs = [r for r in grid.runs if r.key.env in REAL_CLIPS]
    assert len(video_runs) == 150
    for key, value in profile.env_config.items():
        assert {r.config["env_config"][key] for r in video_runs} == {value}, key
    options = agent_options(profile, profile.clip_agent_options)
    assert {agent for agent, given in options.items() if given} == {"pg-ma", "pg-sa", "a2c-ma", "a2c-sa"}
    for r in grid.runs:
        lean = asdict(preset_config(AGENTS[r.key.agent], "lean")) if AGENTS[r.key.agent].learns else {}
        for key, value in options[r.key.agent].items():
            expected = value if r.key.env in REAL_CLIPS else lean[key]  # the adapters keep lean's settings
            assert r.config["agent_config"].get(key, ADDED_LATER.get(f"agent_config.{key}")) == expected, (r.key, key)
    block = results_block(grid, "reports/driving")
    assert "**Test drive**" in block and "**Table 1**" not in block and "frames, not the paper's" in block


def test_the_driving_lane_store_is_complete_on_its_options_and_its_reports_are_what_it_gives(tmp_path):
    """results/driving-lane: every run of the driving-lane profile finished, each on the profile's env options, each
    learner that has the setting on its actor-head scale, and its driving tables and claims what the store gives."""
    grid = committed_grid("driving-lane")
    profile = load_profile("driving-lane")
    assert sorted(grid.envs) == sorted(REAL_CLIPS) and sorted(grid.agents) == sorted(profile.agents)
    assert len(grid.runs) == len(REAL_CLIPS) * len(profile.agents) * profile.seeds
    assert all(r.status == "finished" and r.sealed for r in grid.runs)
    for r in grid.runs:
        for key, value in profile.env_config.items():
            assert r.config["env_config"][key] == value, (r.key, key)
        if r.key.agent in ("pg-ma", "pg-sa", "a2c-ma", "a2c-sa"):
            assert r.config["agent_config"]["actor_head_scale"] == 0.01, r.key
    reports = REPO / "reports" / "driving-lane"
    for path in driving_tables.write_driving_tables(grid, tmp_path) + [write_claims(grid, tmp_path)]:
        assert path.read_bytes() == (reports / path.name).read_bytes(), f"{path.name}: run `make report`"


@pytest.mark.parametrize("name", ["closed-loop", "closed-loop-agent-view"])
def test_the_closed_loop_stores_are_complete_and_their_reports_are_what_they_give(name, tmp_path):
    """results/closed-loop and results/closed-loop-agent-view: every run of the profile finished, every run on a
    recorded synthetic clip (in the profile's view) tested in its world's closed loop too, and closed_loop.md and
    the claims are what the store gives."""
    grid = committed_grid(name)
    profile = load_profile(name)
    assert sorted(grid.envs) == sorted(profile.envs) and sorted(grid.agents) == sorted(profile.agents)
    assert len(grid.runs) == len(profile.envs) * len(profile.agents) * profile.seeds
    assert all(r.status == "finished" and r.sealed for r in grid.runs)
    view = profile.env_config.get("view", "recorded")
    for r in grid.runs:
        clip = r.key.env.startswith("synthetic:")
        assert (r.closed_loop_test is not None) == clip, r.key
        if clip:
            assert r.closed_loop_test["env_spec"] == r.key.env.replace("synthetic:", "loop:")
            assert r.config["env_config"].get("view", "recorded") == view, r.key
    reports = REPO / "reports" / name
    for path in closed_loop_table(grid, tmp_path) + [write_claims(grid, tmp_path)]:
        assert path.read_bytes() == (reports / path.name).read_bytes(), f"{path.name}: run `make report`"


def test_the_committed_reports_are_what_the_store_gives(store, tmp_path):
    """`videodrive report` regenerates the committed tables and claims from the store alone, byte for byte."""
    name, grid = store
    reports = REPO / STORES[name][1]
    written = table1(grid, tmp_path) + table2(grid, tmp_path) + [write_claims(grid, tmp_path)]
    for path in written:
        committed = reports / path.name
        assert committed.is_file(), f"{committed} is missing: run `make report`"
        assert path.read_bytes() == committed.read_bytes(), f"{committed} is not what {name}'s store gives: run `make report`"


#: Mean test route completion over the 5 seeds of results/paper-fast, desert / night, as measured from the stored
#: test episodes (frames reached ÷ the clip) before the driving metrics existed.
PAPER_FAST_ROUTE = {"PG-MA": (0.40, 0.51), "PG-SA": (0.43, 0.49), "A2C-MA": (0.40, 0.44), "A2C-SA": (0.51, 0.55),
                    "DuelingDQN-SA": (0.54, 0.42), "Random": (0.39, 0.19), "Intelligent": (1.00, 1.00)}


def test_the_committed_driving_table_gives_the_measured_route_completion():
    """reports/paper-fast/driving_test.csv, made from the store's replayed test episodes, has the route completion
    measured from those episodes' stored frames; and the intelligent agent finishes every real clip on every seed."""
    with open(REPO / "reports" / "paper-fast" / "driving_test.csv", newline="") as fh:
        cells = {(rec["env"], rec["agent"]): rec for rec in csv.DictReader(fh)}
    for agent, (desert, night) in PAPER_FAST_ROUTE.items():
        for env, expected in (("desert", desert), ("night", night)):
            assert f"{float(cells[env, agent]['rc_mean']):.2f}" == f"{expected:.2f}", (env, agent)
    for clip in REAL_CLIPS:
        assert cells[clip, "Intelligent"]["rc_per_seed"].split() == ["1.000000"] * 5
