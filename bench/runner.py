"""One run of the bench, end to end: train an agent on an env for a seed, then test it, into its run directory.

:func:`execute` is what every executor calls (in this process, a worker process or a Ray task): it takes a
picklable :class:`RunSpec`, writes only inside the run's directory of the store, and never raises for a
failing run — a crash is recorded as ``failed`` with its traceback and the grid goes on. A full or unwritable
disk is no failure of the run: it raises one line saying so (:func:`~videodrive.bench.store.disk_fault`). Each run
is claimed before it trains (:mod:`videodrive.bench.run_claim`), so of several writers on one store one trains it.

Resuming: a finished run is skipped; an unfinished run with a checkpoint continues from it (its
partial training log is cut back to the episodes the checkpoint has seen, so no episode is logged twice); any
other unfinished run starts again; one whose training ended before its test episode plays only the test episode.
Training is deterministic given the seed, so a resumed grid writes the same
results as an uninterrupted one.
"""

from __future__ import annotations

import os
import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from videodrive.agents import load_agent, make_agent
from videodrive.agents.base import Agent
from videodrive.bench.env_factory import make_env
from videodrive.bench.provenance import cache_provenance, git_revision, package_versions
from videodrive.bench.run_claim import try_claim
from videodrive.bench.store import DISK_FAULTS, NO_PRESET, ResultStore, Run, RunKey, disk_fault, disk_fault_of
from videodrive.envs.episode import play_episode
from videodrive.envs.loop.env import SynthLoopEnv
from videodrive.envs.video_env import VideoDriveEnv

#: Seed offset of the adapters' test episode (a seed no training episode of the run uses as its first).
TEST_SEED_OFFSET = 1_000_003


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, resolved and picklable."""

    key: RunKey
    env_spec: str  # what env_factory.make_env takes: a video path, synthetic:<scenario> or a registered env name
    env_config: dict[str, Any] = field(default_factory=dict)
    episodes: int = 50
    test: bool = True
    profile: dict[str, Any] = field(default_factory=dict)
    cache_dir: str | None = None
    agent_options: dict[str, Any] = field(default_factory=dict)  # the profile's agent_options this agent takes
    #: A closed loop (``loop:<scenario>``) and its config where the test episode is played a second time (the
    #: profile's ``closed_loop_test``, for a run on ``synthetic:<scenario>``); None: no second test.
    closed_loop: str | None = None
    closed_loop_config: dict[str, Any] = field(default_factory=dict)

    @property
    def preset(self) -> str | None:
        return None if self.key.preset == NO_PRESET else self.key.preset


#: What :func:`execute` returns: the run trained here and finished, trained here and failed, was left alone
#: because another writer finished or started it meanwhile, or is claimed by another live writer (in flight).
FINISHED, FAILED, SKIPPED, CLAIMED = "finished", "failed", "skipped", "claimed"


def execute(spec: RunSpec, store_root: str | os.PathLike[str], resume: bool = True) -> str:
    """Run ``spec`` into the store at ``store_root``; returns :data:`FINISHED` or :data:`FAILED` for a run it
    trained, :data:`SKIPPED` or :data:`CLAIMED` for one another writer finished or holds
    (:mod:`videodrive.bench.run_claim`).

    The run is claimed first, and the claim released when it ends. Without ``resume`` only a pending run is
    trained (the grid found every run pending, so any other status is another writer's). A full or unwritable
    disk raises :class:`~videodrive.bench.store.StoreWriteError` (one line) instead of recording a failure.
    """
    run = ResultStore(store_root).run(spec.key)
    if run.finished:
        return SKIPPED
    try:
        claim, _ = try_claim(run.path)
    except OSError as exc:
        if exc.errno in DISK_FAULTS:
            raise disk_fault(exc, store_root) from None
        raise
    if claim is None:
        return CLAIMED
    with claim:
        status = run.status()["status"]
        if status == "finished" or (not resume and status != "pending"):
            return SKIPPED
        claim.start_heartbeat()
        return _execute_claimed(spec, run, store_root, resume)


def _execute_claimed(spec: RunSpec, run: Run, store_root: str | os.PathLike[str], resume: bool) -> str:
    """:func:`execute` of a run this process has claimed."""
    started = time.time()
    try:
        run.begin()
        # What the run is, written first so that a run that fails before its env exists is still in the store.
        run.write_config({"env_spec": spec.env_spec, "env_config": spec.env_config, "episodes": spec.episodes,
                          "profile": spec.profile})
        run.set_status("running", pid=os.getpid(), started=started, error=None)
        _train_and_test(spec, run, resume)
    except BaseException as exc:  # every failure is recorded; KeyboardInterrupt/SystemExit still propagate
        fault = disk_fault_of(exc)
        try:
            run.set_status("failed", seconds=round(time.time() - started, 3), error=traceback.format_exc())
        except OSError as again:
            fault = fault or disk_fault_of(again)
            if fault is None:
                raise
        if fault is not None and isinstance(exc, Exception):
            raise disk_fault(fault, store_root) from None
        if not isinstance(exc, Exception):
            raise
        return FAILED
    try:
        run.finish(seconds=round(time.time() - started, 3))  # seals the run's files (store.Run.finish)
    except OSError as exc:
        if exc.errno in DISK_FAULTS:
            raise disk_fault(exc, store_root) from None
        raise
    return FINISHED


def _train_and_test(spec: RunSpec, run: Run, resume: bool) -> None:
    name = spec.key.agent
    env = make_env(spec.env_spec, "train", spec.cache_dir, **spec.env_config)
    try:
        agent = make_agent(name, env.unwrapped, seed=spec.key.seed, preset=spec.preset, **spec.agent_options)
        run.write_config({
            "env_spec": spec.env_spec, "env_config": env_config(env, spec.env_config),
            "agent_config": agent_config(agent), "device": agent.device_name(), "episodes": spec.episodes,
            "profile": spec.profile,
            "versions": package_versions(), "git": git_revision(), "perception_cache": cache_provenance(env),
        })
        trained = False
        if resume and run.checkpoint.is_file():
            agent = load_agent(name, run.checkpoint, env.unwrapped)
            # training ended and its log was sealed before the attempt stopped: only the test episode is left
            trained = run.train_csv.is_file() and not run.partial_csv.is_file() and agent.episodes_done >= spec.episodes
            if not trained:
                run.truncate_partial(agent.episodes_done)
        else:
            for stale in (run.partial_csv, run.train_csv, run.checkpoint):
                stale.unlink(missing_ok=True)
        if not trained:
            agent.learn(total_episodes=spec.episodes, log_path=run.partial_csv, checkpoint_path=run.checkpoint)
            agent.save(run.checkpoint, resumable=False)  # finished: keep what acts, drop a replay memory of ~1 GB
            run.seal_train_log()
    finally:
        env.close()
    if spec.test:
        run.write_test(_test_episode(spec, agent, spec.env_spec, spec.env_config))
        if spec.closed_loop is not None:
            closed = _test_episode(spec, agent, spec.closed_loop, spec.closed_loop_config)
            run.write_closed_loop_test({"env_spec": spec.closed_loop, "env_config": spec.closed_loop_config, **closed})


def _test_episode(spec: RunSpec, agent: Agent, env_spec: str, env_config: dict[str, Any]) -> dict[str, Any]:
    """One deterministic episode of ``spec``'s agent in ``env_spec``: the whole video with the fixed initialisation,
    or an adapter's (or a closed loop's) fixed-seed episode."""
    env = make_env(env_spec, "test", spec.cache_dir, **env_config)
    try:
        video = env.unwrapped if isinstance(env.unwrapped, VideoDriveEnv) else None
        agent.rng = np.random.default_rng(TEST_SEED_OFFSET + spec.key.seed)  # a random agent's test is seeded too
        episode = play_episode(env, lambda obs: agent.predict(obs, deterministic=True), record=True,
                               seed=None if video is not None else TEST_SEED_OFFSET + spec.key.seed)
        rewards = [round(r, 6) for r in episode.rewards]
        out = {
            "reward": float(np.sum(rewards)), "steps": episode.steps, "frames": episode.frames,
            "termination": episode.termination, "step_frames": episode.step_frames, "step_rewards": rewards,
            "step_actions": [[int(a) for a in action] for action in episode.actions],
            "driving": episode.driving,
        }
        if video is not None:
            # The clip the test episode played whole (a collection's first test clip) and only its chunks: the
            # frame ranges are that clip's own frame numbers.
            clip = video.clip_names.index(video.test_clips[0])
            train = of_clip(video.chunk_clip, video.train_chunks, clip)
            out["clip"] = video.clip_names[clip]
            out["unseen_frames"] = unseen_ranges(video.chunks, train, of_clip(video.chunk_clip, video.test_chunks, clip))
            out["seen_frames"] = seen_ranges(video.chunks, train)
            out["video_frames"] = int(video.n_frames)
        return out
    finally:
        env.close()


def of_clip(chunk_clip: list[int], ks: list[int], clip: int) -> list[int]:
    """The chunks of ``ks`` that are of clip ``clip`` (``chunk_clip[k]``: chunk k's clip)."""
    return [k for k in ks if chunk_clip[k] == clip]


def chunk_mask(chunks: list[tuple[int, int]], ks: list[int], n: int) -> np.ndarray:
    """Which of ``n`` frames lie in the chunks ``ks`` (``chunks[k] = (start, stop)``)."""
    mask = np.zeros(n, bool)
    for k in ks:
        lo, hi = chunks[k]
        mask[lo:hi] = True
    return mask


def mask_ranges(mask: np.ndarray) -> list[list[int]]:
    """The maximal runs of True in ``mask`` as ``[start, stop)`` ranges."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [[int(lo), int(hi)] for lo, hi in zip(edges[::2], edges[1::2])]


def unseen_ranges(chunks: list[tuple[int, int]], train: list[int], test: list[int]) -> list[list[int]]:
    """The frame ranges ``[start, stop)`` of the test chunks that no train chunk covers (overlapping windows)."""
    n = max((hi for _, hi in chunks), default=0)
    return mask_ranges(chunk_mask(chunks, test, n) & ~chunk_mask(chunks, train, n))


def seen_ranges(chunks: list[tuple[int, int]], train: list[int]) -> list[list[int]]:
    """The frame ranges ``[start, stop)`` the train chunks cover (what training saw)."""
    return mask_ranges(chunk_mask(chunks, train, max((hi for _, hi in chunks), default=0)))


def env_config(env: gym.Env, given: dict[str, Any]) -> dict[str, Any]:
    """The env's resolved config as the store records it: VideoDrive-v0's, SynthLoop-v0's and the built-in adapters'
    full config (values that are not JSON as their repr), or the keys the run gave for any other registered env."""
    from videodrive.envs.highway.adapter import LayoutAdapter  # deferred: highway-env's start-up (about 1 s)

    base = env.unwrapped
    config = base.config if isinstance(base, (VideoDriveEnv, SynthLoopEnv, LayoutAdapter)) else given
    return {k: (v if isinstance(v, (int, float, str, bool, type(None), list, dict)) else repr(v)) for k, v in config.items()}


def agent_config(agent: Agent) -> dict[str, Any] | None:
    """The agent's config dataclass as a dict (None for a baseline, which has none)."""
    return asdict(agent.config) if agent.config is not None else None
