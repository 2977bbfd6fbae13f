"""The open-loop gap in the bench: ``loop:<scenario>`` env specs, the profile's ``closed_loop_test`` (a policy trained
on a recorded synthetic clip tested again in the closed loop of its world), ``closed_loop.md`` and its claim."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest

from videodrive.bench import cli, closed_loop_tables
from videodrive.bench.claims import claims
from videodrive.bench.compare import ADDED_LATER
from videodrive.bench.env_factory import make_env
from videodrive.bench.env_specs import parse_env_spec, parse_collection
from videodrive.bench.harness import plan
from videodrive.bench.profiles import load_profile
from videodrive.bench.store import NO_PRESET, ResultStore, RunKey
from videodrive.bench.tables import Grid, RunData
from videodrive.envs.errors import ConfigError
from videodrive.envs.loop.env import SynthLoopEnv

CLAIM = "A policy learned on recorded video drives when the world answers"


def test_a_loop_spec_names_the_closed_loop_of_a_scenario():
    spec = parse_env_spec("loop:curved-night")
    assert (spec.kind, spec.scenario, spec.label) == ("loop", "curved-night", "loop:curved-night")
    assert parse_env_spec("synthetic:curved-night").scenario == "curved-night"
    assert parse_env_spec("desert").scenario is None
    env = make_env("loop:curved-night", "test", w=64, max_chunks=2)
    assert isinstance(env.unwrapped, SynthLoopEnv)
    assert env.unwrapped.config["scenario"] == "curved-night" and env.unwrapped.config["mode"] == "test"
    with pytest.raises(ConfigError, match="loop:curved-day.*which is not a clip"):
        parse_collection("clips:synthetic:straight-day,loop:curved-day")


def test_the_profile_plans_a_closed_loop_test_for_the_clip_runs_only():
    profile = load_profile("closed-loop").with_overrides(
        seeds=1, agents=["pg-ma"], env_config={"w": 64, "reward": "frames", "lane_edges": "steady", "max_chunks": 4})
    specs, _ = plan(profile)
    by_env = {s.key.env: s for s in specs}
    assert sorted(by_env) == sorted(profile.envs) and len(specs) == 6
    for scenario in ("straight-day", "curved-day", "curved-night"):
        clip, loop = by_env[f"synthetic:{scenario}"], by_env[f"loop:{scenario}"]
        assert clip.closed_loop == f"loop:{scenario}" and loop.closed_loop is None
        # the closed loop plays the MDP the clip is played with: the keys it shares, not VideoDrive-v0's own
        assert clip.closed_loop_config == loop.env_config == {"w": 64, "reward": "frames", "max_chunks": 4}
    assert all(s.closed_loop is None for s in plan(profile.with_overrides(closed_loop_test=False))[0])


def test_an_unknown_scenario_or_a_bad_loop_value_is_refused_before_anything_runs():
    profile = load_profile("closed-loop")
    with pytest.raises(ConfigError, match=re.escape("config scenario='desert' is invalid: it must be one of")):
        plan(profile.with_overrides(envs=["loop:desert"]))
    with pytest.raises(ConfigError, match=re.escape("config traffic='sometimes' is invalid")):
        plan(profile.with_overrides(adapter_config={"SynthLoop-v0": {"traffic": "sometimes"}}))


@pytest.fixture(scope="module")
def closed_loop_store(tmp_path_factory):
    """A small closed-loop grid: one scenario, the clip and its loop, PG-MA and both baselines, 2 seeds."""
    root = tmp_path_factory.mktemp("closed-loop")
    results, reports, profile = root / "results", root / "reports", root / "small-loop.toml"
    profile.write_text('envs = ["synthetic:straight-day", "loop:straight-day"]\nagents = ["pg-ma"]\n'
                       "closed_loop_test = true\nwindow = 2\nenv_config = { w = 64, max_chunks = 4 }\n")
    code = cli.main(["bench", "--profile", str(profile), "--envs", "synthetic:straight-day", "loop:straight-day",
                     "--agents", "pg-ma", "random", "intelligent", "--seeds", "2", "--episodes", "2", "--preset", "fast",
                     "--results", str(results), "--reports", str(reports), "--no-progress"])
    assert code == 0
    return ResultStore(results), reports


def test_the_clip_runs_record_a_sealed_closed_loop_test_episode(closed_loop_store):
    store, _ = closed_loop_store
    runs = list(store.runs())
    assert len(runs) == 12
    for run in runs:
        closed = run.closed_loop_test()
        if run.key.env == "loop:straight-day":
            assert closed is None
            continue
        assert closed is not None and closed["driving"]["route_completion"] is not None
        assert "test_closed_loop.json" in run.status()["files"]  # sealed with the rest
        # played in the closed loop of the clip's world, with the MDP keys the clip was played with
        assert closed["env_spec"] == "loop:straight-day" and closed["env_config"] == {"w": 64, "max_chunks": 4}
    clip_run = next(r for r in runs if r.key.env == "synthetic:straight-day")
    path = clip_run.path / "test_closed_loop.json"
    path.write_text(path.read_text().replace('"reward"', '"reward" ', 1))
    assert "test_closed_loop.json" in clip_run.seal_problems()


def test_the_closed_loop_table_and_claim_read_the_records(closed_loop_store):
    store, reports = closed_loop_store
    table = (reports / "closed_loop.md").read_text()
    assert "| scenario | agent | open loop | clip → closed loop | closed loop |" in table
    assert "(closed_loop.md)" in (reports / "bench.md").read_text()
    assert "The open-loop gap: recorded clip → closed loop" in (reports / "index.html").read_text()
    rows = {r["agent"]: r for r in csv.DictReader(open(reports / "closed_loop.csv"))}
    assert sorted(rows) == ["Intelligent", "PG-MA", "Random"]
    for agent in ("pg-ma", "random"):
        clip = sorted((r for r in store.runs() if r.key.env == "synthetic:straight-day" and r.key.agent == agent),
                      key=lambda r: r.key.seed)
        loop = sorted((r for r in store.runs() if r.key.env == "loop:straight-day" and r.key.agent == agent),
                      key=lambda r: r.key.seed)
        row = rows["PG-MA" if agent == "pg-ma" else "Random"]
        per_seed = lambda field: [float(v) for v in row[field].split()]  # noqa: E731
        assert per_seed("clip_to_loop_route_completion_per_seed") == pytest.approx(
            [r.closed_loop_test()["driving"]["route_completion"] for r in clip], abs=1e-6)
        assert per_seed("open_reward_per_seed") == pytest.approx([r.test()["reward"] for r in clip], abs=1e-6)
        assert per_seed("loop_driving_score_per_seed") == pytest.approx(
            [r.test()["driving"]["driving_score"] for r in loop], abs=1e-6)
    claim = (reports / "claims.md").read_text()
    assert f"## {CLAIM}: **" in claim and "straight-day: PG-MA closed loop vs recorded clip" in claim


def _grid(open_rc: list[float], closed_rc: list[float]) -> Grid:
    """PG-MA on curved-day: each seed's test route completion on the recorded clip and in its closed loop."""
    runs = []
    for seed, (o, c) in enumerate(zip(open_rc, closed_rc)):
        test = {"reward": 10.0 * o, "driving": {"route_completion": o, "driving_score": o}}
        closed = {"reward": 10.0 * c, "driving": {"route_completion": c, "driving_score": c}}
        runs.append(RunData(RunKey("synthetic:curved-day", "pg-ma", "lean", seed), "finished", [1.0], test, {}, 1.0,
                            test_driving={**test["driving"], "source": "recorded"}, closed_loop_test=closed))
        runs.append(RunData(RunKey("synthetic:curved-day", "random", NO_PRESET, seed), "finished", [0.5],
                            {"reward": 1.0}, {}, 1.0))
    return Grid(runs, window=1)


def _verdict(grid: Grid):
    (verdict,) = [v for v in claims(grid) if v.claim == CLAIM]
    return verdict


def test_the_claim_holds_when_the_closed_loop_drives_as_far_and_fails_when_it_falls_short():
    rng = np.random.default_rng(0)
    far = list(0.9 + rng.uniform(0, 0.05, 5))
    holds = _verdict(_grid(far, [v + 0.02 for v in far]))
    assert holds.verdict == "reproduced" and holds.driving_verdict == "reproduced", holds.lines
    short = _verdict(_grid(far, list(0.3 + rng.uniform(0, 0.05, 5))))
    assert short.verdict == "not reproduced" and short.driving_verdict == "not reproduced", short.lines
    assert "curved-day: PG-MA closed loop vs recorded clip" in short.lines[0]


def test_no_drop_is_not_enough_when_the_policies_do_not_drive():
    """As far in the closed loop as on the clip, but not far on either: the claim that the policy drives fails."""
    rng = np.random.default_rng(1)
    low = list(0.4 + rng.uniform(0, 0.05, 5))
    v = _verdict(_grid(low, [x + 0.01 for x in low]))
    assert v.verdict == "not reproduced" and v.driving_verdict == "not reproduced", v.lines


def test_a_store_without_closed_loop_tests_has_no_such_claim_or_table():
    grid = _grid([0.9] * 3, [0.9] * 3)
    assert closed_loop_tables.applies(grid)
    for r in grid.runs:
        r.closed_loop_test = None
    assert not closed_loop_tables.applies(grid) and not [v for v in claims(grid) if v.claim == CLAIM]


def test_a_record_of_a_store_made_before_the_key_compares_as_without_it():
    assert ADDED_LATER["profile.closed_loop_test"] is False
    assert json.loads(json.dumps(load_profile("default").to_dict()))["closed_loop_test"] is False
