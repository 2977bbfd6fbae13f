"""The highway-env adapters on highway-env's public ``step``: fixed-seed episodes as they were before.

The adapters' ``step`` used to call highway-env's private ``_simulate``, ``_reward`` and ``_is_truncated``; it
now calls ``AbstractEnv.step``. The episodes below were recorded with the former ``step`` (highway-env 1.12.2),
so that this change — or a new highway-env version under the pin in pyproject.toml — shows when it changes an
episode: each case plays a fixed action sequence from ``reset(seed)`` and keeps the step count, the sums of both
rewards, the termination and the distance driven.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import videodrive.envs  # noqa: F401
from videodrive.envs.highway import HIGHWAY_META_ID, TORCS_OVAL_ID


def play(env_id: str, seed: int, config: dict, coast: bool = False) -> tuple[int, float, float, str, float]:
    """(steps, Σ paper reward, Σ native reward, termination, distance) of one episode of a fixed action sequence.

    The actions: accelerate straight every 4th step and a seeded random action otherwise, or, with ``coast``,
    coast straight on (to the time limit).
    """
    env = gym.make(env_id, w=64, **config)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    steps, paper, native = 0, 0.0, 0.0
    while True:
        action = np.array([1, 1]) if coast else rng.integers(0, 3, size=2) if steps % 4 else np.array([2, 1])
        _, _, terminated, truncated, info = env.step(action)
        steps += 1
        paper += info["rewards"]["paper"]
        native += info["rewards"]["native"]
        if terminated or truncated:
            env.close()
            return steps, paper, native, info["termination"], info["distance"]


#: (env id, seed, config, coast) -> the episode the former step gave.
EPISODES = [
    ((TORCS_OVAL_ID, 0, {}, False), (6, 3.024474779487037, 3.0171872165624247, "off_road", 12.332485293391663)),
    ((TORCS_OVAL_ID, 7, {}, False), (29, 15.316005415451862, 13.446487307628933, "off_road", 76.5497237616501)),
    ((TORCS_OVAL_ID, 1, {"reward": "native", "other_vehicles": 2}, False),
     (29, 11.60515349852562, 13.354757687176575, "off_road", 65.402682669621)),
    ((HIGHWAY_META_ID, 0, {}, False), (24, 22.268603828851816, 20.692403894427834, "collision", 657.2291309711059)),
    ((HIGHWAY_META_ID, 7, {}, False), (3, 3.0532289258504446, 2.2793542947697802, "collision", 86.49844858421747)),
    ((TORCS_OVAL_ID, 1, {"duration": 4}, True), (20, 20.0, 20.0, "end_of_episode", 40.000000000000114)),
    ((HIGHWAY_META_ID, 0, {"duration": 4}, True), (4, 3.9999999999999996, 3.466666666666667, "end_of_episode", 100.0)),
]


@pytest.mark.parametrize("case, before", EPISODES, ids=[f"{c[0].split('/')[1]}-seed{c[1]}-{c[2]}" for c, _ in EPISODES])
def test_fixed_seed_episodes_are_those_of_the_former_step(case, before):
    assert play(*case) == before  # exactly: the same floating-point operations in the same order


@pytest.mark.parametrize("env_id", [TORCS_OVAL_ID, HIGHWAY_META_ID])
def test_the_action_config_names_the_built_action_type_and_its_space(env_id):
    env = gym.make(env_id, w=64)
    u = env.unwrapped
    assert u.config["action"] == {"type": type(u.action_type).__name__, "space": str(u.action_space)}
    assert u.action_space == u.action_type.space()
    env.close()
