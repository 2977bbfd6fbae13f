"""What a run records about where it came from (package versions, the git revision, the perception cache), and how
a store's record differs from this code (:func:`version_differences`, :func:`store_notes`)."""

from __future__ import annotations

import json
import os
import platform
import re
import subprocess
from collections import Counter
from collections.abc import Iterable, Mapping
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

import videodrive.envs.perception  # noqa: F401  (registers the built-in backends, whose versions a record is checked against)
from videodrive.envs.cache import SCHEMA_VERSION
from videodrive.envs.errors import ConfigError
from videodrive.envs.perception.base import KINDS, split_spec
from videodrive.envs.video_env import VideoDriveEnv

#: Where the running package's files are (the checkout's root for an editable install; symlinks resolved).
PACKAGE_DIR = Path(__file__).resolve().parents[1]

#: The distributions whose versions each run records.
PACKAGES = ("videodrive", "numpy", "torch", "gymnasium", "highway-env", "stable-baselines3", "opencv-python-headless",
            "onnxruntime", "scipy")


@cache
def package_versions() -> dict[str, str | None]:
    """Python's and each of :data:`PACKAGES`' installed version (None when not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


@cache
def git_revision(cwd: str | os.PathLike[str] | None = None) -> str | None:
    """The git revision of the checkout the running ``videodrive`` package was imported from (with ``+dirty`` for
    local changes to tracked files), or None when it is not in one: an installed copy, even one in an ignored
    ``.venv`` inside a checkout. ``cwd``: another directory to ask instead.

    It is the code's revision wherever the command runs; the current directory may be another project's checkout.
    """
    where = Path(cwd) if cwd is not None else PACKAGE_DIR
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=where, timeout=10)
        ignored = subprocess.run(["git", "check-ignore", "-q", "."], capture_output=True, cwd=where, timeout=10)
        if rev.returncode != 0 or ignored.returncode == 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=where, timeout=10).stdout.strip()
        return rev.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def cache_provenance(env: Any) -> dict[str, Any] | None:
    """The perception cache a VideoDrive-v0 env plays (its directory, video hash, tables hash); for a collection of
    clips ``{"clips": {clip name: that record}}``, every clip's; None for any other env (a simulator has no cache)."""
    base = env.unwrapped
    if not isinstance(base, VideoDriveEnv):
        return None
    if len(base.clip_names) > 1:
        return {"clips": {name: _cache_record(c) for name, c in base.clip_caches.items()}}
    return _cache_record(base.cache)


def cache_records(recorded: Mapping[str, Any] | None) -> list[Mapping[str, Any]]:
    """The per-clip records of a run's ``perception_cache`` (:func:`cache_provenance`): one, or a collection's."""
    if not recorded:
        return []
    return list(recorded["clips"].values()) if "clips" in recorded else [recorded]


def _cache_record(cache_obj: Any) -> dict[str, Any]:
    """One perception cache's record: its directory, video hash, tables and maps hashes, perception, frames."""
    meta = cache_obj.meta
    return {
        "cache": Path(cache_obj.path).name,
        "video_sha256": meta.get("video", {}).get("sha256"),
        "tables_sha256": meta.get("tables_sha256"),
        "maps_sha256": meta.get("maps_sha256"),
        "perception": meta.get("perception"),
        "n_frames": meta.get("n_frames"),
    }


# --------------------------------------------------------------- the store against this code
def version_differences(config: Mapping[str, Any]) -> list[str]:
    """How one run's recorded provenance (its ``config.json``) differs from what this code would make: the
    perception backends' versions and default options, the perception cache's schema, the videodrive version,
    and the installed packages. [] when everything matches (or the run recorded none of it)."""
    spec = config.get("env_config", {}).get("perception")
    out = list(dict.fromkeys(d for r in cache_records(config.get("perception_cache")) for d in _perception_differences(r, spec)))
    recorded = config.get("versions") or {}
    installed = package_versions()
    if "videodrive" in recorded and recorded["videodrive"] != installed["videodrive"]:
        out.append(f"made by videodrive {recorded['videodrive']}, this is videodrive {installed['videodrive']}")
    packages = [f"{name} {recorded[name]} (installed: {installed.get(name)})" for name in sorted(recorded)
                if name != "videodrive" and recorded[name] != installed.get(name, recorded[name])]
    if packages:
        out.append("made with " + ", ".join(packages) + ": its numbers may then agree only statistically")
    return out


def store_notes(configs: Iterable[Mapping[str, Any]]) -> list[str]:
    """:func:`version_differences` over the runs of a store, each difference once with the number of its runs."""
    configs = list(configs)
    counts = Counter(note for config in configs for note in dict.fromkeys(version_differences(config)))
    return [f"{note} ({n} of {len(configs)} runs)" for note, n in counts.items()]


def _perception_differences(recorded: Mapping[str, Any] | None, spec: Any) -> list[str]:
    """The differences between a recorded perception cache (:func:`cache_provenance`) and this code's backends."""
    if not recorded or not isinstance(recorded.get("perception"), Mapping):
        return []
    out = []
    schema = re.search(r"-s(\d+)$", str(recorded.get("cache", "")))
    if schema and int(schema.group(1)) != SCHEMA_VERSION:
        out.append(f"made from perception caches of schema {schema.group(1)}, this code writes schema {SCHEMA_VERSION}")
    spec = spec if isinstance(spec, Mapping) else {}
    for kind in KINDS:
        entry = recorded["perception"].get(kind, "none")
        name = entry if isinstance(entry, str) else entry.get("name")
        try:
            cls, options = split_spec(kind, entry)
        except ConfigError:
            out.append(f"made with perception {kind} `{name}`, a backend this code does not have")
            continue
        made, now = options.get("version", 0), cls.version
        if made != now:
            out.append(f"made with perception {kind} `{name}` version {made}, this code perceives with version {now}")
        given = _backend_options(kind, spec.get(kind, "none"), name)
        derived = {"version", *cls.model_options, *(f"{k}_sha256" for k in cls.model_options)}
        for option in sorted((set(cls.defaults) | set(options)) - derived):
            # an option a record lacks: the value records made before the option had (added_options), if it is one
            was = _plain(options.get(option, cls.added_options.get(option, "(none)")))
            default = _plain(given.get(option, cls.defaults.get(option, "(none)")))
            if was != default:
                out.append(f"made with perception {kind} `{name}` option {option} = {was}, this code's is {default}")
    return out


def _backend_options(kind: str, spec: Any, name: str | None) -> dict[str, Any]:
    """The options a run's perception spec gave its ``kind`` backend ({} for another backend or a bare name)."""
    try:
        cls, options = split_spec(kind, spec)
    except ConfigError:  # a spec this code cannot parse gives no options; the version check names the backend
        return {}
    return options if cls.name == name else {}


def _plain(value: Any) -> Any:
    """A value as JSON has it (tuples as lists), so that recorded and current values compare."""
    return json.loads(json.dumps(value, default=str))
