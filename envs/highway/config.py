"""The highway-env adapters' configuration: one dict of documented defaults per adapter (highway-env style).

An adapter's config is highway-env's own config of the env it wraps, updated with the adapter's
:data:`COMMON_DEFAULTS` and its own keys (:data:`videodrive.envs.highway.torcs.DEFAULT_CONFIG`,
:data:`videodrive.envs.highway.meta.DEFAULT_CONFIG`), updated with what the caller passes. A key that neither
the adapter nor highway-env knows is an error, as is one the adapter sets itself (``observation``, ``action``:
they are the videodrive layout).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from videodrive.envs.config import DEFAULT_CONFIG as VIDEO_DEFAULTS
from videodrive.envs.config_rules import Rule, check, integer, non_negative, number, one_of, unit_interval
from videodrive.envs.errors import ConfigError

#: Keys both adapters understand: the map, the scalars, the reward and the end of an episode.
COMMON_DEFAULTS: dict[str, Any] = {
    # observation
    "w": VIDEO_DEFAULTS["w"],  # map size: the map is (2, w, w), as the video env's
    "map_range": 50.0,  # metres the map covers ahead of the ego and across it; its scale is w / map_range px/m
    "lookahead": 8.0,  # θ_lane is the heading of the ego's lane this many metres ahead, relative to the ego's
    "overlap_ahead": 10.0,  # M is the share of the ego's footprint stretched this far ahead (m) that vehicles cover
    # reward (paper §4.3, §7; docs/design.md#reward)
    "reward": "paper",  # "paper": the video env's reward shape; "native": highway-env's own reward
    "alpha": VIDEO_DEFAULTS["alpha"],  # speed-change weight
    "beta": VIDEO_DEFAULTS["beta"],  # lane-reward weight
    "mu": VIDEO_DEFAULTS["mu"],  # lane-alignment weight inside reward_lane
    "nu": VIDEO_DEFAULTS["nu"],  # lane-centring weight inside reward_lane
    "delta": VIDEO_DEFAULTS["delta"],  # overlap penalty weight (a collision counts as M′ = 1)
    "threshold": VIDEO_DEFAULTS["threshold"],  # M at or above it flips the sign of the speed and lane terms
    # episode end (docs/design.md#termination)
    "rest_limit": VIDEO_DEFAULTS["rest_limit"],  # more than this many consecutive resting steps ends the episode
    "rest_speed": 0.5,  # m/s: a step ending slower than this is a resting step
}

#: Keys of highway-env's config that an adapter sets itself and a caller may not.
OWNED_KEYS = ("observation", "action")
REWARDS = ("paper", "native")


def check_overrides(
    env_name: str, overrides: Mapping[str, Any], adapter_keys: Iterable[str], highway_keys: Iterable[str]
) -> None:
    """Refuse a key that neither the adapter nor highway-env knows, and the keys the adapter owns."""
    owned = sorted(set(overrides) & set(OWNED_KEYS))
    if owned:
        raise ConfigError(
            f"{env_name} config key(s) {owned} are set by the adapter (they are the videodrive observation/action "
            f"layout); leave them out, or use the highway-env env directly"
        )
    mine, theirs = set(adapter_keys), set(highway_keys) - set(OWNED_KEYS)
    unknown = sorted(set(overrides) - mine - theirs)
    if unknown:
        raise ConfigError(
            f"unknown {env_name} config key(s) {unknown}: neither the adapter nor highway-env knows them; "
            f"the adapter's keys are {sorted(mine)}, highway-env's are {sorted(theirs - mine)}"
        )


#: The rules of :data:`COMMON_DEFAULTS` (:mod:`videodrive.envs.config_rules`); each adapter adds its own keys' ``RULES``.
COMMON_RULES: dict[str, Rule] = {
    "w": integer(32),
    "map_range": number(lambda v: v > 0, "a number of metres > 0"),
    "lookahead": non_negative("a number of metres ≥ 0"),
    "overlap_ahead": non_negative("a number of metres ≥ 0"),
    "reward": one_of(REWARDS),
    **{k: non_negative() for k in ("alpha", "beta", "mu", "nu", "delta")},
    "threshold": unit_interval(),
    "rest_limit": integer(0),
    "rest_speed": non_negative("a speed (m/s) ≥ 0"),
}


def validate(env_name: str, c: Mapping[str, Any], extra: Mapping[str, Rule]) -> None:
    """Check the adapter's own values: :data:`COMMON_RULES`, then ``extra``, the adapter's rules of its own keys."""
    check({**COMMON_RULES, **extra}, c, f"{env_name} config ")
