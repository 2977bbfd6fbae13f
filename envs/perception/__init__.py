"""Perception: video frames → boxes, lanes and depth, written to the perception cache.

* :func:`build_cache` — the cache of a video under a perception config (built once, then opened);
* :data:`NULL_PERCEPTION` — nothing perceived (the paper's fallbacks everywhere);
* :data:`MODEL_FREE_PERCEPTION` — what needs no model file (Hough lanes, ground-plane depth, no objects);
* :func:`canonical_perception` — a config with every default filled in (the cache key);
* the backends: :mod:`.yolo` (objects), :mod:`.hough` and :mod:`.twinlitenet` (lanes),
  :mod:`.ground_plane` and :mod:`.onnx_depth` (depth); their interface is in :mod:`.base`.
"""

from videodrive.envs.perception.base import (
    DEPTH_BACKENDS,
    LANE_BACKENDS,
    MODEL_FREE_PERCEPTION,
    NULL_PERCEPTION,
    OBJECT_BACKENDS,
    canonical_perception,
    register,
)
from videodrive.envs.perception.pipeline import PerceptionWarning, build_cache, perceive_frames

__all__ = [
    "DEPTH_BACKENDS",
    "LANE_BACKENDS",
    "MODEL_FREE_PERCEPTION",
    "NULL_PERCEPTION",
    "OBJECT_BACKENDS",
    "PerceptionWarning",
    "build_cache",
    "canonical_perception",
    "perceive_frames",
    "register",
]
