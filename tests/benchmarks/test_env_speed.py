"""Env speed and memory, side by side with highway-env (run with `make benchmarks`).

Targets (issue: the video MDP): ≥ 20,000 VideoDrive-v0 steps/s single-threaded
on the cached 1800-frame clip, ≥ 300× highway-fast-v0, and ≤ 200 MB resident
memory for one env on that clip. Each measured number is printed and stored in
the benchmark's extra_info.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time

import gymnasium as gym
import numpy as np
import pytest

import videodrive.envs  # noqa: F401
from videodrive.envs import VIDEO_DRIVE_ID

CLIP = "synthetic:curved-day"  # 1800 frames
RESULTS: dict[str, float] = {}


def random_steps(env: gym.Env, n: int, seed: int = 0) -> int:
    """Step ``env`` ``n`` times with uniform random actions, resetting as episodes end."""
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, env.action_space.nvec, size=(n, len(env.action_space.nvec)))
    env.reset(seed=seed)
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
    return n


def test_videodrive_steps_per_second(benchmark, session_cache):
    env = gym.make(VIDEO_DRIVE_ID, video=CLIP, cache_dir=session_cache)
    n = 20_000
    benchmark.pedantic(random_steps, args=(env, n), rounds=5, iterations=1, warmup_rounds=1)
    rate = n / benchmark.stats.stats.median
    RESULTS["videodrive"] = rate
    benchmark.extra_info["steps_per_s"] = rate
    print(f"\nVideoDrive-v0 on {CLIP}: {rate:,.0f} steps/s")
    assert rate >= 20_000, f"VideoDrive-v0 ran {rate:,.0f} steps/s, target ≥ 20,000"


def test_highway_fast_steps_per_second(benchmark):
    import highway_env  # noqa: F401

    env = gym.make("highway-fast-v0")
    n = 200
    benchmark.pedantic(random_steps_discrete, args=(env, n), rounds=3, iterations=1, warmup_rounds=1)
    rate = n / benchmark.stats.stats.median
    RESULTS["highway"] = rate
    benchmark.extra_info["steps_per_s"] = rate
    print(f"\nhighway-fast-v0: {rate:,.1f} steps/s")
    if "videodrive" in RESULTS:
        ratio = RESULTS["videodrive"] / rate
        benchmark.extra_info["videodrive_over_highway"] = ratio
        print(f"VideoDrive-v0 / highway-fast-v0 = {ratio:,.0f}×")
        assert ratio >= 300, f"VideoDrive-v0 is {ratio:.0f}× highway-fast-v0, target ≥ 300×"


def random_steps_discrete(env: gym.Env, n: int, seed: int = 0) -> int:
    """Like :func:`random_steps` for a Discrete action space."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for a in rng.integers(env.action_space.n, size=n):
        _, _, terminated, truncated, _ = env.step(int(a))
        if terminated or truncated:
            env.reset()
    return n


MEMORY_PROBE = textwrap.dedent(
    """
    import json, resource, sys, numpy as np, psutil, gymnasium as gym
    import videodrive.envs
    env = gym.make("videodrive/VideoDrive-v0", video=sys.argv[1], cache_dir=sys.argv[2])
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    frames = set()
    for a in rng.integers([0, 0], [6, 17], size=(int(sys.argv[3]), 2)):
        _, _, te, tr, info = env.step(a)
        frames.add(info["frame"])
        if te or tr:
            env.reset()
    rss = psutil.Process().memory_info().rss
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"rss": rss, "peak": peak, "frames_visited": len(frames)}))
    """
)


def test_resident_memory_of_one_env(benchmark, session_cache):
    gym.make(VIDEO_DRIVE_ID, video=CLIP, cache_dir=session_cache)  # make sure the clip exists

    def probe() -> dict:
        out = subprocess.run(
            [sys.executable, "-c", MEMORY_PROBE, CLIP, str(session_cache), "200000"],
            capture_output=True, text=True, check=True,
        )
        return json.loads(out.stdout)

    start = time.perf_counter()
    result = benchmark.pedantic(probe, rounds=1, iterations=1)
    mb = {k: v / 2**20 for k, v in result.items() if k != "frames_visited"}
    benchmark.extra_info.update({**mb, "frames_visited": result["frames_visited"]})
    print(f"\none env on {CLIP}: {mb['rss']:.0f} MB resident at the end, {mb['peak']:.0f} MB peak, "
          f"{result['frames_visited']} frames visited ({time.perf_counter() - start:.1f} s)")
    assert mb["peak"] <= 200, f"peak resident memory {mb['peak']:.0f} MB, target ≤ 200 MB"
