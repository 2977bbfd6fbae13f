"""SynthLoop-v0's configuration: one dict of documented defaults (highway-env style), checked by typed rules.

``gymnasium.make("videodrive/SynthLoop-v0", **config)`` merges the given keys over :data:`DEFAULT_CONFIG`; an
unknown key, or a value its rule (:mod:`videodrive.envs.config_rules`) refuses, raises
:class:`~videodrive.envs.errors.ConfigError` naming the valid choices. The keys it shares with VideoDrive-v0 have
VideoDrive-v0's defaults, meanings and rules (:mod:`videodrive.envs.config`); the others say which world it plays.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from videodrive.envs.config import DEFAULT_CONFIG as VIDEO_DRIVE_CONFIG
from videodrive.envs.config import rules as video_drive_rules
from videodrive.envs.config_rules import Rule, check, integer, one_of
from videodrive.envs.errors import ConfigError
from videodrive.envs.synth.scenarios import SCENARIOS

#: What the traffic does: "react" (its car-following reacts to the ego car where the agent drives it) or
#: "replay" (it moves as in the scenario's clip, ignoring the agent).
TRAFFIC_MODES = ("react", "replay")
#: How l_lane and r_lane are formed: "lane" (the two painted lines of the lane the episode started in, seen from
#: the current pose: leaving it ends the episode off the road, as leaving the recording car's lane does on a recorded
#: clip), "road" (the outermost rendered lanes, whichever side of the image centre:
#: :func:`~videodrive.envs.mdp.road_extremes`: only leaving the carriageway ends it) or "raw" (the paper's split at
#: the image centre, :func:`~videodrive.envs.mdp.lane_extremes`, which a camera riding with the agent never leaves).
LANE_EDGES = ("lane", "road", "raw")
#: Which θ_lane the motion formula and the lane reward measure the agent's heading θ′ against: "road" (the road's
#: direction where the car is: θ_lane seen from the middle of the road, as the recorded clip reads it, so a heading
#: along the road keeps the car's lateral place) or "view" (θ_lane of the agent's own view, whose lanes lean as the
#: camera leaves the middle, so a held heading settles where the lanes lean as much: an image-space feedback no car has).
HEADING_REFERENCES = ("road", "view")

#: The VideoDrive-v0 keys SynthLoop-v0 takes, with VideoDrive-v0's defaults and meanings (envs/config.py). Not
#: taken: the perception and cache keys (the ground truth is computed, not perceived), the clip collection's keys
#: (one world), VideoDrive-v0's ``lane_edges`` choices (SynthLoop-v0 has its own, :data:`LANE_EDGES`) and its ``view``
#: (SynthLoop-v0's camera always rides with the agent).
SHARED_KEYS = (
    "w", "agent_width", "agent_height", "lane_centre", "f_max", "steering", "motion", "pixels_per_frame", "reward", "alpha",
    "beta", "mu", "nu", "delta", "threshold", "collision_threshold", "rest_limit", "mode", "chunk_size",
    "chunk_stride", "train_episode", "max_chunks", "test_fraction", "split_seed",
)

#: Every key SynthLoop-v0 understands, its default, and what it means.
DEFAULT_CONFIG: dict[str, Any] = {
    # the world (docs/design.md#closed-loop)
    "scenario": "straight-day",  # the synthetic scenario whose world is played (envs/synth/scenarios.py)
    "world_seed": 0,  # seed of its road and traffic; 0: the world of the scenario's built-in clip
    # "react": the traffic's car-following reacts to the ego car the agent drives; "replay": it moves as in the clip
    "traffic": "react",
    # "lane": l_lane, r_lane are the lines of the lane the episode started in; "road": the outermost rendered lanes;
    # "raw": the paper's split at the image centre (docs/design.md#closed-loop)
    "lane_edges": "lane",
    # "road": θ′ is measured against the road's direction (the recorded clip's θ_lane); "view": against the view's
    "heading_reference": "road",
    # the rest as in VideoDrive-v0 (envs/config.py): frame and agent, actions, motion, reward, episode end, chunks
    **{key: VIDEO_DRIVE_CONFIG[key] for key in SHARED_KEYS},
}


def rules(c: Mapping[str, Any]) -> dict[str, Rule]:
    """The rule of every key, in the order they are checked: VideoDrive-v0's for the shared keys, then the world's."""
    shared = video_drive_rules(c)
    return {
        **{key: shared[key] for key in shared if key in SHARED_KEYS},
        "scenario": one_of(SCENARIOS),
        "world_seed": integer(0),
        "traffic": one_of(TRAFFIC_MODES),
        "lane_edges": one_of(LANE_EDGES),
        "heading_reference": one_of(HEADING_REFERENCES),
    }


def shared_config(video_config: Mapping[str, Any]) -> dict[str, Any]:
    """The keys of a VideoDrive-v0 config that SynthLoop-v0 takes (:data:`SHARED_KEYS`), so that a closed loop over a
    synthetic world plays the MDP its recorded clip is played with; the others (perception, cache, clips,
    ``lane_edges``) are VideoDrive-v0's alone."""
    return {key: value for key, value in video_config.items() if key in SHARED_KEYS}


def make_config(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The defaults with ``overrides`` merged in, validated."""
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(DEFAULT_CONFIG))
    if unknown:
        raise ConfigError(f"unknown SynthLoop-v0 config key(s) {unknown}; valid keys are {sorted(DEFAULT_CONFIG)}")
    config = {**DEFAULT_CONFIG, **overrides}
    check(rules(config), config, "config ")
    return config
