"""From a video file to its perception cache: decode, resize, run the backends, write."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tqdm import tqdm

from videodrive.envs import cache as cache_mod
from videodrive.envs import video_io
from videodrive.envs.cache import CacheWriter, FramePerception, PerceptionCache
from videodrive.envs.errors import ConfigError
from videodrive.envs.perception.base import DEPTH_BACKENDS, LANE_BACKENDS, OBJECT_BACKENDS


def _backend(registry: Mapping[str, type], kind: str, spec: Any, w: int):
    name, options = (spec, {}) if isinstance(spec, str) else (spec.get("name"), {k: v for k, v in spec.items() if k != "name"})
    if name not in registry:
        raise ConfigError(f"unknown {kind} backend {name!r}; choose one of {sorted(registry)}")
    return registry[name](w, **options)


def perceive_frames(video: str | os.PathLike[str], perception: Mapping[str, Any], w: int):
    """Yield the :class:`FramePerception` of every frame of ``video``."""
    unknown = set(perception) - {"objects", "lanes", "depth"}
    if unknown:
        raise ConfigError(f"unknown perception keys {sorted(unknown)}; valid keys are ['depth', 'lanes', 'objects']")
    objects = _backend(OBJECT_BACKENDS, "objects", perception.get("objects", "none"), w)
    lanes = _backend(LANE_BACKENDS, "lanes", perception.get("lanes", "none"), w)
    depth = _backend(DEPTH_BACKENDS, "depth", perception.get("depth", "none"), w)
    for frame in video_io.iter_frames(video):
        boxes, classes, scores, seg = objects.detect(frame)
        found = lanes.lanes(frame)
        yield FramePerception(boxes, classes, scores, found, depth.inverse_depth(frame, found, boxes), seg)


def build_cache(
    video: str | os.PathLike[str],
    perception: Mapping[str, Any],
    *,
    w: int = 224,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = False,
) -> PerceptionCache:
    """The cache of ``video`` under ``perception``: opened if it exists, else built first."""
    video = Path(video)
    info = video_io.video_info(video)  # raises for a missing or unreadable file
    sha = cache_mod.file_sha256(video)
    root = Path(cache_dir) if cache_dir is not None else cache_mod.default_cache_dir()
    path = cache_mod.cache_path(root, video.stem, sha, perception, w)
    if (path / "meta.json").is_file():
        return PerceptionCache.open(path, video_sha=sha, perception=perception, w=w)
    meta = {"path": str(video.resolve()), "sha256": sha, **info}
    with CacheWriter(path, w=w, video=meta, perception=dict(perception)) as out:
        frames = perceive_frames(video, perception, w)
        for frame in tqdm(frames, desc=f"perceive {video.name}", unit="frame", disable=not progress, total=info["container_frames"] or None):
            out.add(frame)
    return PerceptionCache.open(path, video_sha=sha, perception=perception, w=w)
