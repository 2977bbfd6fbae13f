"""What an env spec names — the one parser of the strings a profile, ``--envs`` and the result store use.

A spec is one of:

* ``synthetic:<scenario>`` — a built-in synthetic clip (VideoDrive-v0);
* ``loop:<scenario>`` — the closed loop over the same synthetic world (SynthLoop-v0 with that ``scenario``: the
  view follows the agent, :mod:`videodrive.envs.loop`);
* ``clips:<folder>`` or ``clips:<a>,<b>,…`` — a clip collection (one VideoDrive-v0 env over several clips,
  :mod:`videodrive.envs.collection`): every video of a folder (a path, else a folder of the data folder:
  ``clips:videos``), or the listed clips (each a real clip's stem, a video path or ``synthetic:<scenario>``;
  a trailing comma lists one). Its split options follow a ``?``: ``clips:videos?split=clip&test_clips=night``
  holds the clip ``night`` out whole (several test clips: ``test_clips=night,desert``); without them each
  clip's chunks are split (``split=chunk``). A profile may write a collection as a TOML table instead,
  ``{clips = "videos" | [...], split = "clip", test_clips = [...]}`` (:func:`profile_env`);
* a video: an existing file, a path, or a name ending in a video suffix (VideoDrive-v0);
* a registered env name, ``Name-vN`` or ``videodrive/Name-vN`` (an adapter: ``TorcsOval-v0``);
* anything else: a real clip of the data folder by its stem (``desert`` → ``<data>/videos/desert.mp4``).

Its ``label`` is what the tables call it: a clip's stem, an adapter's name without ``-vN``, the synthetic
and loop specs as they are, a collection's folder name (or its clips joined by ``+``, or ``N clips``) with ``without
<clip>`` for the clips it holds out.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from videodrive.envs import registry as envs_registry
from videodrive.envs.collection import clip_name
from videodrive.envs.config import SPLITS
from videodrive.envs.errors import ConfigError
from videodrive.envs.sources import SYNTHETIC_PREFIX, VIDEO_SUFFIXES

Kind = Literal["synthetic", "loop", "collection", "video", "registered", "clip"]
#: The kinds that are VideoDrive-v0 over recorded clips (a video, a clip of the data folder, a synthetic clip, a
#: collection); the others are a simulator: a registered adapter or a closed loop.
CLIP_KINDS: tuple[Kind, ...] = ("video", "clip", "synthetic", "collection")

#: The prefix of a closed loop's spec: ``loop:<scenario>``.
LOOP_PREFIX = "loop:"
#: The prefix of a clip collection's spec.
COLLECTION_PREFIX = "clips:"
#: The keys of a collection's table in a profile (``clips`` required), and of its spec's ``?`` options.
COLLECTION_KEYS = ("clips", "split", "test_clips")
#: A list label names its clips up to this many; a longer list is ``N clips``.
LABEL_CLIPS = 3


@dataclass(frozen=True)
class Collection:
    """A clip collection an env spec names: one folder (``folder``) or the listed clips, and its split."""

    sources: tuple[str, ...]  # the folder (one), or the clips as listed
    folder: bool
    split: str = "chunk"
    test_clips: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        test = f" with test_clips {list(self.test_clips)}" if self.test_clips else ""
        what = f"the clip collection {COLLECTION_PREFIX}{','.join(self.sources)} (split={self.split}{test})"
        if not self.sources or not all(self.sources):
            raise ConfigError(f"{what} names no clip: give clips:<folder> or clips:<a>,<b>,…")
        if self.split not in SPLITS:
            raise ConfigError(f"{what}: split={self.split!r} is invalid; choose one of {list(SPLITS)}")
        if self.split == "clip" and not self.test_clips:
            raise ConfigError(f"{what}: split=clip needs test_clips=<clip>[,<clip>]: the clips held out for test")
        if self.split == "chunk" and self.test_clips:
            raise ConfigError(f"{what}: test_clips is only read with split=clip; add split=clip to hold them out")
        forbidden = [(s, "?" if self.folder else ",?") for s in self.sources] + [(t, ",&") for t in self.test_clips]
        for item, chars in forbidden:
            if any(ch in item for ch in chars):
                raise ConfigError(f"{what}: {item!r} holds one of {' '.join(chars)}, which its spec cannot carry; "
                                  "rename it or name it by another path")
        if not self.folder:
            for item in self.sources:
                if item.startswith((COLLECTION_PREFIX, LOOP_PREFIX)) or envs_registry.is_env_name(item):
                    raise ConfigError(f"{what} lists {item!r}, which is not a clip: list videos, clip stems or "
                                      "synthetic:<scenario>")
            names = [clip_name(s) for s in self.sources]
            unknown = [t for t in self.test_clips if clip_name(t) not in names]
            if unknown:
                raise ConfigError(f"{what}: test_clips names {unknown}, not clips of the collection; its clips are {names}")

    @property
    def text(self) -> str:
        """The canonical spec: ``clips:<folder or a,b,…>[?split=clip&test_clips=…]``."""
        body = self.sources[0] if self.folder else ",".join(self.sources) + ("," if len(self.sources) == 1 else "")
        options = f"?split={self.split}&test_clips={','.join(self.test_clips)}" if self.split == "clip" else ""
        return f"{COLLECTION_PREFIX}{body}{options}"

    @property
    def held_out(self) -> tuple[str, ...]:
        """The names of the clips held out for test (the first is the one a test episode plays whole)."""
        return tuple(clip_name(t) for t in self.test_clips)

    @property
    def label(self) -> str:
        """Its row name: the folder's name, or up to :data:`LABEL_CLIPS` clips joined by ``+`` (else ``N clips``),
        then ``without <held-out clips>``; synthetic clips by their scenario."""
        short = lambda s: clip_name(s).removeprefix(SYNTHETIC_PREFIX)  # noqa: E731
        if self.folder:
            base = Path(self.sources[0]).name or self.sources[0]
        elif len(self.sources) <= LABEL_CLIPS:
            base = "+".join(map(short, self.sources))
        else:
            base = f"{len(self.sources)} clips"
        return f"{base} without {', '.join(map(short, self.test_clips))}" if self.test_clips else base

    @property
    def video(self) -> str | list[str]:
        """What VideoDrive-v0's ``video=`` takes: the folder, or the list of clips."""
        return self.sources[0] if self.folder else list(self.sources)

    def options(self) -> dict[str, Any]:
        """The collection's VideoDrive-v0 config keys (``split``, ``test_clips``)."""
        return {"split": self.split, "test_clips": list(self.test_clips) if self.split == "clip" else None}

    def with_sources(self, sources: Sequence[str]) -> Collection:
        """The same collection over other sources (the clips resolved to paths), in the same order."""
        return Collection(tuple(str(s) for s in sources), self.folder, self.split, self.test_clips)


@dataclass(frozen=True)
class EnvSpec:
    """A parsed env spec (see the module docstring); ``collection`` is set for a clip collection."""

    text: str
    kind: Kind
    collection: Collection | None = None

    @property
    def is_clip(self) -> bool:
        """Whether the spec is VideoDrive-v0 over recorded clips (:data:`CLIP_KINDS`), not a simulator."""
        return self.kind in CLIP_KINDS

    @property
    def scenario(self) -> str | None:
        """The synthetic scenario of a ``synthetic:`` or ``loop:`` spec (None for any other)."""
        if self.kind == "synthetic":
            return self.text[len(SYNTHETIC_PREFIX):]
        return self.text[len(LOOP_PREFIX):] if self.kind == "loop" else None

    @property
    def label(self) -> str:
        if self.collection is not None:
            return self.collection.label
        if self.kind in ("synthetic", "loop", "clip"):
            return self.text
        if self.kind == "video":
            return Path(self.text).stem
        head, _, version = self.text.rpartition("-v")
        return head if head and version.isdigit() else self.text


def parse_collection(spec: str) -> Collection:
    """The :class:`Collection` of a ``clips:…`` spec.

    :raises ConfigError: no clip named, an unknown option (the valid ones listed), an invalid split, test clips
        without ``split=clip`` (or the reverse), or test clips that are not clips of a listed collection.
    """
    body, _, query = spec[len(COLLECTION_PREFIX):].partition("?")
    options: dict[str, str] = {}
    for part in filter(None, query.split("&")):
        key, eq, value = part.partition("=")
        if not eq or key not in COLLECTION_KEYS[1:]:
            raise ConfigError(f"the clip collection {spec!r}: option {part!r} is not one of "
                              f"{[k + '=…' for k in COLLECTION_KEYS[1:]]} (e.g. ?split=clip&test_clips=night)")
        options[key] = value
    listed = "," in body or body.startswith(SYNTHETIC_PREFIX)
    sources = tuple(s.strip() for s in body.split(",") if s.strip()) if listed else (body,)
    test = tuple(t.strip() for t in options.get("test_clips", "").split(",") if t.strip())
    return Collection(sources, not listed, options.get("split", "chunk"), test)


def parse_env_spec(spec: str) -> EnvSpec:
    """The :class:`EnvSpec` of ``spec``."""
    if spec.startswith(SYNTHETIC_PREFIX):
        return EnvSpec(spec, "synthetic")
    if spec.startswith(LOOP_PREFIX):
        return EnvSpec(spec, "loop")
    if spec.startswith(COLLECTION_PREFIX):
        return EnvSpec(spec, "collection", parse_collection(spec))
    if os.path.exists(spec):
        return EnvSpec(spec, "video")
    if envs_registry.is_env_name(spec):
        return EnvSpec(spec, "registered")
    if os.sep in spec or spec.endswith(VIDEO_SUFFIXES):
        return EnvSpec(spec, "video")
    return EnvSpec(spec, "clip")


def loop_spec(scenario: str) -> str:
    """The spec of the closed loop over ``scenario``'s world: ``loop:<scenario>``."""
    return f"{LOOP_PREFIX}{scenario}"


def env_label(spec: str) -> str:
    """The row name of an env spec in the tables (:attr:`EnvSpec.label`)."""
    return parse_env_spec(spec).label


def profile_env(entry: Any, where: str = "envs") -> str:
    """The spec of one entry of a profile's ``envs`` (or ``fallback_envs``): a spec string as it is (a
    collection's in its canonical form), a TOML list of clips (a collection split by chunks), or a collection's
    table ``{clips = "<folder>" | [clips], split = "chunk" | "clip", test_clips = [clips]}``.

    :raises ConfigError: an entry of another type, a table with an unknown key (the valid ones listed) or
        without ``clips``, or a collection :class:`Collection` refuses.
    """
    if isinstance(entry, str):
        return parse_collection(entry).text if entry.startswith(COLLECTION_PREFIX) else entry
    if isinstance(entry, list):
        entry = {"clips": entry}
    if not isinstance(entry, dict):
        raise ConfigError(f"{where} entry {entry!r} is neither an env spec, a list of clips nor a collection table "
                          "{clips = ..., split = ..., test_clips = [...]}")
    unknown = sorted(set(entry) - set(COLLECTION_KEYS))
    if unknown or "clips" not in entry:
        raise ConfigError(f"{where} entry {entry!r}: a collection table takes the keys {list(COLLECTION_KEYS)} "
                          f"(clips required){f'; unknown: {unknown}' if unknown else ''}")
    clips, test = entry["clips"], entry.get("test_clips", [])
    strings = lambda v: isinstance(v, list) and all(isinstance(s, str) for s in v)  # noqa: E731
    if not (isinstance(clips, str) or strings(clips)) or not strings(test) or not isinstance(entry.get("split", ""), str):
        raise ConfigError(f"{where} entry {entry!r}: clips is a folder or a list of clips, split a string, "
                          "test_clips a list of clip names")
    sources = (clips,) if isinstance(clips, str) else tuple(clips)
    return Collection(sources, isinstance(clips, str), entry.get("split", "chunk"), tuple(test)).text
