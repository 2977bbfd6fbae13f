"""Perception on the hard shared clips (rain, a tar seam, a bonnet and bars, cattle): each new piece on real frames.

Skipped when ../shared/data is absent. About 15 s in all: a few frames of
each clip, the first 120 frames of rainy.mp4, and one decode of cattle_day.mp4.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from videodrive.envs import mdp, video_io
from videodrive.envs.cache import ROAD_USER_CLASSES
from videodrive.envs.config import DEFAULT_AGENT_HEIGHT
from videodrive.envs.perception import build_cache
from videodrive.envs.perception.base import make_backend
from videodrive.envs.perception.coco import ANIMAL_CLASSES
from videodrive.envs.perception.crop import apply_crop, resolve_crop
from videodrive.envs.perception.obstacles import box_ahead

pytestmark = pytest.mark.shared
W = 224


def video(shared_data, name: str) -> str:
    return str(shared_data / "videos" / f"{name}.mp4")


def frame(path: str, i: int) -> np.ndarray:
    return next(itertools.islice(video_io.iter_frames(path), i, None))


def test_a_tar_seam_is_not_a_lane_line(shared_data):
    """autobahn_test4, frame 0: a dark seam runs up the ego lane; the lane's left line is the dashed one beyond it."""
    f = frame(video(shared_data, "autobahn_test4"), 0)
    seam_x = 530 * W / 1280  # where the seam meets the bottom of the frame (source x 530 of 1280)
    near = lambda lanes: [float(mdp.lane_x_at_row(lane, 214.0)) for lane in lanes]  # noqa: E731
    without = near(make_backend("lanes", {"name": "hough", "paint_ratio": 0, "joint_lines": False}, W).find(f))
    assert any(abs(x - seam_x) < 10 for x in without)  # the old detector took the seam
    found = make_backend("lanes", "hough", W).find(f)
    xs = near(found)
    assert not any(abs(x - seam_x) < 10 for x in xs)
    assert len(found) >= 2 and min(xs) < 30 and max(xs) > 170  # the dashed line on the left, the solid one on the right


def test_raindrop_and_wiper_lines_are_rejected(shared_data):
    """rainy.mp4, the first 120 frames: a straight road whose θ_lane must stay near 90° from frame to frame."""
    frames = list(itertools.islice(video_io.iter_frames(video(shared_data, "rainy")), 120))
    y = mdp.agent_row(W, DEFAULT_AGENT_HEIGHT)

    def thetas(spec):
        b = make_backend("lanes", spec, W)
        return np.array([mdp.theta_lane(b.track(b.find(f)), y, W) for f in frames])

    raw = thetas({"name": "hough", "track": False})
    tracked = thetas("hough")
    jumps = lambda th: np.mean(np.abs(np.diff(th)) > 10)  # noqa: E731
    assert np.mean(np.abs(raw - 90) > 30) > 0.1 and jumps(raw) > 0.5  # without tracking, raindrops and the wiper become lanes
    assert np.all(np.abs(tracked - 90) <= 30)
    assert jumps(tracked) <= 0.06


def test_the_bonnet_and_bars_are_found_and_cropped(shared_data, tmp_cache):
    cattle = video(shared_data, "cattle_day")
    info = video_io.video_info(cattle)
    box = resolve_crop("auto", cattle, info)
    W0, H0 = info["source_size"]
    assert box is not None
    x0, y0, x1, y1 = box
    assert 0.05 * W0 < x0 < 0.15 * W0 and 0.85 * W0 < x1 < 0.95 * W0  # the grey bars
    assert y0 == 0 and 0.65 * H0 < y1 < 0.8 * H0  # the bonnet (its edge at about 0.78 of the height)
    cache = build_cache(cattle, {"depth": "ground-plane"}, cache_dir=tmp_cache)
    assert cache.meta["video"]["crop"] == box and cache.meta["perception"]["crop"] == "auto"
    shown = video_io.FrameReader(cattle, W, cache.crop).read(0)  # what the env and the overlays draw: the cropped frame
    whole = video_io.FrameReader(cattle, W).read(0)
    assert shown.shape == whole.shape == (W, W, 3) and float(np.abs(shown.astype(int) - whole).mean()) > 10
    for clear in ("solidWhiteRight", "desert", "autobahn_test4"):
        path = video(shared_data, clear)
        assert resolve_crop("auto", path, video_io.video_info(path)) is None, clear


def test_an_animal_on_the_road_is_kept(shared_data):
    """cattle_day, frame 100: a cow in the ego lane; the road-user classes alone drop it."""
    path = video(shared_data, "cattle_day")
    f = apply_crop(frame(path, 100), resolve_crop("auto", path, video_io.video_info(path)))
    model = str(shared_data / "models" / "yolo-fastest-1.1" / "yolo-fastest-1.1-320.onnx")

    def in_lane(spec):
        d = make_backend("objects", {"name": "yolo", "model": model, "track": False, **spec}, W).detect(f)
        cx = (d.boxes[:, 0] + d.boxes[:, 2]) / 2
        return d.classes[(cx > W / 3) & (cx < 2 * W / 3)].tolist()

    assert any(c in ANIMAL_CLASSES for c in in_lane({}))
    assert not in_lane({"classes": sorted(ROAD_USER_CLASSES)})


def test_the_truck_ahead_in_the_rain_is_kept_by_tracking(shared_data):
    """rainy.mp4, frames 240–479: the truck ahead scores mostly 0.1–0.3; tracking keeps it, the raw threshold loses it."""
    path = video(shared_data, "rainy")
    frames = list(itertools.islice(video_io.iter_frames(path), 240, 480))
    model = str(shared_data / "models" / "yolo-fastest-1.1" / "yolo-fastest-1.1-320.onnx")

    def ahead(spec):
        b = make_backend("objects", {"name": "yolo", "model": model, **spec}, W)
        return np.mean([box_ahead(d.boxes, d.classes, W) for d in (b.track(b.detect(f)) for f in frames)])

    untracked, tracked = ahead({"track": False}), ahead({})
    assert untracked <= 0.15 and tracked >= 0.5
