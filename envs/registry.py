"""Every env with the videodrive layout, by name: the built-in ones and the adapters of other packages.

A package adds an env by declaring an entry point in the group :data:`ENTRY_POINT_GROUP` (``videodrive.envs``)
whose name is the env's name (``Toy-v0``) and whose value is a gymnasium env class or a callable returning an
env (``toy_adapter:ToyEnv``); see ``docs/adapters.md``. :func:`register_entry_points` (run by ``import
videodrive``) builds each one once with its defaults, checks its spaces against :mod:`videodrive.envs.layout`
and registers it with gymnasium as ``videodrive/<name>``, or refuses it, saying what differs. ``videodrive
envs`` lists them all; ``videodrive bench --envs NAME`` plays them.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass
from importlib import metadata
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

from videodrive.envs import SYNTH_LOOP_ID, VIDEO_DRIVE_ID, layout
from videodrive.envs.errors import ConfigError, LayoutError
from videodrive.envs.highway import ADAPTERS

#: The entry-point group through which installed packages add envs.
ENTRY_POINT_GROUP = "videodrive.envs"
#: The gymnasium namespace of every videodrive env.
NAMESPACE = "videodrive"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.]*-v\d+$")


@dataclass(frozen=True)
class EnvEntry:
    """One env known by name: where it comes from and whether it was registered."""

    name: str  # e.g. "TorcsOval-v0"
    source: str  # "videodrive" or "<distribution> <version> (<module:attr>)"
    refused: str | None = None  # why registration refused it (its spaces, a failing import, a taken name)

    @property
    def env_id(self) -> str:
        return f"{NAMESPACE}/{self.name}"


_BUILTIN = {
    env_id.split("/", 1)[1]: EnvEntry(env_id.split("/", 1)[1], "videodrive")
    for env_id in (VIDEO_DRIVE_ID, *ADAPTERS, SYNTH_LOOP_ID)
}
_PLUGINS: dict[str, EnvEntry] = {}


def layout_differences(observation_space: spaces.Space, action_space: spaces.Space) -> list[str]:
    """What keeps these spaces from the videodrive layout (empty when they fit it).

    The layout: ``Dict(map=Box(0, 255, (2, H, W), uint8), scalars=Box(0, 1, (6,), float32))`` observations and
    ``MultiDiscrete([n_speeds, n_angles])`` actions (:mod:`videodrive.envs.layout`).
    """
    out = []
    if not isinstance(action_space, spaces.MultiDiscrete) or action_space.shape != (2,):
        out.append(f"action space is {action_space}, the layout's is MultiDiscrete([n_speeds, n_angles])")
    if not isinstance(observation_space, spaces.Dict):
        return [*out, f"observation space is {observation_space}, the layout's is Dict(map, scalars)"]
    keys = set(observation_space.spaces)
    if keys != {"map", "scalars"}:
        out.append(f"observation keys are {sorted(keys)}, the layout's are ['map', 'scalars']")
    shape = getattr(observation_space.spaces.get("map"), "shape", None)
    h, w = (shape[1], shape[2]) if shape is not None and len(shape) == 3 else (1, 1)
    for key, want in layout.observation_space(h, w).spaces.items():
        got = observation_space.spaces.get(key)
        if got is None:
            continue
        if not (isinstance(got, spaces.Box) and got.shape == want.shape and got.dtype == want.dtype
                and np.all(got.low == want.low) and np.all(got.high == want.high)):
            out.append(f"observation '{key}' is {got}, the layout's is {want}")
    return out


def _check(env: Any) -> list[str]:
    return layout_differences(getattr(env, "observation_space", None), getattr(env, "action_space", None))


def register_adapter(name: str, entry_point: Any, source: str) -> EnvEntry:
    """Register the env ``entry_point`` (class or factory) as ``videodrive/<name>`` if its spaces fit the layout.

    It is built once with its defaults and closed. Returns the entry; a refused one carries the reason and is
    not registered with gymnasium.
    """
    if not _NAME.match(name):
        return _refuse(name, source, f"its name {name!r} is not of the form Name-v<N>")
    if name in _BUILTIN:
        return _refuse(name, source, f"the name {name!r} is a built-in videodrive env")
    try:
        env = entry_point()
    except Exception as exc:  # noqa: BLE001 - a broken plugin is reported, never raised at import
        return _refuse(name, source, f"building it with its defaults failed: {type(exc).__name__}: {exc}")
    try:
        differences = _check(env)
    finally:
        close = getattr(env, "close", None)
        if callable(close):
            close()
    if differences:
        return _refuse(name, source, "its spaces do not fit the videodrive layout: " + "; ".join(differences))
    entry = EnvEntry(name, source)
    _PLUGINS[name] = entry
    if entry.env_id not in registry:
        register(id=entry.env_id, entry_point=entry_point)
    return entry


def _refuse(name: str, source: str, reason: str) -> EnvEntry:
    entry = EnvEntry(name, source, reason)
    _PLUGINS[name] = entry
    warnings.warn(f"videodrive: env {name!r} from {source} refused: {reason}", stacklevel=3)
    return entry


def register_entry_points() -> list[EnvEntry]:
    """Register every env of the ``videodrive.envs`` entry-point group not seen yet in this process."""
    done = []
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name in _PLUGINS:
            continue
        dist = f"{ep.dist.name} {ep.dist.version}" if ep.dist is not None else "an unknown distribution"
        source = f"{dist} ({ep.value})"
        try:
            target = ep.load()
        except Exception as exc:  # noqa: BLE001
            done.append(_refuse(ep.name, source, f"loading {ep.value} failed: {type(exc).__name__}: {exc}"))
            continue
        done.append(register_adapter(ep.name, target, source))
    return done


def entries() -> list[EnvEntry]:
    """Every env known by name: the built-in ones first, then the entry points', in name order."""
    return [*_BUILTIN.values(), *sorted(_PLUGINS.values(), key=lambda e: e.name)]


def _bare(name: str) -> str:
    return name[len(NAMESPACE) + 1:] if name.startswith(NAMESPACE + "/") else name


def is_env_name(spec: str) -> bool:
    """Whether ``spec`` names an env (``Name-vN``, ``videodrive/Name-vN``) rather than a video."""
    return bool(_NAME.match(_bare(spec)))


def resolve(name: str) -> str:
    """The gymnasium id of the env called ``name`` (``TorcsOval-v0`` or ``videodrive/TorcsOval-v0``).

    An unknown name lists the registered ones; a refused adapter says why it was refused.
    """
    bare = _bare(name)
    entry = _BUILTIN.get(bare) or _PLUGINS.get(bare)
    if entry is None:
        known = [e.name for e in entries() if e.refused is None]
        raise ConfigError(
            f"unknown env {name!r}; the registered envs are {known} (a video path or synthetic:<scenario> "
            f"plays VideoDrive-v0; another package adds envs through the {ENTRY_POINT_GROUP!r} entry points)"
        )
    if entry.refused is not None:
        raise LayoutError(f"env {name!r} from {entry.source} was refused at registration: {entry.refused}")
    return entry.env_id
