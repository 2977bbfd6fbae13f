"""The cached neighbour search gives highway-env's own answer, and HighwayMeta-v0 plays the same episodes with it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from highway_env.road.road import Road

from helpers.highway_reference import PlainRoadMeta
import videodrive.envs  # noqa: F401
from videodrive.envs.highway import HIGHWAY_META_ID
from videodrive.envs.highway.neighbours import NeighbourCacheRoad

CONFIG = {"duration": 20, "vehicles_count": 10}  # the default and paper-fast profiles' HighwayMeta-v0


def vehicle_states(env) -> list[tuple]:
    return [(v.position.tobytes(), v.speed, v.heading, v.lane_index, v.target_lane_index, v.crashed)
            for v in env.road.vehicles]


def play(env, seed: int, steps: int) -> list[tuple]:
    """Every step's observation, reward, ends and vehicles' states on random paired meta-actions."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    trace = []
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(rng.integers(0, 3, 2))
        trace.append((obs["map"].tobytes(), obs["scalars"].tobytes(), reward, terminated, truncated, vehicle_states(env)))
        if terminated or truncated:
            env.reset()
    return trace


def test_highway_meta_uses_the_cached_road():
    env = gym.make(HIGHWAY_META_ID, **CONFIG).unwrapped
    env.reset(seed=0)
    assert isinstance(env.road, NeighbourCacheRoad)
    assert all(v.road is env.road for v in env.road.vehicles)
    plain = PlainRoadMeta(CONFIG)
    assert type(plain.road) is Road


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_same_episodes_bit_for_bit(seed):
    """Observations, rewards, ends and every vehicle's position, speed, heading and lanes, step by step, over
    several episodes (collisions and lane changes included), against highway-env's own road."""
    cached = play(gym.make(HIGHWAY_META_ID, **CONFIG).unwrapped, seed, 120)
    plain = play(PlainRoadMeta(CONFIG), seed, 120)
    assert cached == plain
    assert sum(step[3] or step[4] for step in plain) >= 2  # the trace spans resets


def test_the_same_neighbours_on_every_lane():
    """For every vehicle and every lane (its own, the others, and the default ``None``), at states along an
    episode, the preceding and following vehicles are highway-env's."""
    env = gym.make(HIGHWAY_META_ID, **CONFIG).unwrapped
    env.reset(seed=3)
    network = env.road.network
    lanes = [(a, b, i) for a, to in network.graph.items() for b, group in to.items() for i in range(len(group))]
    rng = np.random.default_rng(3)
    checked = found = 0
    for _ in range(25):
        _, _, terminated, truncated, _ = env.step(rng.integers(0, 3, 2))
        if terminated or truncated:
            env.reset()
        for vehicle in env.road.vehicles:
            for lane_index in [None, *lanes]:
                answer = env.road.neighbour_vehicles(vehicle, lane_index)
                assert answer == Road.neighbour_vehicles(env.road, vehicle, lane_index)
                assert answer == env.road.neighbour_vehicles(vehicle, lane_index)  # asked again: from the cache
                checked += 1
                found += sum(v is not None for v in answer)
    assert checked > 1000 and found > checked  # most searches find a vehicle ahead or behind


def test_a_vehicle_moved_between_steps_is_measured_again():
    """A projection is kept for a position, not for a vehicle: one moved outside ``Road.step`` (as a user's
    code may do) is projected afresh."""
    env = gym.make(HIGHWAY_META_ID, **CONFIG).unwrapped
    env.reset(seed=4)
    ego, road = env.vehicle, env.road
    ahead, _ = road.neighbour_vehicles(ego)
    assert ahead is not None
    ego.position[:] = ahead.position + np.array([5.0, 0.0])  # jump past the vehicle ahead, in place
    assert road.neighbour_vehicles(ego) == Road.neighbour_vehicles(road, ego)
    assert road.neighbour_vehicles(ego)[1] is ahead


def test_connected_lanes_search_is_highway_envs():
    env = gym.make(HIGHWAY_META_ID, **CONFIG, neighbour_vehicles_connected_lanes=True).unwrapped
    env.reset(seed=5)
    assert env.road.neighbour_vehicles_connected_lanes
    for vehicle in env.road.vehicles:
        assert env.road.neighbour_vehicles(vehicle) == Road.neighbour_vehicles(env.road, vehicle)
