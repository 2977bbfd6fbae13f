"""VideoDrive-v0's configuration: one dict of documented defaults (highway-env style).

``gymnasium.make("videodrive/VideoDrive-v0", video=..., **config)`` merges the
given keys over :data:`DEFAULT_CONFIG`; an unknown key, or a value its typed rule
(:mod:`videodrive.envs.config_rules`) refuses, raises :class:`~videodrive.envs.errors.ConfigError`
naming the valid choices.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from videodrive.envs.config_rules import (
    Rule, check, integer, mapping_of, non_negative, number, of_type, one_of, optional, sequence_of, unit_interval,
)
from videodrive.envs.chunks import TRAIN_EPISODES
from videodrive.envs.errors import ConfigError
from videodrive.envs.lane_steadiness import LANE_EDGES
from videodrive.envs.mdp import LANE_CENTRES
from videodrive.envs.mdp import STEERINGS as STEERING_FUNCTIONS
from videodrive.envs.mdp import REWARDS as REWARD_FUNCTIONS

#: Every key VideoDrive-v0 understands, its default, and what it means.
DEFAULT_CONFIG: dict[str, Any] = {
    # frame and agent (docs/design.md#coordinates)
    "w": 224,  # working frame size: frames are resized to w×w
    "agent_width": 40.0,  # W1, px
    "agent_height": 40.0,  # H1, px; the agent's centre row is w − H1/2 − 1
    # lane edges at the agent row (docs/design.md#lane-edges)
    "lane_edges": "raw",  # "raw": each frame's lane extremes as perceived (the paper's); "steady": held so that one frame cannot switch the ego pair
    # the lane centre l′ of the reward's centring term (docs/design.md#lane-centre)
    "lane_centre": "nearest",  # "nearest": the nearest lines left and right of the agent (the paper's); "ego": the middle of l_lane and r_lane
    # whose view the observation is (docs/design.md#the-agents-view-on-recorded-clips)
    "view": "recorded",  # "recorded": the recorded camera's (the paper's); "agent": the frame re-projected to a camera moved across the road with the agent
    # actions (paper §4.1)
    "f_max": 5,  # largest speed: frames advanced per step
    "steering": "image",  # "image": the angle is the heading in the image (the paper's); "lane": it is read from the lane's direction (90° holds the lane)
    # motion (paper §6.1, docs/design.md#motion)
    "motion": "consistent",  # "consistent" (x keeps when heading along the lane) or "paper" (as printed)
    "pixels_per_frame": 1.0,  # k: lateral px per frame advanced
    # reward (paper §4.3, §7; docs/design.md#reward-variants)
    "reward": "paper",  # "paper": as written; "frames": the lane term paid per frame of road; "progress": route gained × lane × clearance (CaRL's form)
    "alpha": 1.0,  # speed-change weight
    "beta": 1.0,  # lane-reward weight
    "mu": 1.0,  # lane-alignment weight inside reward_lane
    "nu": 1.0,  # lane-centring weight inside reward_lane
    "delta": 0.1,  # intersection penalty weight
    "threshold": 0.2,  # M at or above it flips the sign of the speed and lane terms
    "collision_threshold": 0.5,  # M′ above it ends the episode (collision)
    # episode end
    "rest_limit": 5,  # more than this many consecutive f = 0 steps ends the episode
    # chunks and train/test (paper §5.2)
    "mode": "train",  # "train": random init on train chunks; "test": fixed init over the whole video
    "chunk_size": 100,  # frames per chunk (sliding window)
    "chunk_stride": 100,  # 0 < stride ≤ chunk_size
    "train_episode": "chunk",  # "chunk": a training episode ends with its chunk (the paper's); "run": it plays on through the training chunks after it, to the first test chunk or the clip's end
    "max_chunks": None,  # keep at most this many chunks (None: all)
    "test_fraction": 0.2,  # share of chunks labelled test (seeded split)
    "split_seed": 0,  # seed of the train/test split of the chunks
    # a collection of clips (video=[...] or a folder; docs/design.md#chunks)
    "split": "chunk",  # "chunk": each clip's chunks split as above; "clip": the clips in test_clips held out whole
    "test_clips": None,  # with split="clip": the clips (names or paths) held out for test
    "clip_weights": None,  # None: a training reset draws uniformly over all training chunks; {clip: weight}: a clip by weight (unnamed clips weigh 1), then one of its chunks
    # perception
    "perception": "auto",  # "auto": an existing cache of the video, else the model-free one (Hough lanes); or a config dict
    "cache_dir": None,  # perception cache directory (None: $VIDEODRIVE_CACHE_DIR or ~/.cache/videodrive)
}

#: The working frame size and the agent box height every tool defaults to, taken from
#: :data:`DEFAULT_CONFIG` so that perception, caches, overlays and the env agree on one value.
DEFAULT_W: int = DEFAULT_CONFIG["w"]
DEFAULT_AGENT_HEIGHT: float = DEFAULT_CONFIG["agent_height"]

MOTIONS = ("consistent", "paper")
STEERINGS = tuple(STEERING_FUNCTIONS)
REWARDS = tuple(REWARD_FUNCTIONS)
MODES = ("train", "test")
SPLITS = ("chunk", "clip")
#: Whose view the observation, the reward and the ending read: the recorded camera's, or the agent's
#: (:mod:`videodrive.envs.agent_view`).
VIEWS = ("recorded", "agent")


def make_config(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The defaults with ``overrides`` merged in, validated."""
    config = dict(DEFAULT_CONFIG)
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(DEFAULT_CONFIG))
    if unknown:
        raise ConfigError(
            f"unknown VideoDrive-v0 config key(s) {unknown}; valid keys are {sorted(DEFAULT_CONFIG)}"
        )
    config.update(overrides)
    _validate(config)
    return config


def rules(c: Mapping[str, Any]) -> dict[str, Rule]:
    """The rule of every key of :data:`DEFAULT_CONFIG`, in the order they are checked (a bound read from another key
    is checked after it). Only ``w`` and ``chunk_size`` are read from ``c``, so another env's config that shares
    keys with this one (SynthLoop-v0's) takes their rules from here."""
    w, size = c["w"], c["chunk_size"]
    between_0_and_w = number(lambda v: 0 < v < w, f"between 0 and w={w}")
    return {
        "w": integer(32),
        "f_max": integer(1),
        "agent_width": between_0_and_w,
        "agent_height": between_0_and_w,
        "motion": one_of(MOTIONS),
        "steering": one_of(STEERINGS),
        "reward": one_of(REWARDS),
        "lane_edges": one_of(LANE_EDGES),
        "lane_centre": one_of(LANE_CENTRES),
        "train_episode": one_of(TRAIN_EPISODES),
        "view": one_of(VIEWS),
        "mode": one_of(MODES),
        **{key: non_negative() for key in ("alpha", "beta", "mu", "nu", "delta", "pixels_per_frame")},
        "threshold": unit_interval(),
        "collision_threshold": unit_interval(),
        "rest_limit": integer(0),
        "chunk_size": integer(2),
        "chunk_stride": of_type(int, f"an integer with 0 < stride ≤ chunk_size={size}", lambda v: 0 < v <= size),
        "max_chunks": optional(integer(1)),
        "test_fraction": unit_interval(closed=False),
        "split_seed": integer(0),
        "perception": of_type((str, Mapping), "'auto' or a perception config dict",
                              lambda v: v == "auto" or isinstance(v, Mapping)),
        "cache_dir": optional(of_type((str, os.PathLike), "a directory path")),
        "split": one_of(SPLITS),
        "test_clips": optional(sequence_of((list, tuple), of_type((str, os.PathLike), "a clip name or path"),
                                           lambda v: len(v) > 0, "a non-empty list of clip names or paths")),
        "clip_weights": optional(mapping_of(of_type(str, "a clip name"), non_negative(),
                                            "a dict {clip name: weight ≥ 0}")),
    }


def _validate(c: dict[str, Any]) -> None:
    check(rules(c), c, "config ")
    if c["split"] == "clip" and c["test_clips"] is None:
        raise ConfigError("config split='clip' needs test_clips=[clip, …]: the clips held out for test")
    if c["split"] == "chunk" and c["test_clips"] is not None:
        raise ConfigError(
            "config test_clips is only read with split='clip' (split='chunk' splits every clip's chunks); "
            "pass split='clip' to hold those clips out"
        )
