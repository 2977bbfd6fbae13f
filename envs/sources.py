"""Where an env's frames come from: a video path or ``synthetic:<scenario>`` → its perception cache."""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tqdm import tqdm

from videodrive.envs import cache as cache_mod
from videodrive.envs.cache import PerceptionCache
from videodrive.envs.config import DEFAULT_W
from videodrive.envs.errors import CacheError, ConfigError
from videodrive.envs.perception import MODEL_FREE_PERCEPTION, PerceptionWarning, build_cache
from videodrive.envs.perception.pipeline import cache_location

#: An env spec that names a built-in synthetic clip: ``synthetic:<scenario>``.
SYNTHETIC_PREFIX = "synthetic:"
#: File endings of the videos an env spec may name (any container FFmpeg reads plays; these are the ones a
#: spec is recognised as a video by, before the file exists).
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm")


def existing_cache(
    video: str | os.PathLike[str],
    perception: str | Mapping[str, Any] = "auto",
    *,
    w: int = DEFAULT_W,
    cache_dir: str | os.PathLike[str] | None = None,
) -> PerceptionCache | None:
    """The perception cache of a video that :func:`open_source` would open without perceiving anything, or None
    when it would have to perceive the video first (or the file is missing: :func:`open_source` says so).

    With ``perception="auto"``: a cache of the video at frame size ``w``, ground truth first, else the newest;
    with a perception config: that config's cache. Not for ``synthetic:`` specs (they perceive nothing).
    """
    root = Path(cache_dir) if cache_dir is not None else cache_mod.default_cache_dir()
    if not Path(video).is_file():
        return None
    if perception != "auto":
        path, sha, config = cache_location(video, perception, w=w, cache_dir=root)
        if not (path / "meta.json").is_file():
            return None
        return PerceptionCache.open(path, video_sha=sha, perception=config, w=w, video_path=video)
    sha = cache_mod.file_sha256(video)
    for path in _rank(cache_mod.find_caches(root, sha)):
        cache = PerceptionCache.open(path, video_sha=sha, video_path=video)
        if cache.w == w:
            return cache
    return None


def open_source(
    video: str | os.PathLike[str],
    perception: str | Mapping[str, Any] = "auto",
    *,
    w: int = DEFAULT_W,
    cache_dir: str | os.PathLike[str] | None = None,
    bar: tqdm | None = None,
) -> PerceptionCache:
    """The perception cache an env plays, built first when it does not exist.

    * ``"synthetic:<scenario>"``: the built-in synthetic clip and its exact
      ground truth (generated on first use, then reused).
    * a video path with ``perception="auto"``: an existing cache of that video
      at frame size ``w`` (ground truth first, else the newest), else one is
      built with :data:`~videodrive.envs.perception.MODEL_FREE_PERCEPTION`
      (Hough lanes and ground-plane depth, no objects: a detector is a model
      file the user names in a perception config), with a warning that says so.
    * a video path with a perception config dict: that cache, built if missing.

    ``bar``: a progress bar that a perception run advances frame by frame (one bar over a collection's clips).
    """
    root = Path(cache_dir) if cache_dir is not None else cache_mod.default_cache_dir()
    if isinstance(video, str) and video.startswith(SYNTHETIC_PREFIX):
        from videodrive.envs import synth

        if perception != "auto":
            raise ConfigError("synthetic clips use their ground truth: leave perception='auto' for them")
        return synth.builtin(video[len(SYNTHETIC_PREFIX) :], w=w, cache_dir=root)
    found = existing_cache(video, perception, w=w, cache_dir=root)
    if found is not None:
        return found
    # a missing or bad video raises its clear error in build_cache, before any warning
    cache = build_cache(video, MODEL_FREE_PERCEPTION if perception == "auto" else perception, w=w, cache_dir=root, bar=bar)
    if perception == "auto":
        warnings.warn(
            f"{video} had no perception cache yet: built one with the model-free backends (Hough lanes, "
            "ground-plane depth) and no object detector, so nothing can be hit; run `videodrive perceive VIDEO "
            "--detector MODEL.onnx` or pass perception={'objects': {'name': 'yolo', 'model': ...}, ...} for boxes",
            PerceptionWarning,
            stacklevel=3,
        )
    return cache


def _rank(paths: list[Path]) -> list[Path]:
    """Ground-truth caches first, then the rest newest first (``find_caches`` order)."""
    import json

    def is_ground_truth(p: Path) -> bool:
        try:
            return json.loads((p / "meta.json").read_text())["perception"].get("source") == "synthetic-ground-truth"
        except (OSError, ValueError, KeyError, AttributeError) as exc:
            raise CacheError(f"perception cache {p} is corrupted ({exc}); delete it and rebuild it") from None

    return sorted(paths, key=lambda p: not is_ground_truth(p))
