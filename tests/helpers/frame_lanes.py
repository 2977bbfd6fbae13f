"""The lanes of a clip's frames as a perception cache gets them (found, then tracked in frame order), without the
detector and the depth model: lanes are found from the (cropped) frame alone, so those backends do not change them.
A module of its own so that a spawned worker process can run :func:`clip_lanes`."""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from videodrive.envs.perception import perceive_frames


def frame_lanes(video: str | os.PathLike[str], perception: Mapping[str, Any], w: int = 224) -> Iterator[list[np.ndarray]]:
    """Each frame's lanes, in frame order, under ``perception`` with no detector and no depth model."""
    return (frame.lanes for frame in perceive_frames(video, {**perception, "objects": "none", "depth": "none"}, w=w))


def clip_lanes(video: str | os.PathLike[str], perception: Mapping[str, Any], w: int = 224) -> list[list[np.ndarray]]:
    """Every frame's lanes, as a list (what a worker process hands back)."""
    return list(frame_lanes(video, perception, w))
