"""SynthLoop-v0's speed, side by side with highway-fast-v0 (run with `make benchmarks`).

Target: SynthLoop-v0 (its defaults: straight-day, w = 224, reacting traffic) with uniform random actions runs at
≥ 3× the steps/s of highway-fast-v0 (highway-env's own config) with uniform random actions — the workload of
`videodrive machine-speed` — in the same run. The two take turns round by round and each is rated by its fastest
round, so a shared machine's shifting load hits them alike. Before the clock starts SynthLoop-v0 is reset once into
every chunk, so the recorded world states its resets copy are there (an env builds them once, on first use). Each
number is printed and stored in the benchmark's extra_info.
"""

from __future__ import annotations

import time

import gymnasium as gym
import highway_env  # noqa: F401  (registers highway-fast-v0)
import numpy as np
import psutil

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.envs import SYNTH_LOOP_ID

ROUNDS = 5
#: Steps a round: about the same wall time for both on this machine.
STEPS = {"SynthLoop-v0": 400, "highway-fast-v0": 40}
TARGET = 3.0


def random_actions(space: gym.spaces.Space, n: int, seed: int) -> list:
    """``n`` uniform random actions of a Discrete or MultiDiscrete space, drawn up front."""
    rng = np.random.default_rng(seed)
    if isinstance(space, gym.spaces.Discrete):
        return list(rng.integers(space.n, size=n))
    return list(rng.integers(0, space.nvec, size=(n, len(space.nvec))))


def play(env: gym.Env, actions: list, seed: int) -> None:
    """Step ``env`` through ``actions`` from ``reset(seed=seed)``, resetting as episodes end."""
    env.reset(seed=seed)
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()


def test_synth_loop_vs_highway_fast_steps_per_second(benchmark):
    loop = gym.make(SYNTH_LOOP_ID)
    for k in range(len(loop.unwrapped.chunks)):
        loop.reset(options={"chunk": k})
    envs = {"SynthLoop-v0": loop, "highway-fast-v0": gym.make("highway-fast-v0")}
    actions = {name: random_actions(env.action_space, STEPS[name], 0) for name, env in envs.items()}
    times: dict[str, list[float]] = {name: [] for name in envs}
    rounds = iter(range(10**6))

    def one_round() -> None:
        seed = next(rounds)
        for name, env in envs.items():
            start = time.perf_counter()
            play(env, actions[name], seed)
            times[name].append(time.perf_counter() - start)

    benchmark.pedantic(one_round, rounds=ROUNDS, iterations=1, warmup_rounds=1)
    rates = {name: STEPS[name] / min(t) for name, t in times.items()}
    ratio = rates["SynthLoop-v0"] / rates["highway-fast-v0"]
    for name, rate in rates.items():
        benchmark.extra_info[f"{name} steps_per_s"] = rate
        print(f"\n{name} with random actions: {rate:,.1f} steps/s ({1000 / rate:.2f} ms/step)", end="")
    benchmark.extra_info["synth_loop_over_highway_fast"] = ratio
    print(f"\nSynthLoop-v0 / highway-fast-v0 = {ratio:.2f}×")
    assert ratio >= TARGET, f"SynthLoop-v0 runs at {ratio:.2f}× highway-fast-v0's steps/s, target ≥ {TARGET}×"


#: Steps of the memory benchmark, and the resident growth it allows between its first 10k steps and its 100k-th.
MEMORY_STEPS, WARM_STEPS = 100_000, 10_000
MAX_GROWTH_MB = 50.0


def test_synth_loop_memory_after_100k_steps(benchmark):
    """Resident memory of one SynthLoop-v0 (its defaults) over 100k random steps, resetting as episodes end.

    After 10k steps every chunk's recorded world state is kept (the one store that grows with use); the process
    must then stay within :data:`MAX_GROWTH_MB` of that to the 100k-th step: nothing is kept per step or per episode.
    """

    process = psutil.Process()
    env = gym.make(SYNTH_LOOP_ID)
    actions = random_actions(env.action_space, MEMORY_STEPS, 0)
    rss: dict[int, float] = {0: process.memory_info().rss / 2**20}

    def run() -> None:
        env.reset(seed=0)
        for k, a in enumerate(actions, start=1):
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
            if k in (WARM_STEPS, MEMORY_STEPS):
                rss[k] = process.memory_info().rss / 2**20

    benchmark.pedantic(run, rounds=1, iterations=1)
    growth = rss[MEMORY_STEPS] - rss[WARM_STEPS]
    for k, mb in rss.items():
        benchmark.extra_info[f"rss_mb_after_{k}_steps"] = mb
    print(f"\nSynthLoop-v0 resident memory: {rss[0]:.0f} MB made, {rss[WARM_STEPS]:.0f} MB after {WARM_STEPS:,} steps, "
          f"{rss[MEMORY_STEPS]:.0f} MB after {MEMORY_STEPS:,} ({growth:+.1f} MB)")
    assert growth <= MAX_GROWTH_MB, f"SynthLoop-v0 grew {growth:.1f} MB from step {WARM_STEPS:,} to {MEMORY_STEPS:,}"
