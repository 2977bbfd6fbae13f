"""The per-frame maps built from detections: the instance segmentation map and box painting.

Boxes are ordered nearest first (bottom edge lowest in the image first), so
that instance id k in the segmentation map is box k − 1 of the frame, and
nearer objects are painted last (they occlude farther ones).
"""

from __future__ import annotations

import numpy as np

from videodrive.envs.perception.base import Detections

#: Largest instance id a uint8 segmentation map holds (0 is the background).
MAX_INSTANCES = 255


def nearest_first(det: Detections) -> Detections:
    """The same detections sorted by bottom edge, lowest in the image (nearest) first, at most 255."""
    if len(det) == 0:
        return det
    order = np.argsort(-det.boxes[:, 3], kind="stable")[:MAX_INSTANCES]
    masks = det.masks[order] if det.masks is not None else None
    return Detections(det.boxes[order], det.classes[order], det.scores[order], masks)


def _box_slices(box: np.ndarray, w: int) -> tuple[slice, slice]:
    """Row and column slices of the pixels a w×w-frame box covers (pixel centres inside the box)."""
    x1, y1, x2, y2 = (float(v) for v in box)
    c0, c1 = int(np.clip(np.ceil(x1 - 0.5), 0, w)), int(np.clip(np.ceil(x2 - 0.5), 0, w))
    r0, r1 = int(np.clip(np.ceil(y1 - 0.5), 0, w)), int(np.clip(np.ceil(y2 - 0.5), 0, w))
    return slice(r0, r1), slice(c0, c1)


def instance_map(det: Detections, w: int) -> np.ndarray:
    """The w×w uint8 segmentation map: 0 background, id k for detection k − 1 (nearest first).

    Uses the instance masks when the backend gave them, else the filled boxes.
    Painted far to near so that a nearer object covers a farther one.
    """
    seg = np.zeros((w, w), np.uint8)
    for k in range(min(len(det), MAX_INSTANCES) - 1, -1, -1):
        if det.masks is not None:
            seg[np.asarray(det.masks[k], bool)] = k + 1
        else:
            rows, cols = _box_slices(det.boxes[k], w)
            seg[rows, cols] = k + 1
    return seg


def paint_boxes(depth: np.ndarray, det: Detections, values: np.ndarray) -> np.ndarray:
    """Fill each object's box (or mask) in a w×w map with its value, far to near (in place)."""
    w = depth.shape[0]
    for k in range(len(det) - 1, -1, -1):
        if det.masks is not None:
            depth[np.asarray(det.masks[k], bool)] = values[k]
        else:
            rows, cols = _box_slices(det.boxes[k], w)
            depth[rows, cols] = values[k]
    return depth
