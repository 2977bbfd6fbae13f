"""From a video file to its perception cache: decode, run the backends, write.

:func:`build_cache` is what the env and ``videodrive perceive`` call. It
canonicalises the perception config (:func:`~videodrive.envs.perception.base.canonical_perception`:
the cache key), opens the cache when it exists (a cache hit costs one hash of
the video), and otherwise loads and checks every model before decoding
anything, then perceives the frames (spread over ``workers`` processes) and
writes them through :class:`~videodrive.envs.cache.CacheWriter`, which leaves
nothing behind if anything fails part-way.
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from tqdm import tqdm

from videodrive.envs import cache as cache_mod
from videodrive.envs import mdp, video_io
from videodrive.envs.cache import CacheWriter, FramePerception, PerceptionCache
from videodrive.envs.config import DEFAULT_AGENT_HEIGHT, DEFAULT_W
from videodrive.envs.perception import backends as _register_backends  # noqa: F401  (fills the registries)
from videodrive.envs.perception import metrics
from videodrive.envs.perception.base import Backends, canonical_perception
from videodrive.envs.perception.crop import AUTO_VERSION, cropped_info
from videodrive.envs.perception.lane_ego import extrapolated_ego
from videodrive.envs.perception.maps import instance_map, nearest_first
from videodrive.envs.perception.workers import FrameResult, WorkerPool


class PerceptionWarning(UserWarning):
    """Perception finished, but part of the video takes the paper's fallbacks (e.g. frames without lanes)."""


def _finish(backends: Backends, result: FrameResult) -> FramePerception:
    """The sequential stage (frame order): object and lane tracking, depth, the segmentation map."""
    det = nearest_first(backends.objects.track(result.detections))
    lanes = backends.lanes.track(result.lanes)
    depth = backends.depth.inverse_depth(result.depth_estimate, lanes, det)
    return FramePerception(det.boxes, det.classes, det.scores, lanes, depth, instance_map(det, backends.objects.w))


def _prepared(perception: Mapping[str, Any], w: int, info: Mapping[str, Any]) -> Backends:
    backends = Backends.build(perception, w)
    for b in (backends.objects, backends.lanes, backends.depth):
        b.prepare(info)
    return backends


def perceive_frames(
    video: str | os.PathLike[str], perception: Mapping[str, Any], w: int, *, workers: int = 1
) -> Iterator[FramePerception]:
    """Yield the :class:`FramePerception` of every frame of ``video``, in order.

    Models are loaded and checked before the first frame is decoded.
    """
    config = canonical_perception(perception)
    info = cropped_info(config.get("crop", "none"), video, video_io.video_info(video))
    backends = _prepared(config, w, info)
    pool = WorkerPool(str(video), backends.config, w, backends, info, workers)
    for result in pool.results():
        yield _finish(backends, result)


def lane_stats(frames_lanes: list[list[Any]], w: int, agent_height: float = DEFAULT_AGENT_HEIGHT) -> dict[str, Any]:
    """Frames with no lane, with lanes on one side of the centre only, and on both (at the agent row); and the frames
    whose ego line at that row is a far line extrapolated to it (:func:`~videodrive.envs.perception.lane_ego.extrapolated_ego`),
    by index: the per-frame flag of uncertainty."""
    y = mdp.agent_row(w, agent_height)  # the row CacheWriter stores the lane quantities at
    none = one = both = 0
    for lanes in frames_lanes:
        left, right = metrics.sides_at_row(lanes, y, w)
        none += not lanes
        one += bool(lanes) and not (left and right)
        both += bool(left and right)
    flagged = [i for i, lanes in enumerate(frames_lanes) if extrapolated_ego(lanes, y, w)]
    return {"frames_without_lanes": none, "frames_one_side": one, "frames_both_sides": both, "lanes_extrapolated_frames": flagged}


def extrapolated_frames(cache: PerceptionCache) -> list[int]:
    """The frames of a cache whose ego line at the agent row is extrapolated from far above it (the uncertainty flag)."""
    return [int(i) for i in cache.meta.get("stats", {}).get("lanes_extrapolated_frames", [])]


def cache_location(
    video: str | os.PathLike[str], perception: Mapping[str, Any], *, w: int = DEFAULT_W, cache_dir: str | os.PathLike[str] | None = None
) -> tuple[Path, str, dict[str, Any]]:
    """(cache directory, video sha256, canonical config) of ``video`` under ``perception``; nothing is built.

    With ``crop="auto"`` the key also holds the version of the crop search (:data:`~videodrive.envs.perception.crop.AUTO_VERSION`),
    so that a cache cropped by an older search is not reused.
    """
    video = Path(video)
    config = canonical_perception(perception)
    sha = cache_mod.file_sha256(video)
    root = Path(cache_dir) if cache_dir is not None else cache_mod.default_cache_dir()
    keyed = {**config, "crop_version": AUTO_VERSION} if config.get("crop") == "auto" else config
    return cache_mod.cache_path(root, video.stem, sha, keyed, w), sha, config


def build_cache(
    video: str | os.PathLike[str],
    perception: Mapping[str, Any],
    *,
    w: int = DEFAULT_W,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = False,
    workers: int = 1,
    bar: tqdm | None = None,
) -> PerceptionCache:
    """The cache of ``video`` under ``perception``: opened if it exists, else built first.

    :param video: path of the video file.
    :param perception: ``{"objects": ..., "lanes": ..., "depth": ..., "crop": ...}`` (see
        :mod:`videodrive.envs.perception.base`); missing kinds are "none", a missing
        crop is "auto" (a static bonnet and side bars are found and cropped,
        :mod:`~videodrive.envs.perception.crop`; the box is in ``meta["video"]["crop"]``).
    :param w: the working frame size.
    :param cache_dir: cache directory (default ``$VIDEODRIVE_CACHE_DIR`` or ``~/.cache/videodrive``).
    :param progress: show a progress bar (frames/s and ETA) on stderr.
    :param workers: processes perceiving frames (the caller is one of them).
    :param bar: a progress bar to advance, frame by frame, instead of one of its own (one bar over the clips
        of a collection); left open.
    :raises VideoError: missing, unreadable, empty, or failing part-way (the frame is named).
    :raises ModelError: a model file that is missing, not ONNX, or whose outputs do not fit.
    :raises ConfigError: an unknown backend, option or key.

    Warns (:class:`PerceptionWarning`) when frames had no lane and take the
    paper's fallbacks.
    """
    video = Path(video)
    info = video_io.video_info(video)  # raises for a missing or unreadable file
    path, sha, config = cache_location(video, perception, w=w, cache_dir=cache_dir)
    if (path / "meta.json").is_file():
        return PerceptionCache.open(path, video_sha=sha, perception=config, w=w, video_path=video)
    meta = {"path": str(video.resolve()), "sha256": sha, **info}
    info = cropped_info(config.get("crop", "none"), video, info)  # the bonnet and bars found (or the box given)
    meta["crop"] = info["crop"]
    backends = _prepared(config, w, info)  # every model loaded and checked before decoding starts
    stats: dict[str, Any] = {"workers": int(workers)}
    all_lanes: list[list[Any]] = []
    start = time.perf_counter()
    with CacheWriter(path, w=w, video=meta, perception=config, stats=stats) as out:
        pool = WorkerPool(str(video), config, w, backends, info, workers)
        own = bar is None
        if own:
            bar = tqdm(desc=f"perceive {video.name}", unit="frame", total=info["container_frames"] or None,
                       disable=not progress, dynamic_ncols=True)
        else:
            bar.set_postfix_str(video.name)
        try:
            for result in pool.results():
                frame = _finish(backends, result)
                out.add(frame)
                all_lanes.append(frame.lanes)
                bar.update(1)
            if own:
                bar.total = bar.n
                bar.refresh()
        finally:
            if own:
                bar.close()
        elapsed = time.perf_counter() - start
        stats.update(lane_stats(all_lanes, w))
        stats.update({"seconds": round(elapsed, 3), "fps": round(len(all_lanes) / max(elapsed, 1e-9), 1)})
    cache = PerceptionCache.open(path, video_sha=sha, perception=config, w=w)
    warn_fallbacks(cache)
    return cache


def fallback_message(cache: PerceptionCache) -> str | None:
    """The warning for a cache whose frames fell back to the paper's lane defaults, or None."""
    s = cache.meta.get("stats", {})
    n, none = cache.n_frames, int(s.get("frames_without_lanes", 0))
    one = int(s.get("frames_one_side", 0))
    if none == 0 and one == 0:
        return None
    lanes = cache.meta["perception"].get("lanes") if isinstance(cache.meta["perception"], dict) else None
    name = lanes if isinstance(lanes, str) else (lanes or {}).get("name", "?")
    parts = []
    if none:
        parts.append(f"{none} of {n} frames had no lane and use the paper's fallbacks (θ_lane = 90°, l_lane = 0.2w, r_lane = 0.8w)")
    if one:
        parts.append(f"{one} of {n} frames had lanes on one side only (the other side falls back)")
    return f"{Path(cache.video_path).name} (lanes: {name}): " + "; ".join(parts)


def warn_fallbacks(cache: PerceptionCache) -> None:
    """Warn (:class:`PerceptionWarning`) when frames of a cache had no lane."""
    lanes = cache.meta["perception"].get("lanes", "none")
    if lanes == "none":  # no lane backend: the fallbacks are what was asked for
        return
    msg = fallback_message(cache)
    if msg and int(cache.meta.get("stats", {}).get("frames_without_lanes", 0)):
        warnings.warn(msg, PerceptionWarning, stacklevel=3)
