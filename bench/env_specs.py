"""What an env spec names — the one parser of the strings a profile, ``--envs`` and the result store use.

A spec is one of:

* ``synthetic:<scenario>`` — a built-in synthetic clip (VideoDrive-v0);
* a video: an existing file, a path, or a name ending in a video suffix (VideoDrive-v0);
* a registered env name, ``Name-vN`` or ``videodrive/Name-vN`` (an adapter: ``TorcsOval-v0``);
* anything else: a real clip of the data folder by its stem (``desert`` → ``<data>/videos/desert.mp4``).

Its ``label`` is what the tables call it: a clip's stem, an adapter's name without ``-vN``, the synthetic
spec as it is.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from videodrive.envs import registry as envs_registry
from videodrive.envs.sources import SYNTHETIC_PREFIX, VIDEO_SUFFIXES

Kind = Literal["synthetic", "video", "registered", "clip"]


@dataclass(frozen=True)
class EnvSpec:
    """A parsed env spec (see the module docstring)."""

    text: str
    kind: Kind

    @property
    def label(self) -> str:
        if self.kind in ("synthetic", "clip"):
            return self.text
        if self.kind == "video":
            return Path(self.text).stem
        head, _, version = self.text.rpartition("-v")
        return head if head and version.isdigit() else self.text


def parse_env_spec(spec: str) -> EnvSpec:
    """The :class:`EnvSpec` of ``spec``."""
    if spec.startswith(SYNTHETIC_PREFIX):
        return EnvSpec(spec, "synthetic")
    if os.path.exists(spec):
        return EnvSpec(spec, "video")
    if envs_registry.is_env_name(spec):
        return EnvSpec(spec, "registered")
    if os.sep in spec or spec.endswith(VIDEO_SUFFIXES):
        return EnvSpec(spec, "video")
    return EnvSpec(spec, "clip")


def env_label(spec: str) -> str:
    """The row name of an env spec in the tables (:attr:`EnvSpec.label`)."""
    return parse_env_spec(spec).label
