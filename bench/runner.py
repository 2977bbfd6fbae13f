"""One run of the bench, end to end: train an agent on an env for a seed, then test it, into its run directory.

:func:`execute` is what every executor calls (in this process, a worker process or a Ray task): it takes a
picklable :class:`RunSpec`, writes only inside the run's directory of the store, and never raises for a
failing run — a crash is recorded as ``failed`` with its traceback and the grid goes on.

Resuming: a finished run is skipped; an unfinished learner run with a checkpoint continues from it (its
partial training log is cut back to the episodes the checkpoint has seen, so no episode is logged twice); any
other unfinished run starts again. Training is deterministic given the seed, so a resumed grid writes the same
results as an uninterrupted one.
"""

from __future__ import annotations

import inspect
import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from videodrive.bench.store import ResultStore, Run, RunKey

#: Seed offset of the adapters' test episode (a seed no training episode of the run uses as its first).
TEST_SEED_OFFSET = 1_000_003


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, resolved and picklable."""

    key: RunKey
    env_spec: str  # what harness.make_env takes: a video path, synthetic:<scenario> or a registered env name
    env_config: dict[str, Any] = field(default_factory=dict)
    episodes: int = 50
    test: bool = True
    profile: dict[str, Any] = field(default_factory=dict)
    cache_dir: str | None = None

    @property
    def preset(self) -> str | None:
        return None if self.key.preset == "-" else self.key.preset


def execute(spec: RunSpec, store_root: str | os.PathLike[str], resume: bool = True) -> str:
    """Run ``spec`` into the store at ``store_root``; returns its final status (``finished`` or ``failed``)."""
    run = ResultStore(store_root).run(spec.key)
    if resume and run.finished:
        return "finished"
    run.begin()
    # What the run is, written first so that a run that fails before its env exists is still in the store.
    run.write_config({"env_spec": spec.env_spec, "env_config": spec.env_config, "episodes": spec.episodes,
                      "profile": spec.profile})
    started = time.time()
    run.set_status("running", pid=os.getpid(), started=started, error=None)
    try:
        _train_and_test(spec, run, resume)
    except BaseException as exc:  # every failure is recorded; KeyboardInterrupt/SystemExit still propagate
        run.set_status("failed", seconds=round(time.time() - started, 3), error=traceback.format_exc())
        if not isinstance(exc, Exception):
            raise
        return "failed"
    run.finish(seconds=round(time.time() - started, 3))  # seals the run's files (store.Run.finish)
    return "finished"


def _train_and_test(spec: RunSpec, run: Run, resume: bool) -> None:
    from videodrive.agents import AGENTS, load_agent, make_agent
    from videodrive.bench.harness import make_env
    from videodrive.bench.provenance import cache_provenance, git_revision, package_versions

    name = spec.key.agent
    env = make_env(spec.env_spec, "train", spec.cache_dir, **spec.env_config)
    try:
        learns = AGENTS[name].learns
        kwargs = {"preset": spec.preset} if learns else {}
        agent = make_agent(name, env.unwrapped, seed=spec.key.seed, **kwargs)
        run.write_config({
            "env_spec": spec.env_spec, "env_config": _env_config(env), "agent_config": _agent_config(agent),
            "episodes": spec.episodes, "profile": spec.profile, "versions": package_versions(),
            "git": git_revision(), "perception_cache": cache_provenance(env),
        })
        if learns:
            if resume and run.checkpoint.is_file():
                agent = load_agent(name, run.checkpoint, env.unwrapped)
                run.truncate_partial(int(getattr(agent, "episodes_done", 0)))
            else:
                run.partial_csv.unlink(missing_ok=True)
                run.checkpoint.unlink(missing_ok=True)
            agent.learn(total_episodes=spec.episodes, log_path=run.partial_csv, checkpoint_path=run.checkpoint)
            if "resumable" in inspect.signature(agent.save).parameters:
                agent.save(run.checkpoint, resumable=False)  # finished: keep what acts, drop a replay memory of ~1 GB
        else:
            run.partial_csv.unlink(missing_ok=True)
            _play_baseline(env, agent, spec, run)
        run.seal_train_log()
    finally:
        env.close()
    if spec.test:
        run.write_test(_test_episode(spec, agent))


def _play_baseline(env: Any, agent: Any, spec: RunSpec, run: Run) -> None:
    """The baselines' training-mode episodes, logged like a learner's (they learn nothing)."""
    from videodrive.agents.learner import episode_seed
    from videodrive.agents.training_log import EpisodeRecord, TrainingLog
    from videodrive.bench.harness import play_episode

    steps = 0
    with TrainingLog(run.partial_csv, progress=False) as log:
        for k in range(spec.episodes):
            ep = play_episode(env, agent, seed=episode_seed(spec.key.seed, k))
            steps += ep.steps
            log.add(EpisodeRecord(k + 1, ep.reward, ep.steps, ep.termination, log.elapsed(), steps, ep.frames))


def _test_episode(spec: RunSpec, agent: Any) -> dict[str, Any]:
    """One deterministic episode: the whole video with the fixed initialisation, or an adapter's fixed-seed episode."""
    from videodrive.bench.harness import make_env

    env = make_env(spec.env_spec, "test", spec.cache_dir, **spec.env_config)
    try:
        base = env.unwrapped
        has_video = hasattr(base, "chunks")
        obs, info = env.reset(seed=None if has_video else TEST_SEED_OFFSET + spec.key.seed)
        if hasattr(agent, "rng"):
            agent.rng = np.random.default_rng(TEST_SEED_OFFSET + spec.key.seed)  # a random agent's test is seeded too
        start = info.get("frame", 0)
        frames, rewards, done = [], [], False
        while not done:
            obs, reward, terminated, truncated, info = env.step(agent.predict(obs, deterministic=True))
            frames.append(int(info.get("frame", len(frames) + 1)))
            rewards.append(round(float(reward), 6))
            done = terminated or truncated
        out = {
            "reward": float(np.sum(rewards)), "steps": len(rewards),
            "frames": (info["frame"] - start) if "frame" in info else len(rewards),
            "termination": info.get("termination"), "step_frames": frames, "step_rewards": rewards,
        }
        if has_video:
            out["unseen_frames"] = unseen_ranges(base.chunks, base.train_chunks, base.test_chunks)
            out["video_frames"] = int(base.n_frames)
        return out
    finally:
        env.close()


def unseen_ranges(chunks: list[tuple[int, int]], train: list[int], test: list[int]) -> list[list[int]]:
    """The frame ranges ``[start, stop)`` of the test chunks that no train chunk covers (overlapping windows)."""
    covered = np.zeros(max((hi for _, hi in chunks), default=0), bool)
    for k in train:
        lo, hi = chunks[k]
        covered[lo:hi] = True
    out: list[list[int]] = []
    for k in sorted(test):
        lo, hi = chunks[k]
        f = lo
        while f < hi:
            if covered[f]:
                f += 1
                continue
            g = f
            while g < hi and not covered[g]:
                g += 1
            if out and out[-1][1] == f:
                out[-1][1] = g
            else:
                out.append([f, g])
            f = g
    return out


def _env_config(env: Any) -> dict[str, Any]:
    config = getattr(env.unwrapped, "config", None)
    return {k: (v if isinstance(v, (int, float, str, bool, type(None), list, dict)) else repr(v)) for k, v in dict(config or {}).items()}


def _agent_config(agent: Any) -> dict[str, Any] | None:
    config = getattr(agent, "config", None)
    if config is None:
        return None
    try:
        return asdict(config)
    except TypeError:
        return {"repr": repr(config)}
