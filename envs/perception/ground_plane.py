"""Depth, model-free: the ground-plane prior of a dashcam over a flat road.

A road point at image row v lies at distance Z = f·h/(v − v0) (focal length
f, camera height h, horizon row v0; :mod:`videodrive.envs.camera`). The
horizon comes from the lanes: the crossing of the ego lane's two lines (their
near parts) is the vanishing point, whose row is v0; it is smoothed over time
(an exponential moving average, run in frame order) and held where no pair of
lanes is found. Each detected object stands on the road at its box's bottom
edge and takes the depth of that row over its whole box, nearer objects
painted over farther ones. The map stored is the normalised inverse depth
z_near/Z as uint8 (near = bright, sky = 0), with z_near the depth of the
bottom row unless ``near_m`` is given — the same normalisation as the
synthetic clips' ground truth.

Only ``near_m`` makes the camera height and field of view matter (they fix Z
in metres); without it they cancel out of the normalised map.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from videodrive.envs.camera import Camera, normalised_inverse_depth
from videodrive.envs.errors import ConfigError
from videodrive.envs.perception.base import DepthBackend, Detections, register
from videodrive.envs.perception.maps import paint_boxes


def vanishing_row(lanes: list[np.ndarray], w: int) -> float | None:
    """Row (w×w px) where the near parts of the ego lane's two lines cross, or None.

    The ego lines are the lanes nearest the image centre on each side at their
    near ends; each is taken as the straight line through its first point and
    the point a third of the way along it.
    """
    left = [lane for lane in lanes if len(lane) >= 2 and lane[0, 0] < w / 2]
    right = [lane for lane in lanes if len(lane) >= 2 and lane[0, 0] >= w / 2]
    if not left or not right:
        return None
    a = max(left, key=lambda lane: lane[0, 0])
    b = min(right, key=lambda lane: lane[0, 0])

    def line(lane: np.ndarray) -> tuple[float, float, float]:
        (x1, y1), (x2, y2) = lane[0], lane[max(1, len(lane) // 3)]
        return float(x1), float(y1), float((x2 - x1) / (y2 - y1)) if y2 != y1 else float("inf")

    xa, ya, sa = line(a)
    xb, yb, sb = line(b)
    if not (np.isfinite(sa) and np.isfinite(sb)) or sa == sb:
        return None
    # x = xa + sa (y − ya) = xb + sb (y − yb)
    y = (xb - xa + sa * ya - sb * yb) / (sa - sb)
    return float(y)


@register
class GroundPlaneDepth(DepthBackend):
    """Ground-plane depth prior, horizon from the lanes' vanishing point.

    Options: ``horizon`` (initial / fallback horizon row, fraction of the
    height, 0.5); ``horizon_range`` (vanishing points outside these fractions
    are ignored, [0.3, 0.7]); ``smoothing`` (weight of a new vanishing point in
    the moving average, 0.1; 1 = no smoothing); ``hfov_deg`` (70) and
    ``camera_height_m`` (1.4), used with ``near_m`` (metres that map to full
    brightness; None: the bottom row's depth); ``objects`` (paint the boxes
    with their bottom edge's depth, true).
    """

    name = "ground-plane"
    version = 1
    summary = "ground-plane depth prior, horizon from the lanes' vanishing point"
    defaults: dict[str, Any] = {
        "horizon": 0.5,
        "horizon_range": [0.3, 0.7],
        "smoothing": 0.1,
        "hfov_deg": 70.0,
        "camera_height_m": 1.4,
        "near_m": None,
        "objects": True,
    }

    def __init__(self, w: int, **options: Any):
        super().__init__(w, **options)
        o = self.options
        lo, hi = (float(v) for v in o["horizon_range"])
        if not (0.0 < lo <= float(o["horizon"]) <= hi < 1.0) or not 0.0 < float(o["smoothing"]) <= 1.0:
            raise ConfigError(
                f"ground-plane horizon={o['horizon']} must lie in horizon_range={o['horizon_range']} within (0, 1), "
                f"and smoothing={o['smoothing']} in (0, 1]"
            )
        if not 0.0 < float(o["hfov_deg"]) < 180.0 or float(o["camera_height_m"]) <= 0.0:
            raise ConfigError("ground-plane hfov_deg must lie in (0, 180) and camera_height_m be > 0")
        self.range = (lo * w, hi * w)
        self.horizon_row = float(o["horizon"]) * w  # the smoothed v0, in w×w rows
        self.source_size = (16 * w, 9 * w)  # aspect only; set from the video by prepare()
        self.horizons: list[float] = []

    def prepare(self, video_info: dict[str, Any]) -> None:
        """Take the source aspect ratio (it sets the vertical focal length of the squashed frame)."""
        size = video_info.get("source_size")
        if size and size[0] > 0 and size[1] > 0:
            self.source_size = (int(size[0]), int(size[1]))

    def rows(self, horizon_row: float) -> np.ndarray:
        """Normalised inverse depth (uint8) of each of the w rows for a horizon at ``horizon_row`` (w×w px)."""
        w = self.w
        W, H = self.source_size
        cam = Camera(W, H, float(self.options["hfov_deg"]), float(self.options["camera_height_m"]), horizon_row / w)
        z = cam.ground_depth(np.arange(w, dtype=np.float64) * H / w)  # w×w row y ↔ source row y·H/w
        near = self.options["near_m"]
        return normalised_inverse_depth(z, float(near) if near is not None else float(z[-1]))

    def inverse_depth(self, estimate: np.ndarray | None, lanes: list[np.ndarray], detections: Detections) -> np.ndarray:
        """The w×w uint8 map of the next frame (frame order: updates the smoothed horizon)."""
        v = vanishing_row(lanes, self.w)
        if v is not None and self.range[0] <= v <= self.range[1]:
            a = float(self.options["smoothing"])
            self.horizon_row = (1 - a) * self.horizon_row + a * v
        self.horizons.append(self.horizon_row)
        rows = self.rows(self.horizon_row)
        depth = np.repeat(rows[:, None], self.w, axis=1)
        if self.options["objects"] and len(detections):
            bottom = np.clip(np.ceil(detections.boxes[:, 3]).astype(int) - 1, 0, self.w - 1)
            paint_boxes(depth, detections, rows[bottom])
        return depth
