"""The bonnet-and-bars crop (envs/perception/crop.py) on made-up frames; on the real clips: test_perception_hard.py."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from videodrive.envs.errors import ConfigError
from videodrive.envs.perception.base import canonical_perception
from videodrive.envs.perception.crop import apply_crop, parse_crop, resolve_crop, static_box

H, W = 180, 320


def moving_road(n: int, *, bonnet: int | None = None, bars: int | None = None, seed: int = 0) -> list[np.ndarray]:
    """Frames of moving texture (the road going by), with an optional static bonnet (rows from ``bonnet``) and grey side bars."""
    rng = np.random.default_rng(seed)
    frames = []
    for _ in range(n):
        coarse = rng.integers(0, 255, size=(12, 20, 3), dtype=np.uint8)  # smooth texture, new in every frame
        f = cv2.resize(coarse, (W, H), interpolation=cv2.INTER_LINEAR)
        if bonnet is not None:
            f[bonnet:] = 30
            f[bonnet : bonnet + 6] = 220  # the bonnet's bright rim
        if bars is not None:
            f[:, :bars] = 120
            f[:, W - bars :] = 120
        frames.append(f)
    return frames


class TestStaticBox:
    def test_bonnet_and_bars_are_found(self):
        x0, y0, x1, y1 = static_box(moving_road(12, bonnet=140, bars=30))
        assert 28 <= x0 <= 34 and 286 <= x1 <= 292 and y0 == 0 and 132 <= y1 <= 140

    def test_a_moving_frame_is_not_cropped(self):
        assert static_box(moving_road(12)) is None
        assert static_box(moving_road(3, bonnet=140)) is None  # too few frames to tell

    def test_a_repeated_still_is_not_cropped(self):
        still = moving_road(1, bonnet=140, bars=30)[0]  # a bonnet's rim and bars, but nothing moves
        assert static_box([still.copy() for _ in range(12)]) is None

    def test_a_car_waiting_at_a_light_is_not_cropped(self):
        # The road ahead and the bonnet never move; only the top of the frame (traffic crossing) does.
        frames = moving_road(12, bonnet=140)
        still = frames[0]
        waiting = [np.concatenate([f[:40], still[40:]]) for f in frames]
        assert static_box(waiting) is None

    def test_the_moving_road_above_a_bonnet_keeps_its_crop(self):
        # Same bonnet, the road ahead of it moving: cropped (the rule looks at the band above the edge).
        frames = moving_road(12, bonnet=140)
        assert static_box(frames)[3] <= 140

    def test_apply(self):
        frame = np.zeros((H, W, 3), np.uint8)
        assert apply_crop(frame, [10, 0, 300, 150]).shape == (150, 290, 3)
        assert apply_crop(frame, None) is frame


def test_auto_leaves_a_still_written_as_a_clip_alone(tmp_path):
    """A still repeated as a short mp4 (how labelled stills are scored as clips) keeps its whole frame under crop='auto'."""
    from videodrive.envs import video_io

    still = moving_road(1, bonnet=140, bars=30)[0]
    video = tmp_path / "still.mp4"
    with video_io.VideoWriter(video, 25, (W, H)) as out:
        for _ in range(8):
            out.write(still[:, :, ::-1])
    assert resolve_crop("auto", video, video_io.video_info(video)) is None


class TestCropOption:
    @pytest.mark.parametrize("spec, want", [("auto", "auto"), ("none", "none"), ("10,0,300,150", (10, 0, 300, 150)), ([1, 2, 3, 4], (1, 2, 3, 4))])
    def test_valid(self, spec, want):
        assert parse_crop(spec) == want

    @pytest.mark.parametrize("spec", ["bonnet", "10,0,300", "300,0,10,150", [1, 2, 3], [1.5, 2, 3, 4], 7])
    def test_invalid_is_one_clear_error(self, spec):
        with pytest.raises(ConfigError, match="use 'auto'.*'none'.*'x0,y0,x1,y1'"):
            parse_crop(spec)

    def test_a_box_outside_the_frame(self, tmp_path):
        with pytest.raises(ConfigError, match=r"reaches outside the 320×180 frame"):
            resolve_crop("0,0,400,100", tmp_path / "v.mp4", {"source_size": [W, H]})

    def test_in_the_cache_key_unless_nothing_is_perceived(self):
        assert canonical_perception({"lanes": "hough"})["crop"] == "auto"
        assert canonical_perception({"lanes": "hough", "crop": "1,2,30,40"})["crop"] == [1, 2, 30, 40]
        assert "crop" not in canonical_perception({})


def test_perceive_crop_flag_reaches_the_config():
    import argparse

    from videodrive.bench.commands.perceive import perception_from_args

    args = argparse.Namespace(config=None, detector=None, lanes="hough", depth="ground-plane", set=[], crop="1,2,30,40")
    assert canonical_perception(perception_from_args(args))["crop"] == [1, 2, 30, 40]
    args.crop = None  # not given: the default, auto
    assert canonical_perception(perception_from_args(args))["crop"] == "auto"
