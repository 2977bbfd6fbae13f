"""The pruned closest-lane lookup gives highway-env's own answer, tie for tie, on TorcsOval's road."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from highway_env.road.road import RoadNetwork

import videodrive.envs  # noqa: F401
from videodrive.envs.highway import TORCS_OVAL_ID
from videodrive.envs.highway.lane_lookup import PrunedRoadNetwork, box_distance, lane_box


@pytest.fixture(scope="module")
def network():
    env = gym.make(TORCS_OVAL_ID).unwrapped
    env.reset(seed=0)
    yield env.road.network
    env.close()


def lanes(network):
    return [lane for to in network.graph.values() for group in to.values() for lane in group]


def highway_env_answer(network, position, heading):
    return RoadNetwork.get_closest_lane_index(network, position, heading)


def test_torcs_oval_uses_the_pruned_lookup(network):
    assert isinstance(network, PrunedRoadNetwork)
    assert all(lane_box(lane) is not None for lane in lanes(network))  # every lane of the oval is bounded


def test_the_same_lane_as_highway_env_near_and_far_from_the_road(network):
    """Points on and beside every lane (where lanes compete), at and past their ends (where consecutive lanes
    meet and tie), and anywhere round the track; with and without a heading."""
    rng = np.random.default_rng(0)
    points = []
    for lane in lanes(network):
        for s in (0.0, lane.length, -1.0, lane.length + 1.0, *rng.uniform(0, lane.length, 20)):
            for lateral in (0.0, lane.width_at(s) / 2, -lane.width_at(s) / 2, *rng.uniform(-8, 8, 3)):
                points.append(lane.position(s, lateral))
    lo, hi = np.min(points, axis=0) - 30, np.max(points, axis=0) + 30
    points += list(lo + (hi - lo) * rng.random((2000, 2)))
    ties = 0
    for k, p in enumerate(points):
        heading = None if k % 3 == 0 else float(rng.uniform(-np.pi, np.pi))
        expected = highway_env_answer(network, p, heading)
        assert network.get_closest_lane_index(p, heading) == expected, (p, heading)
        d = [lane.distance_with_heading(p, heading) for lane in lanes(network)]
        ties += sum(x == min(d) for x in d) > 1
    assert ties > 0  # the points include exact ties, where the first lane in the network's order must win


def test_a_lane_bound_never_exceeds_its_distance(network):
    rng = np.random.default_rng(1)
    boxes = np.array([lane_box(lane) for lane in lanes(network)])
    for p in rng.uniform(-60, 160, (500, 2)):
        bounds = box_distance(p, boxes)
        assert all(b <= lane.distance(p) + 1e-9 for b, lane in zip(bounds, lanes(network)))


def test_non_finite_input_gets_highway_env_answer(network):
    for p, h in ((np.array([np.nan, 1.0]), 0.0), (np.array([10.0, 5.0]), float("nan"))):
        assert network.get_closest_lane_index(p, h) == highway_env_answer(network, p, h)


def test_a_lane_added_later_is_looked_up(network):
    from highway_env.road.lane import StraightLane

    pruned = PrunedRoadNetwork.of(network)
    far = np.array([1000.0, 1000.0])
    pruned.get_closest_lane_index(far, None)  # fills the lane index
    pruned.graph = {k: {kk: list(v) for kk, v in d.items()} for k, d in network.graph.items()}  # not the env's lists
    pruned.add_lane("x", "y", StraightLane(np.array([990.0, 1000.0]), np.array([1010.0, 1000.0])))
    assert pruned.get_closest_lane_index(far, None) == ("x", "y", 0) == highway_env_answer(pruned, far, None)
