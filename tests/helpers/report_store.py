"""A small hand-made result store for the HTML report's tests: real test episodes on a synthetic clip (with
their actions), plus the awkward cases — a failed run, a missing cell, an env whose name needs escaping, a
clip that is not here, and a run of an older store without actions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from videodrive.agents import make_agent
from videodrive.bench.harness import make_env
from videodrive.bench.store import ResultStore, RunKey

CLIP = "synthetic:straight-day"
CLIP_CONFIG = {"w": 64, "max_chunks": 4}
#: An env name with every LaTeX special character that HTML and .tex output must escape.
ODD_ENV = "odd&#$_%{}~^\\env"
GONE_CLIP = "gone"
OLD_CLIP = "synthetic:curved-day"
EPISODES = 6
PROFILE = {"name": "report-test", "envs": [CLIP, ODD_ENV, GONE_CLIP, OLD_CLIP], "window": 3, "episodes": EPISODES}


def play_test_episode(env_spec: str, env_config: dict[str, Any], agent: str, seed: int,
                      cache_dir: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(test.json, the env's resolved config) of one deterministic test episode, with its actions stored."""
    env = make_env(env_spec, "test", cache_dir, **env_config)
    try:
        actor = make_agent(agent, env.unwrapped, seed=seed)
        obs, info = env.reset(seed=None)
        actions, frames, rewards, done = [], [], [], False
        while not done:
            action = actor.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            actions.append([int(a) for a in np.asarray(action).reshape(-1)])
            frames.append(int(info["frame"]))
            rewards.append(round(float(reward), 6))
            done = terminated or truncated
        config = {k: v for k, v in dict(env.unwrapped.config).items()}
        test = {"reward": float(np.sum(rewards)), "steps": len(rewards), "frames": int(info["frame"]),
                "termination": info.get("termination"), "step_frames": frames, "step_rewards": rewards,
                "step_actions": actions, "unseen_frames": [], "video_frames": int(env.unwrapped.n_frames)}
        return test, config
    finally:
        env.close()


def add_run(store: ResultStore, env: str, agent: str, seed: int, *, env_spec: str | None = None,
            env_config: dict[str, Any] | None = None, rewards: list[float] | None = None,
            test: dict[str, Any] | None = None, status: str = "finished", error: str | None = None) -> None:
    """Write one run's config.json, status.json, train.csv and test.json by hand."""
    run = store.run(RunKey(env, agent, "-" if agent in ("random", "intelligent") else "fast", seed))
    run.begin()
    run.write_config({"env_spec": env_spec or env, "env_config": env_config or {}, "episodes": EPISODES,
                      "profile": PROFILE, "versions": {"videodrive": "0.1.0", "numpy": np.__version__},
                      "git": "0123abc"})
    if rewards is not None:
        run.train_csv.write_text("episode,reward\n" + "".join(f"{k + 1},{r}\n" for k, r in enumerate(rewards)))
    if test is not None:
        run.write_test(test)
    run.set_status(status, seconds=1.5, error=error)


def curve(start: float, slope: float, seed: int) -> list[float]:
    """A made-up learning curve (deterministic)."""
    noise = np.random.default_rng(seed).normal(0, 0.3, EPISODES)
    return [round(start + slope * k + n, 3) for k, n in enumerate(noise)]


def make_report_store(root: Path, cache_dir: Path) -> ResultStore:
    """The store: see the module docstring. The learner's test episodes are the random agent's actions under
    another seed (real episodes, so their replay must match); learning curves are made up."""
    store = ResultStore(root)
    store.create()
    for agent, actor, seeds, start in (("pg-ma", "random", (0, 1), 1.0), ("a2c-ma", "random", (0,), 0.5),
                                       ("random", "random", (0, 1), 0.0), ("intelligent", "intelligent", (0, 1), 2.0)):
        for seed in seeds:
            test, config = play_test_episode(CLIP, CLIP_CONFIG, actor, seed + 11 * (agent != actor), cache_dir)
            add_run(store, CLIP, agent, seed, env_config=config, rewards=curve(start, 0.2 * (agent != actor), seed),
                    test=test)
            if agent == "pg-ma":
                old = {k: v for k, v in test.items() if k != "step_actions"}
                add_run(store, OLD_CLIP, agent, seed, env_config=config, rewards=curve(start, 0.1, seed), test=old)
                add_run(store, GONE_CLIP, agent, seed, env_spec=f"/nowhere/videos/{GONE_CLIP}.mp4",
                        env_config=config, rewards=curve(start, 0.1, seed), test=test)
            if agent == "intelligent":
                add_run(store, GONE_CLIP, agent, seed, env_spec=f"/nowhere/videos/{GONE_CLIP}.mp4",
                        env_config=config, rewards=curve(start, 0.0, seed), test=test)
    for agent, seed in (("pg-ma", 0), ("random", 0)):
        add_run(store, ODD_ENV, agent, seed, rewards=curve(1.0, 0.1, seed),
                test={"reward": 3.0 + seed, "steps": 5, "frames": 5, "termination": None,
                      "step_frames": [1, 2, 3, 4, 5], "step_rewards": [0.6] * 5})
    add_run(store, ODD_ENV, "intelligent", 0, status="failed", error="Traceback ...\nRuntimeError: made to fail")
    return store
