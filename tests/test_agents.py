"""The non-learning baselines: the intelligent agent's rule, and that it beats the random agent."""

import gymnasium as gym
import numpy as np
import pytest

import videodrive.envs  # noqa: F401
from videodrive.agents import AGENTS, IntelligentAgent, RandomAgent, make_agent
from videodrive.bench.harness import SYNTHETIC_ENVS
from videodrive.envs.episode import play_episode
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.errors import ConfigError

rule = IntelligentAgent.choose_angle


@pytest.mark.parametrize(
    "x, p, q, theta_lane, expected",
    [
        (0.5, 0.2, 0.8, 60.0, 50.0),  # lane bends right
        (0.5, 0.2, 0.8, 120.0, 130.0),  # lane bends left
        (0.5, 0.2, 0.8, 90.0, 90.0),  # centred on a straight lane
        (0.3, 0.2, 0.8, 85.0, 50.0),  # left quarter (x < 0.35), lane leaning right: steer right
        (0.3, 0.2, 0.8, 95.0, 90.0),  # left quarter but the lane leans left: keep straight
        (0.7, 0.2, 0.8, 95.0, 130.0),  # right quarter (x > 0.65), lane leaning left: steer left
        (0.7, 0.2, 0.8, 85.0, 90.0),
        (0.3, 0.2, 0.8, 90.0, 90.0),  # exactly 90°: neither strict inequality holds
    ],
)
def test_intelligent_rule(x, p, q, theta_lane, expected):
    assert rule(x, p, q, theta_lane) == expected


def test_make_agent_by_name():
    assert set(AGENTS) >= {"random", "intelligent"}
    with pytest.raises(ConfigError, match="unknown agent 'pg-xx'; choose one of"):
        make_agent("pg-xx", None)


@pytest.fixture(scope="module")
def baseline_rewards(session_cache):
    """Mean training-episode reward of each baseline on each built-in clip (20 episodes)."""
    out = {}
    for spec in SYNTHETIC_ENVS:
        env = gym.make(VIDEO_DRIVE_ID, video=spec, cache_dir=session_cache)
        for name in ("random", "intelligent"):
            agent = make_agent(name, env.unwrapped, seed=0)
            rewards = [play_episode(env, agent.predict, seed=k).reward for k in range(20)]
            out[(spec, name)] = float(np.mean(rewards))
    return out


@pytest.mark.parametrize("spec", SYNTHETIC_ENVS)
def test_intelligent_beats_random(baseline_rewards, spec):
    assert baseline_rewards[(spec, "intelligent")] > baseline_rewards[(spec, "random")]


def test_random_agent_is_seeded_and_in_space(session_cache):
    env = gym.make(VIDEO_DRIVE_ID, video="synthetic:straight-day", cache_dir=session_cache).unwrapped
    obs, _ = env.reset(seed=0)
    a, b = RandomAgent(env, seed=1), RandomAgent(env, seed=1)
    acts = [a.predict(obs) for _ in range(50)]
    assert all(env.action_space.contains(x) for x in acts)
    assert all((x == b.predict(obs)).all() for x in acts)
    assert len({tuple(x) for x in acts}) > 10
