"""The perception backend interface: one small class per backend.

A perception config is a dict with three entries, one per kind of backend::

    {"objects": "none" | {...}, "lanes": "none" | "hough" | ..., "depth": "none" | "ground-plane" | ...}

Each backend turns a decoded source frame (BGR uint8 at the source
resolution) into its part of a :class:`~videodrive.envs.cache.FramePerception`,
in the w×w working frame. Backends register themselves by name in
:data:`OBJECT_BACKENDS`, :data:`LANE_BACKENDS`, :data:`DEPTH_BACKENDS`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np


class ObjectBackend:
    """Finds road users. Returns (boxes N×4 at w×w, COCO class ids N, scores N, seg w×w uint8)."""

    name: ClassVar[str] = "none"

    def __init__(self, w: int, **options: Any):
        self.w = w

    def detect(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        w = self.w
        return np.zeros((0, 4), np.float32), np.zeros(0, np.int16), np.zeros(0, np.float32), np.zeros((w, w), np.uint8)


class LaneBackend:
    """Finds lane lines. Returns polylines (K×2, x, y at w×w, near to far)."""

    name: ClassVar[str] = "none"

    def __init__(self, w: int, **options: Any):
        self.w = w

    def lanes(self, frame: np.ndarray) -> list[np.ndarray]:
        return []


class DepthBackend:
    """Estimates depth. Returns the normalised inverse depth, w×w uint8 (near = bright)."""

    name: ClassVar[str] = "none"

    def __init__(self, w: int, **options: Any):
        self.w = w

    def inverse_depth(self, frame: np.ndarray, lanes: list[np.ndarray], boxes: np.ndarray) -> np.ndarray:
        return np.zeros((self.w, self.w), np.uint8)


OBJECT_BACKENDS: dict[str, type[ObjectBackend]] = {"none": ObjectBackend}
LANE_BACKENDS: dict[str, type[LaneBackend]] = {"none": LaneBackend}
DEPTH_BACKENDS: dict[str, type[DepthBackend]] = {"none": DepthBackend}

#: What the env builds for a video that has no cache yet (issue 2: nothing perceived;
#: every frame takes the paper's fallbacks).
NULL_PERCEPTION: dict[str, Any] = {"objects": "none", "lanes": "none", "depth": "none"}
