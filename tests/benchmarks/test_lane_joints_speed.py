"""The hough backend's per-frame cost with ``joint_lines`` off (the default) and on, side by side in one run.

Run with ``make benchmarks`` (or ``pytest tests/benchmarks/test_lane_joints_speed.py``). The frames are the
three TuSimple dev stills (concrete joints: the option acts there) and the first 60 frames of
``autobahn_test4.mp4`` (tar seams: it must not act there). ``extra_info`` holds ms per frame.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import pytest

from videodrive.envs import video_io
from videodrive.envs.perception.base import Backends

pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def frames(shared_data: Path) -> list:
    stills = [cv2.imread(str(p)) for p in sorted((shared_data / "lanes_tusimple_dev" / "image").glob("*.png"))]
    clip = list(itertools.islice(video_io.iter_frames(shared_data / "videos" / "autobahn_test4.mp4"), 60))
    return stills + clip


@pytest.mark.parametrize("joint_lines", [False, True])
def test_hough_find_per_frame(benchmark, frames, joint_lines):
    lanes = Backends.build({"lanes": {"name": "hough", "joint_lines": joint_lines}}, 224).lanes
    lanes.prepare({"source_size": [frames[-1].shape[1], frames[-1].shape[0]], "crop": None})
    benchmark.pedantic(lambda: [lanes.find(f) for f in frames], rounds=3, iterations=1, warmup_rounds=1)
    ms = 1e3 * benchmark.stats.stats.median / len(frames)
    benchmark.extra_info.update({"frames": len(frames), "ms_per_frame": round(ms, 2), "joint_lines": joint_lines})
    print(f"\nhough find, joint_lines={joint_lines}: {ms:.1f} ms/frame over {len(frames)} frames")
