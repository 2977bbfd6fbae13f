"""Small hand-made result stores of sealed runs (no env, no agent: only the files the report reads), for the tests of
the store's seal and of `videodrive report --compare`."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.bench.provenance import package_versions
from videodrive.bench.store import ResultStore, Run, RunKey

ENVS = ("synthetic:straight-day", "TorcsOval-v0")
AGENTS = ("pg-ma", "random")
SEEDS = (0, 1, 2)
EPISODES = 8
PROFILE = {"name": "hand", "envs": list(ENVS), "agents": list(AGENTS), "window": 5, "episodes": EPISODES,
           "seeds": len(SEEDS)}


def rewards(env: str, agent: str, seed: int) -> list[float]:
    """A made-up, deterministic training curve (the learner climbs, the baseline does not)."""
    rng = np.random.default_rng([ENVS.index(env), AGENTS.index(agent), seed])
    slope = 1.0 if agent == "pg-ma" else 0.0
    return [float(x) for x in slope * np.arange(EPISODES) + rng.normal(0.0, 1.0, EPISODES)]


def write_train_csv(run: Run, values: list[float]) -> None:
    with open(run.train_csv, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["episode", "reward", "length"])
        writer.writerows([k + 1, repr(v), 10] for k, v in enumerate(values))


def add_run(store: ResultStore, env: str, agent: str, seed: int, values: list[float] | None = None,
            config: dict[str, Any] | None = None, test: dict[str, Any] | None = None) -> Run:
    """One finished, sealed run: config.json, train.csv and test.json (``test``, else a made-up 4-step episode),
    then :meth:`Run.finish`."""
    run = store.run(RunKey(env, agent, "fast" if agent == "pg-ma" else "-", seed))
    run.begin()
    values = rewards(env, agent, seed) if values is None else values
    run.write_config({"env_spec": env, "env_config": {"w": 64}, "agent_config": {"lr": 1e-3}, "episodes": EPISODES,
                      "profile": PROFILE, "versions": package_versions(), "git": "0123abc", **(config or {})})
    write_train_csv(run, values)
    step_rewards = [round(v / 4, 6) for v in values[:4]]
    run.write_test(test if test is not None else {"reward": float(sum(step_rewards)), "steps": 4, "frames": 4,
                                                  "termination": None, "step_frames": [1, 2, 3, 4],
                                                  "step_rewards": step_rewards})
    run.finish(seconds=1.0)
    return run


def make_store(root: Path, envs: tuple[str, ...] = ENVS) -> ResultStore:
    """Every env (of ``envs``) × agent × seed of this module, sealed."""
    store = ResultStore(root)
    store.create()
    for env in envs:
        for agent in AGENTS:
            for seed in SEEDS:
                add_run(store, env, agent, seed)
    return store
