"""A collection env's speed and memory against a single-clip env's, side by side in one run (issue 17).

Targets: a VideoDrive-v0 env over the three built-in synthetic clips runs ≥ 0.8× the steps/s of one over
``synthetic:curved-day`` alone, and holds ≤ 1.5× its resident memory after 100,000 random steps (each env in a
fresh process, so one's pages do not count for the other). Each measured number is printed and stored in the
benchmark's extra_info.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import textwrap
import time

import gymnasium as gym

import videodrive.envs  # noqa: F401
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.synth import SCENARIOS

from .test_env_speed import random_steps

SINGLE = "synthetic:curved-day"
COLLECTION = [f"synthetic:{s}" for s in SCENARIOS]
STEPS = 20_000
MEMORY_STEPS = 100_000

MEMORY_PROBE = textwrap.dedent(
    """
    import json, resource, sys, numpy as np, psutil, gymnasium as gym
    import videodrive.envs
    env = gym.make("videodrive/VideoDrive-v0", video=json.loads(sys.argv[1]), cache_dir=sys.argv[2])
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for a in rng.integers([0, 0], [6, 17], size=(int(sys.argv[3]), 2)):
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(json.dumps({"rss": psutil.Process().memory_info().rss, "peak": peak}))
    """
)


def resident_mb(video: str | list[str], cache_dir: str) -> dict[str, float]:
    """Resident and peak memory (MB) of a fresh process that made ``video``'s env and stepped it MEMORY_STEPS times."""
    out = subprocess.run([sys.executable, "-c", MEMORY_PROBE, json.dumps(video), cache_dir, str(MEMORY_STEPS)],
                         capture_output=True, text=True, check=True)
    return {k: v / 2**20 for k, v in json.loads(out.stdout).items()}


def test_collection_speed_and_memory_against_one_clip(benchmark, session_cache):
    envs = {
        "single": gym.make(VIDEO_DRIVE_ID, video=SINGLE, cache_dir=session_cache),
        "collection": gym.make(VIDEO_DRIVE_ID, video=COLLECTION, cache_dir=session_cache),
    }
    seconds: dict[str, list[float]] = {name: [] for name in envs}

    def both() -> None:
        for name, env in envs.items():
            start = time.perf_counter()
            random_steps(env, STEPS)
            seconds[name].append(time.perf_counter() - start)

    benchmark.pedantic(both, rounds=3, iterations=1, warmup_rounds=1)
    rate = {name: STEPS / statistics.median(s[1:]) for name, s in seconds.items()}  # s[0]: the warm-up round
    memory = {name: resident_mb(SINGLE if name == "single" else COLLECTION, str(session_cache)) for name in envs}
    speed_ratio = rate["collection"] / rate["single"]
    memory_ratio = memory["collection"]["rss"] / memory["single"]["rss"]
    benchmark.extra_info.update({"steps_per_s": rate, "memory_mb": memory, "speed_ratio": speed_ratio,
                                 "memory_ratio": memory_ratio})
    print(f"\nsingle {SINGLE}: {rate['single']:,.0f} steps/s, {memory['single']['rss']:.0f} MB resident "
          f"({memory['single']['peak']:.0f} MB peak) after {MEMORY_STEPS:,} steps")
    print(f"collection {COLLECTION}: {rate['collection']:,.0f} steps/s, {memory['collection']['rss']:.0f} MB "
          f"resident ({memory['collection']['peak']:.0f} MB peak)")
    print(f"collection / single: {speed_ratio:.2f}× steps/s, {memory_ratio:.2f}× resident memory")
    assert speed_ratio >= 0.8, f"the collection runs {speed_ratio:.2f}× a single clip's steps/s, target ≥ 0.8×"
    assert memory_ratio <= 1.5, f"the collection holds {memory_ratio:.2f}× a single clip's memory, target ≤ 1.5×"
