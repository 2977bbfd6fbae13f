"""One agent contract: metadata on the classes, a toy agent added by one registry call, old checkpoints load."""

from __future__ import annotations

import csv
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import videodrive.envs  # noqa: F401
from videodrive.agents import AGENTS, display_name, load_agent, ma_sa_pairs, make_agent, paper_learners
from videodrive.agents.base import Agent
from videodrive.bench.cli import main
from videodrive.bench.store import ResultStore
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.episode import play_episode
from videodrive.envs.errors import CheckpointError, ConfigError

FIXTURES = Path(__file__).parent / "fixtures" / "checkpoints-v1"
TINY_NET = {"conv_channels": (2,), "pool_input": 4, "fc": (8,), "out_features": 4}


@pytest.fixture(scope="module")
def env(session_cache):
    return gym.make(VIDEO_DRIVE_ID, video="synthetic:straight-day", w=64, max_chunks=4, cache_dir=session_cache).unwrapped


def test_every_agent_keeps_the_contract():
    for name in AGENTS:
        cls = AGENTS[name]
        assert issubclass(cls, Agent) and cls.name == name and cls.display_name
        assert cls.Config is not None or not cls.learns  # a learner has settings; a baseline may not
    assert paper_learners() == ["pg-ma", "pg-sa", "a2c-ma", "a2c-sa", "dueling-dqn-sa"]
    assert ma_sa_pairs() == [("pg-ma", "pg-sa"), ("a2c-ma", "a2c-sa")]
    assert display_name("dueling-dqn-sa") == "DuelingDQN-SA" and display_name("not-an-agent") == "not-an-agent"


def test_a_baseline_refuses_settings(env):
    with pytest.raises(ConfigError, match="agent 'random' has no settings; got \\['lr'\\]"):
        make_agent("random", env, lr=0.1)


def test_the_episode_player_is_what_training_logs(env):
    """A baseline's training episode k is the player's episode from the run's k-th reset seed."""
    from videodrive.agents.base import episode_seed

    agent = make_agent("intelligent", env, seed=3).learn(total_episodes=3)
    for k, record in enumerate(agent.training_records):
        ep = play_episode(env, agent.predict, seed=episode_seed(3, k))
        assert (record.reward, record.length, record.frames, record.termination) == (ep.reward, ep.steps, ep.frames, ep.termination)


def test_a_toy_agent_runs_through_bench_and_report(tmp_path, session_cache):
    """Adding an agent is its own class plus one registry entry: bench and report need nothing else."""
    AGENTS.register("toy-lane-random", "helpers.toy_agent:LaneAngleRandomAgent")
    try:
        results, reports, profile = tmp_path / "results", tmp_path / "reports", tmp_path / "toy.toml"
        profile.write_text('envs = ["synthetic:straight-day"]\nagents = ["toy-lane-random", "random"]\nepisodes = 3\n'
                           'seeds = 2\nwindow = 3\nenv_config = { w = 64, max_chunks = 4 }\n')
        args = ["bench", "--profile", str(profile), "--workers", "1", "--results", str(results),
                "--reports", str(reports), "--cache-dir", str(session_cache), "--no-progress"]
        assert main(args) == 0
        runs = {(r.key.agent, r.key.seed): r for r in ResultStore(results).runs()}
        assert {a for a, _ in runs} == {"toy-lane-random", "random"}
        toy = runs["toy-lane-random", 0]
        assert toy.status()["status"] == "finished" and len(toy.train_rewards()) == 3
        assert len(toy.test()["step_actions"]) == toy.test()["steps"]
        header = (reports / "table1.md").read_text()
        assert "Toy-LaneRandom" in header and "Random" in header
        rows = list(csv.DictReader(open(reports / "table1.csv")))
        assert {row["agent"] for row in rows} == {"Toy-LaneRandom", "Random"}
        assert main(["report", "--results", str(results), "--reports", str(tmp_path / "again")]) == 0
        assert (tmp_path / "again" / "table1.md").read_text() == header
    finally:
        AGENTS.unregister("toy-lane-random")


def test_registering_a_taken_name_is_refused():
    with pytest.raises(ConfigError, match="agent 'random' is registered already"):
        AGENTS.register("random", "helpers.toy_agent:LaneAngleRandomAgent")


# ---------------------------------------------------------- checkpoints written before the contract
def test_version_1_checkpoints_still_load(env):
    """Files written by videodrive at 979b048 (tests/fixtures/checkpoints-v1/README.md says how)."""
    obs, _ = env.reset(seed=5)
    pg = load_agent("pg-ma", FIXTURES / "pg-ma.pt", env)
    assert (pg.episodes_done, pg.steps_done) == (3, 38)
    assert pg.predict(obs, deterministic=True).tolist() == [3, 0]
    sb3 = load_agent("sb3-ppo", FIXTURES / "sb3-ppo.pt", env)
    assert (sb3.episodes_done, sb3.steps_done) == (2, 57)
    assert sb3.predict(obs, deterministic=True).tolist() == [2, 3]
    rnd = load_agent("random", FIXTURES / "random.pt", env)
    assert rnd.predict(obs).tolist() == [1, 4]
    pg.learn(total_episodes=4)  # and it trains on from there
    assert pg.episodes_done == 4


def test_a_checkpoint_of_an_unknown_version_names_it(env, tmp_path):
    import torch

    data = torch.load(FIXTURES / "random.pt", weights_only=True)
    data["version"] = 7
    torch.save(data, tmp_path / "v7.pt")
    with pytest.raises(CheckpointError, match=r"checkpoint format version 7; this videodrive reads versions \[1, 2\]"):
        load_agent("random", tmp_path / "v7.pt", env)


def test_a_new_checkpoint_round_trips(env, tmp_path):
    agent = make_agent("pg-ma", env, seed=1, preset="fast", network=_net(), episodes_per_update=2).learn(total_episodes=2)
    again = load_agent("pg-ma", agent.save(tmp_path / "pg.pt"), env)
    obs, _ = env.reset(seed=0)
    assert np.array_equal(agent.predict(obs, deterministic=True), again.predict(obs, deterministic=True))
    assert (again.episodes_done, again.steps_done, again.updates_done) == (2, agent.steps_done, 1)


def _net():
    from videodrive.agents.network_config import NetworkConfig

    return NetworkConfig(**TINY_NET)
