"""The highway-env adapters' speed, side by side with the raw highway-env envs (run with `make benchmarks`).

Targets (issue: highway-env as the paper's TORCS experiment): each adapter runs at ≥ 90 % of the steps/s of
the raw highway-env env with the same simulation config (its stock observation: racetrack-oval's
OccupancyGrid, highway-fast's Kinematics), on the same actions from the same seed, so both play the same
trajectory; and the bird's-eye map draws in ≤ 2 ms at 224×224. The raw env with a free observation (the
simulation alone) is measured too, so the report can say what the adapter's layer costs per step. The
three take turns round by round and each is rated by its fastest round, so a shared machine's shifting load
hits them alike. Each number is printed and stored in the benchmark's extra_info.
"""

from __future__ import annotations

import math
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from highway_env.road.road import Road, RoadNetwork

from helpers.highway_reference import PlainRoadMeta, UnprunedTorcsOval
import videodrive  # noqa: F401  (registers every env)
from videodrive.agents import make_agent
from videodrive.envs.highway import HIGHWAY_META_ID, TORCS_OVAL_ID
from videodrive.envs.highway.torcs import DEFAULT_CONFIG as TORCS_CONFIG
from videodrive.envs.highway.lane_lookup import PrunedRoadNetwork
from videodrive.envs.highway.neighbours import NeighbourCacheRoad
from videodrive.envs.highway.torcs import TorcsAction

ROUNDS = 5
STEPS = {"torcs": 300, "meta": 60}
PROFILE_META = {"duration": 20, "vehicles_count": 10}  # HighwayMeta-v0 as the default and paper-fast profiles run it


def raw_env(which: str, free_observation: bool = False) -> gym.Env:
    """The highway-env env an adapter wraps, with the adapter's simulation config and highway-env's own spaces."""
    from highway_env.envs.common.observation import ObservationType
    from highway_env.envs.highway_env import HighwayEnvFast
    from highway_env.envs.racetrack_env import RacetrackEnvOval

    class Free(ObservationType):
        def space(self):
            return spaces.Box(0.0, 1.0, (1,), np.float32)

        def observe(self):
            return np.zeros(1, np.float32)

    base = RacetrackEnvOval if which == "torcs" else HighwayEnvFast
    if free_observation:
        class Floor(base):  # the simulation alone: an observation that costs nothing
            def define_spaces(self):
                super().define_spaces()
                self.observation_type = Free(self)
                self.observation_space = self.observation_type.space()

        base = Floor
    if which == "meta":
        return base()
    steer = math.radians(TORCS_CONFIG["steering_deg"])
    a, top = TORCS_CONFIG["acceleration"], TORCS_CONFIG["max_speed"]
    return base(config={
        "action": {"type": "ContinuousAction", "longitudinal": True, "lateral": True, "steering_range": [-steer, steer],
                   "acceleration_range": [-a, a], "speed_range": [0.0, top]},
        "other_vehicles": TORCS_CONFIG["other_vehicles"], "duration": TORCS_CONFIG["duration"],
    })


def adapter_actions(which: str) -> list[np.ndarray]:
    """The adapter's actions: the intelligent agent's on the oval (it laps it), keep-going on the highway."""
    if which == "meta":
        return [np.array([1, 1])] * STEPS["meta"]
    env = gym.make(TORCS_OVAL_ID)
    agent = make_agent("intelligent", env.unwrapped, seed=0)
    obs, _ = env.reset(seed=0)
    out = []
    for _ in range(STEPS["torcs"]):
        out.append(agent.predict(obs))
        obs, _, terminated, truncated, _ = env.step(out[-1])
        assert not (terminated or truncated)
    return out


def raw_actions(which: str, actions: list[np.ndarray]) -> list:
    """The same actions for the raw env: physical [acceleration, steering], or the meta-action IDLE."""
    return [TorcsAction.physical(a) for a in actions] if which == "torcs" else [1] * len(actions)


def replay(env: gym.Env, actions: list) -> int:
    env.reset(seed=0)
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return len(actions)


def fastest_rates(benchmark, envs: dict[str, tuple[gym.Env, list]]) -> dict[str, float]:
    """Steps/s of each ``name → (env, actions)``, replayed one round each in turn (so load shifts hit all alike),
    rated by its fastest round: the least disturbed."""
    times: dict[str, list[float]] = {name: [] for name in envs}

    def one_round() -> None:
        for name, (env, actions) in envs.items():
            start = time.perf_counter()
            replay(env, actions)
            times[name].append(time.perf_counter() - start)

    benchmark.pedantic(one_round, rounds=ROUNDS, iterations=1, warmup_rounds=1)
    return {name: len(envs[name][1]) / min(t) for name, t in times.items()}


REFERENCE_ROAD = {"torcs": UnprunedTorcsOval, "meta": PlainRoadMeta}


@pytest.mark.parametrize("which, env_id", [("torcs", TORCS_OVAL_ID), ("meta", HIGHWAY_META_ID)])
def test_adapter_vs_raw_highway_env_steps_per_second(benchmark, which, env_id):
    """The adapter, the raw env and the simulation alone, one round each in turn, so load shifts hit all three.

    The adapter's road answers its lookups with less work than highway-env's (the pruned lane lookup, the
    cached neighbour search), so the adapter on highway-env's own road is timed too: the layer the adapter adds
    over the simulation is measured on it, like for like."""
    acts = adapter_actions(which)
    envs = {"adapter": (gym.make(env_id).unwrapped, acts), "adapter on highway-env's road": (REFERENCE_ROAD[which](), acts),
            "raw": (raw_env(which), raw_actions(which, acts)),
            "simulation alone": (raw_env(which, free_observation=True), raw_actions(which, acts))}
    rates = fastest_rates(benchmark, envs)
    for name, rate in rates.items():
        benchmark.extra_info[f"{name} steps_per_s"] = rate
        print(f"\n{env_id} {name}: {rate:,.1f} steps/s ({1000 / rate:.2f} ms/step)", end="")
    layer = 1000 / rates["adapter on highway-env's road"] - 1000 / rates["simulation alone"]
    ratio = rates["adapter"] / rates["raw"]
    benchmark.extra_info.update(layer_ms_per_step=layer, adapter_over_raw=ratio)
    print(f"\nadapter layer over the simulation alone (both on highway-env's road): {layer:+.2f} ms/step; "
          f"adapter / raw highway-env = {ratio:.2f}")
    assert ratio >= 0.9, f"{env_id} runs at {ratio:.2f}× the raw env's steps/s, target ≥ 0.9×"


@pytest.mark.parametrize("env_id, config", [(TORCS_OVAL_ID, {"other_vehicles": 3}), (HIGHWAY_META_ID, {})])
def test_map_drawing_at_224(benchmark, env_id, config):
    env = gym.make(env_id, **config).unwrapped
    env.reset(seed=0)
    ego = env.vehicle
    others = [(o.polygon(), float(np.linalg.norm(o.position - ego.position))) for o in env.road.vehicles if o is not ego]
    bird = env._map
    assert bird.w == 224
    m = benchmark(bird.draw, ego.position, ego.heading, others)
    assert m.shape == (2, 224, 224) and m[1].any()
    ms = benchmark.stats.stats.median * 1000
    benchmark.extra_info["ms"] = ms
    print(f"\nmap of {env_id} with {len(others)} other vehicles: {ms:.3f} ms")
    assert ms <= 2.0, f"the map took {ms:.2f} ms at 224×224, target ≤ 2 ms"


def test_pruned_lane_lookup_speeds_up_torcs_oval(benchmark):
    """TorcsOval-v0 with the pruned lookup against highway-env's, on the same actions, one round each in turn;
    both play the same trajectory to the last bit (the lookup returns the same lanes)."""
    acts = adapter_actions("torcs")
    pruned, unpruned = gym.make(TORCS_OVAL_ID).unwrapped, UnprunedTorcsOval()
    assert isinstance(pruned.road.network, PrunedRoadNetwork)
    rates = fastest_rates(benchmark, {"pruned": (pruned, acts), "highway-env's lookup": (unpruned, acts)})
    assert type(unpruned.road.network) is RoadNetwork
    assert np.array_equal(pruned.vehicle.position, unpruned.vehicle.position)
    ratio = rates["pruned"] / rates["highway-env's lookup"]
    benchmark.extra_info.update({f"{name} steps_per_s": r for name, r in rates.items()}, pruned_over_unpruned=ratio)
    print("\n" + ", ".join(f"TorcsOval-v0 {name}: {r:,.1f} steps/s" for name, r in rates.items()) + f"; {ratio:.2f}×")


def test_neighbour_cache_speeds_up_highway_meta(benchmark):
    """HighwayMeta-v0 as the profiles run it, on the cached road against highway-env's, on the same random
    paired meta-actions, one round each in turn; both play the same trajectory to the last bit."""
    rng = np.random.default_rng(0)
    acts = [rng.integers(0, 3, 2) for _ in range(STEPS["meta"])]
    cached, plain = gym.make(HIGHWAY_META_ID, **PROFILE_META).unwrapped, PlainRoadMeta(PROFILE_META)
    rates = fastest_rates(benchmark, {"cached": (cached, acts), "highway-env's road": (plain, acts)})
    assert isinstance(cached.road, NeighbourCacheRoad) and type(plain.road) is Road
    assert [v.position.tobytes() for v in cached.road.vehicles] == [v.position.tobytes() for v in plain.road.vehicles]
    ratio = rates["cached"] / rates["highway-env's road"]
    benchmark.extra_info.update({f"{name} steps_per_s": r for name, r in rates.items()}, cached_over_plain=ratio)
    print("\n" + ", ".join(f"HighwayMeta-v0 {name}: {r:,.1f} steps/s" for name, r in rates.items()) + f"; {ratio:.2f}×")
