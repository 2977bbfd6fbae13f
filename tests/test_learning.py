"""Learning check: each learner's mean reward over its last 50 training episodes beats the random agent's.

Setting (measured numbers in the issue's closing note): VideoDrive-v0 on
synthetic:straight-day at w = 96, presets ``fast`` and ``lean``, seed 0, one torch thread;
the random agent's mean is over 100 training-mode episodes (reset seeds 0..99).
The CI version trains the paper's five learners with the per-learner episode
budgets below (chosen from measured learning curves, with margin); the slow
version trains every learner, the SB3 references too, for 300 episodes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import videodrive.envs  # noqa: F401
from helpers.torch_threads import torch_threads
from videodrive.agents import make_agent
from videodrive.envs.episode import play_episode
from videodrive.envs import VIDEO_DRIVE_ID

CLIP, W, SEED, PRESET = "synthetic:straight-day", 96, 0, "fast"
#: Episodes each learner trains for in the CI check.
CI_EPISODES = {"pg-ma": 200, "pg-sa": 250, "a2c-ma": 100, "a2c-sa": 100, "dueling-dqn-sa": 100}
SLOW_AGENTS = ("pg-ma", "pg-sa", "a2c-ma", "a2c-sa", "dueling-dqn-sa", "sb3-ppo", "sb3-a2c", "sb3-dqn")


@pytest.fixture(scope="module")
def env(session_cache):
    e = gym.make(VIDEO_DRIVE_ID, video=CLIP, w=W, cache_dir=session_cache).unwrapped
    yield e
    e.close()


@pytest.fixture(scope="module")
def random_mean(env) -> float:
    agent = make_agent("random", env, seed=SEED)
    return float(np.mean([play_episode(env, agent.predict, seed=k).reward for k in range(100)]))


def last50_after_training(env, name: str, episodes: int, preset: str = PRESET) -> float:
    with torch_threads(1):
        agent = make_agent(name, env, seed=SEED, preset=preset).learn(total_episodes=episodes)
    rewards = [r.reward for r in agent.training_records]
    assert len(rewards) == episodes
    return float(np.mean(rewards[-50:]))


@pytest.mark.parametrize("preset", [PRESET, "lean"])
@pytest.mark.parametrize("name", list(CI_EPISODES))
def test_learner_beats_random(env, random_mean, name, preset):
    last50 = last50_after_training(env, name, CI_EPISODES[name], preset)
    print(f"\n{name} ({preset}): last-50 mean {last50:.2f} after {CI_EPISODES[name]} episodes; random {random_mean:.2f}")
    assert last50 > random_mean, f"{name} ({preset}) after {CI_EPISODES[name]} episodes: {last50:.2f} ≤ random {random_mean:.2f}"


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW_AGENTS)
def test_learner_beats_random_full(env, random_mean, name):
    last50 = last50_after_training(env, name, 300)
    print(f"\n{name}: last-50 mean {last50:.2f} after 300 episodes; random {random_mean:.2f}")
    assert last50 > random_mean, f"{name} after 300 episodes: {last50:.2f} ≤ random {random_mean:.2f}"
