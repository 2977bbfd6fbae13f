"""Rebuilding a run's test episode as an annotated video from the actions its ``test.json`` stores.

No checkpoint is needed: the env is made again from the run's ``config.json`` (its ``env_spec`` and resolved
``env_config``) in test mode, reset (the fixed initialisation), and stepped with the stored ``step_actions``
(``[speed index, angle index]`` per step, the env's MultiDiscrete action). Every state is drawn by the env's
own renderer (lanes, object boxes, the agent's box, heading and speed: the ``videodrive render`` look), and
the replayed rewards are checked against the stored ``step_rewards``: a replay that gets other rewards (another
perception cache, another env version) says at which step it diverged.

Stepping the stored actions (:func:`step_stored_actions`) is one function that the video replay and
``videodrive rescore`` (:mod:`videodrive.bench.rescore`, which takes the env's ``info["driving"]`` at the end) both
use; :func:`replay_env` makes the env again and :func:`replay_seed` gives the seed its test episode was reset from.

A clip recorded under a path that is not there any more (a store made on another machine) is looked up by its
file name in the data folder (``$VIDEODRIVE_DATA``); a model file of the perception config likewise.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from videodrive.bench.env_factory import make_env
from videodrive.bench.env_specs import parse_env_spec
from videodrive.bench.runner import TEST_SEED_OFFSET
from videodrive.bench.web_video import WebVideoWriter
from videodrive.envs.driving import INFO_KEY
from videodrive.envs.paths import find_data_dir_or_none
from videodrive.envs.video_env import VideoDriveEnv

if TYPE_CHECKING:
    import gymnasium as gym

#: Keys of the stored env config that the replay sets itself (test mode, this machine's cache).
REPLAY_SETS = ("mode", "cache_dir")
#: Keys of a registered env's stored config that the env sets itself and refuses from a caller (the highway
#: adapters' observation/action layout, which a run records with the rest of its resolved config).
ENV_SETS = ("observation", "action")
#: |replayed − stored| step reward above this is a divergence (test.json rounds rewards to 6 decimals).
REWARD_TOLERANCE = 2e-6
#: Data-folder subfolders whose files a moved store's paths are looked up in.
DATA_SUBFOLDERS = ("videos", "models")


class NoActions(LookupError):
    """The test episode has no stored actions (a store written before videodrive stored them)."""


@dataclass(frozen=True)
class Replay:
    """What a replayed test episode gave."""

    path: Path  # the video written
    mime: str  # its <source type=...>
    steps: int  # steps of the stored test episode
    shown: int  # steps the video shows (the first ones; the video has shown + 1 frames, the reset state first)
    fps: int
    reward: float  # total replayed reward over every step
    diverged_at: int | None  # the first step (0-based) whose replayed reward or frame differs from the stored one
    detail: str  # what diverged, empty when nothing did

    @property
    def matches(self) -> bool:
        return self.diverged_at is None


def locate(path: str, data: Path | None) -> str | None:
    """``path`` when it exists, else the same file under the data folder ``data`` (found by the part after its
    ``videos/`` or ``models/`` folder), else None."""
    if Path(path).exists():
        return path
    if data is None:
        return None
    parts = Path(path).parts
    for folder in DATA_SUBFOLDERS:
        if folder in parts:
            rest = parts[len(parts) - 1 - parts[::-1].index(folder) + 1:]
            candidate = data.joinpath(folder, *rest)
            if candidate.exists():
                return str(candidate)
    return None


def relocate_config(value: Any, data: Path | None) -> Any:
    """``value`` (a stored config) with every path string that is not there replaced by :func:`locate`'s answer
    (left as it is when that finds nothing: the env then names the missing file)."""
    if isinstance(value, dict):
        return {k: relocate_config(v, data) for k, v in value.items()}
    if isinstance(value, list):
        return [relocate_config(v, data) for v in value]
    if isinstance(value, str) and os.sep in value and not Path(value).exists():
        return locate(value, data) or value
    return value


def data_folder() -> Path | None:
    """This machine's data folder (``$VIDEODRIVE_DATA``, ``./data``), or None."""
    found = find_data_dir_or_none()
    return found.path if found is not None else None


def clip_source(env_spec: str, data: Path | None) -> str | None:
    """The video a stored ``env_spec`` plays on this machine: ``synthetic:<scenario>`` (and ``loop:<scenario>``, a
    registered env's name) as it is, a path where it is or in the data folder, else None (the clip is not here); a collection's
    spec with each of its clips (or its folder) so located, or None when one is not here."""
    parsed = parse_env_spec(env_spec)
    if parsed.collection is not None:
        found = [clip_source(s, data) for s in parsed.collection.sources]
        return None if None in found else parsed.collection.with_sources(found).text
    return env_spec if parsed.kind in ("synthetic", "loop", "registered") else locate(env_spec, data)


def missing_clips(env_spec: str, data: Path | None) -> list[str]:
    """The file names of the clips (or folders) of a stored ``env_spec`` that :func:`clip_source` finds nowhere
    here: the env's own clip, or each missing one of a collection."""
    parsed = parse_env_spec(env_spec)
    sources = parsed.collection.sources if parsed.collection is not None else (env_spec,)
    return [Path(s).name for s in sources if clip_source(s, data) is None]


def stored_actions(test: dict[str, Any]) -> list[tuple[int, int]]:
    """The test episode's actions; :class:`NoActions` when the store has none."""
    actions = test.get("step_actions")
    if actions is None:
        raise NoActions("this store has no stored actions: rerun with a newer videodrive")
    return [(int(f), int(a)) for f, a in actions]


@dataclass(frozen=True)
class Stepped:
    """What stepping a stored test episode's actions through its env gave."""

    rewards: list[float]  # replayed reward of each step
    frames: list[int]  # info["frame"] after each step
    driving: dict[str, Any] | None  # the env's info["driving"] where the replayed episode ended (None: it did not)
    diverged_at: int | None  # the first step (0-based) whose replayed reward or frame differs from the stored one
    detail: str  # what diverged, empty when nothing did

    @property
    def matches(self) -> bool:
        return self.diverged_at is None


def replay_seed(env: gym.Env, seed: int) -> int | None:
    """The seed run ``seed``'s test episode reset ``env`` from (:func:`videodrive.bench.runner._test_episode`):
    None for a video (the fixed initialisation), ``TEST_SEED_OFFSET + seed`` for an adapter."""
    return None if isinstance(env.unwrapped, VideoDriveEnv) else TEST_SEED_OFFSET + seed


def replay_env(env_spec: str, env_config: dict[str, Any], cache_dir: str | os.PathLike[str] | None = None,
               data: Path | None = None, render_mode: str | None = None) -> gym.Env:
    """The env of a stored run's test episode made again: ``env_spec`` in test mode with the stored ``env_config``
    (its paths relocated by :func:`relocate_config`, less :data:`REPLAY_SETS`, and less :data:`ENV_SETS` for a
    registered env) on this machine's perception cache ``cache_dir``."""
    drop = REPLAY_SETS + (ENV_SETS if parse_env_spec(env_spec).kind == "registered" else ())
    config = {k: v for k, v in relocate_config(env_config, data).items() if k not in drop}
    return make_env(env_spec, "test", cache_dir, render_mode=render_mode, **config)


def step_stored_actions(env: gym.Env, test: dict[str, Any], seed: int | None = None,
                        after: Callable[[int], None] | None = None) -> Stepped:
    """Reset ``env`` from ``seed`` and step it with the stored actions of ``test`` until they or the episode end,
    checking the replayed rewards and frames against the stored ones (:func:`first_divergence`); ``after(n)`` runs
    after the reset (n = 0) and after each step (n: the steps done). :class:`NoActions` without stored actions."""
    actions = stored_actions(test)
    env.reset(seed=seed)
    if after is not None:
        after(0)
    rewards, frames, info, done = [], [], {}, False
    for k, action in enumerate(actions):
        if done:
            break
        _, reward, terminated, truncated, info = env.step(np.asarray(action, dtype=np.int64))
        rewards.append(float(reward))
        frames.append(int(info.get("frame", k + 1)))
        done = terminated or truncated
        if after is not None:
            after(k + 1)
    at, detail = first_divergence(rewards, frames, test, len(actions))
    return Stepped(rewards, frames, info.get(INFO_KEY) if done else None, at, detail)


def replay_test_episode(env_spec: str, env_config: dict[str, Any], test: dict[str, Any], stem: str | os.PathLike[str],
                        cache_dir: str | os.PathLike[str] | None = None, max_seconds: float = 20.0, scale: int = 2,
                        data: Path | None = None, seed: int | None = None, view: str | None = None) -> Replay:
    """Replay the stored test episode ``test`` of a run on ``env_spec`` (located by :func:`clip_source`) into a
    browser video ``<stem>.mp4`` (or ``.webm``) at ``scale``·w pixels, showing at most ``max_seconds`` of it at
    the env's render rate; every step is replayed and checked (:func:`step_stored_actions`, from the reset seed
    ``seed``: None for a video, see :func:`replay_seed`), only the first ones are drawn. ``view`` draws a video
    env's states in that view (``"recorded"`` or ``"agent"``: ``VideoDriveEnv.render_view``) instead of its own;
    the episode played is the stored one either way."""
    actions = stored_actions(test)
    env = replay_env(env_spec, env_config, cache_dir, data, render_mode="rgb_array")
    try:
        fps = int(env.metadata.get("render_fps", 10))
        shown = min(len(actions), max(0, math.floor(max_seconds * fps) - 1))
        side = int(env.unwrapped.w) * scale
        with WebVideoWriter(stem, fps, (side, side)) as out:
            def draw(n: int) -> None:
                if n <= shown:
                    out.write(env.render() if view is None else env.unwrapped.render_view(view))

            stepped = step_stored_actions(env, test, seed, draw)
        return Replay(out.path, out.mime, len(actions), shown, fps, float(np.sum(stepped.rewards)),
                      stepped.diverged_at, stepped.detail)
    finally:
        env.close()


def first_divergence(rewards: Sequence[float], frames: Sequence[int], test: dict[str, Any],
                     n_actions: int) -> tuple[int | None, str]:
    """The first step where the replay differs from the stored episode (reward, frame, or an early end), and how."""
    stored_r = [float(r) for r in test.get("step_rewards", [])]
    stored_f = [int(f) for f in test.get("step_frames", [])]
    for k, reward in enumerate(rewards):
        if k < len(stored_r) and abs(reward - stored_r[k]) > REWARD_TOLERANCE:
            return k, f"step {k}: replayed reward {reward:.6f}, stored {stored_r[k]:.6f}"
        if k < len(stored_f) and frames[k] != stored_f[k]:
            return k, f"step {k}: replayed frame {frames[k]}, stored {stored_f[k]}"
    if len(rewards) < n_actions:
        return len(rewards), f"the replay ended after {len(rewards)} of the {n_actions} stored steps"
    if len(stored_r) != n_actions:
        return min(len(stored_r), n_actions), f"the store has {n_actions} actions but {len(stored_r)} step rewards"
    return None, ""


__all__ = ["NoActions", "Replay", "Stepped", "clip_source", "data_folder", "replay_test_episode", "step_stored_actions",
           "stored_actions", "replay_env", "replay_seed"]
