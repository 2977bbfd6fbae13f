"""One way to check a config: VideoDrive-v0's, both highway adapters' and a bench profile's refuse the same bad values.

The numeric keys are read from each config's defaults, so a key added without a rule fails here. A bad value (a bool,
NaN, ±inf, a number written as a string, a negative size) is one :class:`ConfigError` naming the key, the value and
what is valid; a valid value is passed on as given.
"""

from __future__ import annotations

import math
import re
from typing import Any

import gymnasium as gym
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import videodrive  # noqa: F401  (registers the envs)
from videodrive.bench.profiles import PROFILE_KEYS, load_profile
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.chunks import TRAIN_EPISODES
from videodrive.envs.config import DEFAULT_CONFIG, REWARDS, VIEWS, make_config
from videodrive.envs.lane_steadiness import LANE_EDGES
from videodrive.envs.mdp import LANE_CENTRES
from videodrive.envs.config_rules import Rule, check, integer, optional, sequence_of
from videodrive.envs.errors import ConfigError
from videodrive.envs.highway import HIGHWAY_META_ID, TORCS_OVAL_ID
from videodrive.envs.highway import meta, torcs

VIDEO_ID = "videodrive/VideoDrive-v0"
MISSING_VIDEO = "no-such-clip.mp4"  # the config is checked before the video is opened


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def numeric_keys(defaults: dict[str, Any], *optional_numbers: str) -> list[str]:
    """The keys whose default is a number, and those named (a number whose default is None)."""
    return sorted([k for k, v in defaults.items() if is_number(v)] + list(optional_numbers))


ENV_KEYS = numeric_keys(DEFAULT_CONFIG, "max_chunks")
TORCS_KEYS = numeric_keys(torcs.DEFAULT_CONFIG)
META_KEYS = numeric_keys(meta.DEFAULT_CONFIG)
PROFILE_NUMERIC_KEYS = numeric_keys({k: default for k, (default, _) in PROFILE_KEYS.items()})


def make_env(**config: Any) -> None:
    gym.make(VIDEO_ID, video=MISSING_VIDEO, **config)


def make_torcs(**config: Any) -> None:
    gym.make(TORCS_OVAL_ID, **config)


def make_meta(**config: Any) -> None:
    gym.make(HIGHWAY_META_ID, **config)


def make_profile(**config: Any) -> None:
    load_profile("smoke").with_overrides(**config)


TARGETS = {"VideoDrive-v0": (make_env, ENV_KEYS), "TorcsOval-v0": (make_torcs, TORCS_KEYS),
           "HighwayMeta-v0": (make_meta, META_KEYS), "profile": (make_profile, PROFILE_NUMERIC_KEYS)}

bad_numbers = st.one_of(
    st.booleans(),
    st.sampled_from([math.nan, math.inf, -math.inf]),
    st.one_of(st.integers(0, 300), st.floats(0, 300)).map(str),  # "0.2", "40": a number written as a string
    st.integers(max_value=-1),
    st.floats(max_value=-1e-6, allow_nan=False, allow_infinity=False),  # a negative size or weight
)


def assert_refused(build, key: str, value: Any) -> None:
    with pytest.raises(ConfigError) as err:
        build(**{key: value})
    message = str(err.value)
    assert f"{key}={value!r} is invalid: it must be " in message, message


@pytest.mark.parametrize("target", sorted(TARGETS))
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_every_numeric_key_refuses_a_bool_nan_a_string_or_a_negative_value(target, data):
    build, keys = TARGETS[target]
    key = data.draw(st.sampled_from(keys), label="key")
    assert_refused(build, key, data.draw(bad_numbers, label="value"))


@settings(max_examples=60, deadline=None)
@given(bad=bad_numbers, at=st.integers(0, 3))
def test_a_bad_target_speed_is_refused(bad, at):
    speeds = list(meta.DEFAULT_CONFIG["target_speeds"])
    speeds[at % len(speeds)] = bad
    assert_refused(make_meta, "target_speeds", speeds)


def test_the_numeric_keys_are_found():
    assert {"w", "f_max", "alpha", "threshold", "agent_width", "chunk_size", "max_chunks", "split_seed"} <= set(ENV_KEYS)
    assert {"w", "map_range", "rest_speed", "steering_deg", "max_speed", "duration"} <= set(TORCS_KEYS)
    assert {"w", "alpha", "threshold", "rest_limit"} <= set(META_KEYS) and "steering_deg" not in META_KEYS
    assert PROFILE_NUMERIC_KEYS == ["episodes", "seeds", "window"]


class Unknown:
    """A value no rule accepts."""

    def __repr__(self) -> str:
        return "Unknown()"


@pytest.mark.parametrize(
    "build, keys",
    [
        (make_env, sorted(DEFAULT_CONFIG)),
        (make_torcs, sorted(torcs.DEFAULT_CONFIG)),
        (make_meta, sorted(meta.DEFAULT_CONFIG)),
        (make_profile, sorted(PROFILE_KEYS)),
    ],
    ids=["VideoDrive-v0", "TorcsOval-v0", "HighwayMeta-v0", "profile"],
)
def test_every_key_has_a_rule(build, keys):
    for key in keys:
        assert_refused(build, key, Unknown())


@pytest.mark.parametrize(
    "key, value, must",
    [
        ("f_max", True, "an integer ≥ 1"),
        ("alpha", math.nan, "a number ≥ 0"),
        ("threshold", "0.2", "in [0, 1]"),
        ("agent_width", "40", "between 0 and w=224"),
        ("chunk_stride", 150, "an integer with 0 < stride ≤ chunk_size=100"),
    ],
)
def test_the_env_names_key_value_and_what_is_valid(key, value, must):
    with pytest.raises(ConfigError, match=f"^{re.escape(f'config {key}={value!r} is invalid: it must be {must}')}$"):
        make_config({key: value})


def test_valid_values_are_passed_on_as_given():
    given_values = {"alpha": 2, "threshold": 0.3, "agent_width": 30, "max_chunks": 4, "cache_dir": None, "w": 64}
    config = make_config(given_values)
    assert all(config[k] == v and type(config[k]) is type(v) for k, v in given_values.items())
    assert make_config() == DEFAULT_CONFIG
    env = gym.make(TORCS_OVAL_ID, max_speed=15, rest_speed=1)
    assert type(env.unwrapped.config["max_speed"]) is int and env.unwrapped.config["rest_speed"] == 1
    env.close()


def test_a_profile_without_optional_keys_takes_the_one_set_of_defaults(tmp_path):
    path = tmp_path / "minimal.toml"
    path.write_text('envs = ["synthetic:straight-day"]\nagents = ["random"]\n')
    profile = load_profile(path)
    for key, (default, _meaning) in PROFILE_KEYS.items():
        if key not in ("envs", "agents"):
            assert getattr(profile, key) == default, key
    path.write_text('envs = ["synthetic:straight-day"]\nagents = ["random"]\nepisodes = nan\n')
    with pytest.raises(ConfigError, match=r"profile 'minimal': episodes=nan is invalid: it must be an integer ≥ 1"):
        load_profile(path)


# ------------------------------------------------------------------ the rules themselves
def test_a_rule_refuses_bool_unless_it_names_bool_and_never_converts():
    flag = Rule((bool,), lambda v: True, "true or false")
    assert flag.accepts(True) and not flag.accepts(1)
    assert not integer(0).accepts(True) and integer(0).accepts(0) and not integer(0).accepts(0.0)
    assert optional(integer(1)).accepts(None) and not optional(integer(1)).accepts(0)
    assert optional(integer(1)).must == "None or an integer ≥ 1"
    speeds = sequence_of((list,), integer(0), lambda v: len(v) > 0, "a non-empty list")
    assert speeds.accepts([0, 1]) and not speeds.accepts([]) and not speeds.accepts([0, False]) and not speeds.accepts((1,))
    config = {"n": 3}
    check({"n": integer(1)}, config, "here: ")
    assert config == {"n": 3} and type(config["n"]) is int
    with pytest.raises(ConfigError, match=r"^here: n=3 is invalid: it must be an integer ≥ 4$"):
        check({"n": integer(4)}, config, "here: ")


#: VideoDrive-v0's keys that name one of a few choices, and the choices.
NAMED_CHOICES = {"reward": REWARDS, "lane_edges": LANE_EDGES, "lane_centre": LANE_CENTRES, "train_episode": TRAIN_EPISODES,
                 "view": VIEWS}


@pytest.mark.parametrize("key", NAMED_CHOICES)
@pytest.mark.parametrize("value", ["nope", "capitalised", "", 1, None, True, "listed"])
def test_a_named_choice_refuses_an_unknown_name_or_another_type_naming_the_valid_ones(key, value):
    valid = NAMED_CHOICES[key]
    value = {"capitalised": valid[0].capitalize(), "listed": [valid[0]]}.get(value, value) if isinstance(value, str) else value
    message = f"config {key}={value!r} is invalid: it must be one of {list(valid)}"
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        make_config({key: value})
    with pytest.raises(ConfigError, match=re.escape(message)):
        gym.make(VIDEO_DRIVE_ID, video="no-such-clip.mp4", **{key: value})  # checked before the video is opened
