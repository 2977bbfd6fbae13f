"""The env an env spec names, made: :func:`make_env` (a video or clip collection as VideoDrive-v0, a registered
env by its name) and :func:`check_env_spec` (the gymnasium id a spec names, checked).

A leaf of the bench: the harness (which plans the grid), the runner (which plays each run) and the replays
import it, and it imports nothing of theirs.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym

import videodrive.envs  # noqa: F401  (registers the env ids)
from videodrive.bench.env_specs import parse_env_spec
from videodrive.envs import SYNTH_LOOP_ID, VIDEO_DRIVE_ID
from videodrive.envs import registry as envs_registry
from videodrive.envs.errors import ConfigError


def make_env(spec: str, mode: str, cache_dir: str | os.PathLike[str] | None = None, **config: Any) -> gym.Env:
    """The env named by ``spec``: a video path or ``synthetic:<scenario>`` (VideoDrive-v0 in ``mode``), or the
    name of a registered env (``TorcsOval-v0``, ``HighwayMeta-v0``, an adapter's: see ``videodrive envs``), which
    has no train/test split (its test cell is one more episode) and takes ``config`` as its own keys.
    ``SynthLoop-v0`` is a registered env with VideoDrive-v0's train/test split: it is made in ``mode`` too, and
    ``loop:<scenario>`` is SynthLoop-v0 over that scenario's world."""
    parsed = parse_env_spec(spec)
    if parsed.kind == "loop":
        return gym.make(SYNTH_LOOP_ID, **{**config, "scenario": parsed.scenario, "mode": mode})
    env_id = check_env_spec(spec)
    if env_id == SYNTH_LOOP_ID:
        return gym.make(env_id, **{**config, "mode": mode})
    if env_id is not None:
        return gym.make(env_id, **config)
    clips = parsed.collection
    if clips is not None:  # a collection: its clips, and its split options over the config's
        return gym.make(VIDEO_DRIVE_ID, video=clips.video, mode=mode, cache_dir=cache_dir, **{**config, **clips.options()})
    return gym.make(VIDEO_DRIVE_ID, video=spec, mode=mode, cache_dir=cache_dir, **config)


def check_env_spec(spec: str) -> str | None:
    """The gymnasium id ``spec`` names, or None for a video; one clear error for an unknown or refused env name."""
    if parse_env_spec(spec).kind != "registered":
        return None
    env_id = envs_registry.resolve(spec)
    if env_id == VIDEO_DRIVE_ID:
        raise ConfigError(f"{spec} plays a video: pass the video's path or synthetic:<scenario> as the env instead")
    return env_id
