"""Bench profiles: which envs, agents, preset, episodes and seeds a ``videodrive bench`` run covers.

A profile is a TOML file; the built-in ones live in ``bench/profiles/`` and are named by their stem
(``smoke``, ``default``, ``paper``); any other path to a ``.toml`` file works too. Every key, its default
and its meaning is in :data:`PROFILE_KEYS`; an unknown key is an error that lists the valid ones, before
anything runs. Command-line flags (``--envs``, ``--agents``, ``--seeds``, ``--episodes``, ``--preset``)
override the profile's values.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import MISSING, Field, dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from videodrive.bench.env_specs import profile_env
from videodrive.envs.config_rules import Rule, check, integer, of_type
from videodrive.envs.errors import ConfigError


def _key(meaning: str, rule: Rule, default: Any = MISSING, factory: Any = MISSING) -> Any:
    """A :class:`Profile` field: its default (or ``factory``), its meaning, its rule."""
    return field(default=default, default_factory=factory, metadata={"meaning": meaning, "rule": rule})


def _names(what: str) -> Rule:
    """A non-empty list of strings (a profile's lists are tuples once loaded)."""
    return of_type(tuple, f"a non-empty list of {what}", lambda v: bool(v) and all(isinstance(e, str) for e in v))


BUILTIN_DIR = "profiles"


@dataclass(frozen=True)
class Profile:
    """A resolved profile; each field's default, meaning and rule is defined here once (:data:`PROFILE_KEYS`)."""

    name: str
    envs: tuple[str, ...] = _key("env specs: a real clip's stem in the data folder's videos/ (e.g. 'desert'), a video "
                                 "path, 'synthetic:<scenario>', a registered env name ('TorcsOval-v0'), or a clip "
                                 "collection: 'clips:<folder>', a list of clips, or a table {clips = '<folder>' | "
                                 "[clips], split = 'clip', test_clips = [clips]} (bench/env_specs.py)",
                                 _names("env specs"))
    agents: tuple[str, ...] = _key("agent names (videodrive.agents.AGENTS)", _names("agent names"))
    description: str = _key("one paragraph: what the profile covers and how long it takes on 2 CPU cores",
                            of_type(str, "a string"), "")
    fallback_envs: tuple[str, ...] = _key("envs played instead of the real clips when no data folder (or clip) is found",
                                          of_type(tuple, "a list of env specs",
                                                  lambda v: all(isinstance(e, str) for e in v)), ())
    preset: str = _key("the learners' preset (videodrive.agents.presets.PRESETS)", of_type(str, "a preset name"), "fast")
    episodes: int = _key("training episodes per run", integer(1), 50)
    seeds: int = _key("number of seeds per (env, agent): seeds 0..seeds-1", integer(1), 3)
    window: int = _key("Table 1 averages the last `window` training episodes (the paper: 50)", integer(1), 50)
    test: bool = _key("play the whole video once with the fixed test initialisation after training (Table 2)",
                      of_type(bool, "true or false"), True)
    closed_loop_test: bool = _key(
        "a run trained on synthetic:<scenario> also plays its test episode in loop:<scenario>, the closed loop of the "
        "same world (SynthLoop-v0, the same MDP keys): how far what was learned on the recorded clip carries when the "
        "world answers (the closed-loop table)", of_type(bool, "true or false"), False)
    env_config: dict[str, Any] = _key("config keys for every VideoDrive-v0 env (e.g. max_chunks)",
                                      of_type(dict, "a table of VideoDrive-v0 config keys"), factory=dict)
    adapter_config: dict[str, dict[str, Any]] = _key(
        "config keys for every adapter env, by env name: {'TorcsOval-v0': {...}}",
        of_type(dict, "a table of env name → config table", lambda v: all(isinstance(t, dict) for t in v.values())),
        factory=dict)
    agent_options: dict[str, Any] = _key(
        "agent config keys, each given to every agent of the profile whose config has it: {channels_last = true} "
        "runs the learners' convolutions channels-last (faster on a CPU, other floats: docs/design.md); a table "
        "under an agent's name holds keys for that agent alone, on top: {\"pg-ma\" = {gamma = 0.9}}; a key no "
        "agent of the profile has is refused", of_type(dict, "a table of agent config keys"), factory=dict)
    clip_agent_options: dict[str, Any] = _key(
        "agent config keys for the runs on VideoDrive-v0's clips alone (real or synthetic clips and clip collections, "
        "the envs env_config is for; not the adapters or closed loops), on top of agent_options and in its form",
        of_type(dict, "a table of agent config keys"), factory=dict)
    detector: str = _key("the object detector for real clips, relative to the data folder's models/",
                         of_type(str, "a model file name"), "yolo-fastest-1.1/yolo-fastest-1.1-320.onnx")
    lanes: str = _key("the lane backend for real clips", of_type(str, "a lane backend name"), "hough")

    def with_overrides(self, **overrides: Any) -> Profile:
        """The profile with the given fields replaced (``None`` values are ignored)."""
        values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in overrides.items() if v is not None}
        profile = replace(self, **_env_entries(values, self.name))
        profile.validate()
        return profile

    def validate(self) -> None:
        """Raise :class:`ConfigError` for a value that cannot work (names are checked by the harness)."""
        check(RULES, self.__dict__, f"profile {self.name!r}: ")

    def to_dict(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def _default(f: Field) -> Any:
    """A field's default, built from its factory where it has one; None where it has none."""
    if f.default is not MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not MISSING else None


_FIELDS = [f for f in fields(Profile) if f.name != "name"]
#: Every profile key: (default, meaning). ``envs`` and ``agents`` have no default (None): a profile names them.
PROFILE_KEYS: dict[str, tuple[Any, str]] = {f.name: (_default(f), f.metadata["meaning"]) for f in _FIELDS}
#: Every profile key's rule (:mod:`videodrive.envs.config_rules`), in the order :meth:`Profile.validate` checks them.
RULES: dict[str, Rule] = {f.name: f.metadata["rule"] for f in _FIELDS}


def _env_entries(values: dict[str, Any], name: str) -> dict[str, Any]:
    """``values`` with each entry of ``envs`` and ``fallback_envs`` as its spec string
    (:func:`~videodrive.bench.env_specs.profile_env`: a collection's list or table becomes its ``clips:`` spec)."""
    out = dict(values)
    for key in ("envs", "fallback_envs"):
        if isinstance(out.get(key), tuple):
            out[key] = tuple(profile_env(e, f"profile {name!r}: {key}") for e in out[key])
    return out


def builtin_profiles() -> list[str]:
    """Names of the profiles that ship with videodrive."""
    folder = resources.files("videodrive.bench") / BUILTIN_DIR
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def load_profile(name_or_path: str | os.PathLike[str]) -> Profile:
    """The profile named ``smoke``/``default``/``paper`` (built in) or stored at a ``.toml`` path.

    :raises ConfigError: an unknown name (the valid ones listed), a file that is not TOML, an unknown key (the
        valid keys listed) or an invalid value.
    """
    text_name = str(name_or_path)
    if text_name.endswith(".toml") or os.sep in text_name:
        path = Path(text_name)
        if not path.is_file():
            raise ConfigError(f"profile file {path} does not exist; give one of {builtin_profiles()} or a .toml file")
        text, name = path.read_text(), path.stem
    else:
        if text_name not in builtin_profiles():
            raise ConfigError(f"unknown profile {text_name!r}; choose one of {builtin_profiles()} or give a .toml file")
        text = (resources.files("videodrive.bench") / BUILTIN_DIR / f"{text_name}.toml").read_text()
        name = text_name
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"profile {name!r} is not valid TOML: {exc}") from None
    unknown = sorted(set(raw) - set(PROFILE_KEYS))
    if unknown:
        raise ConfigError(f"profile {name!r}: unknown key(s) {unknown}; valid keys are {sorted(PROFILE_KEYS)}")
    missing = [k for k in ("envs", "agents") if k not in raw]
    if missing:
        raise ConfigError(f"profile {name!r} must name {missing}")
    values = {k: (tuple(v) if isinstance(v, list) else v) for k, v in raw.items()}
    profile = Profile(name=name, **_env_entries(values, name))
    profile.validate()
    return profile
