"""The cost of the hough backend's ``joint_lines`` option, side by side in one run.

Run with ``make benchmarks`` (or ``pytest tests/benchmarks/test_lane_joints_speed.py``). The frames are the
three TuSimple dev stills (concrete joints: the option acts there) and the first 60 frames of
``autobahn_test4.mp4`` (tar seams: it must not act there). ``test_hough_find_per_frame`` times the backend's
``find`` with the option off (the default) and on; ``test_joint_lines_added_cost`` times only what the option adds
(:func:`~videodrive.envs.perception.joints.with_joints` on the arguments the backend hands it, frame by frame)
against ``find`` with it off, timed in alternate rounds of the same test. ``test_default_stack_with_and_without``
times the whole default stack (the default profile's detector, hough, ground-plane depth, crop ``auto``) with the
option on (the default) and off, frame by frame and interleaved (on each frame index both settings in turn, the order
alternating), on the first ``STACK_FRAMES`` frames of solidWhiteRight, desert and night: issue 19 allows the option
10 % of perception. ``extra_info`` holds ms per frame.
"""

from __future__ import annotations

import itertools
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from videodrive.bench.harness import real_perception
from videodrive.bench.profiles import load_profile
from videodrive.envs import video_io
from videodrive.envs.perception import joints
from videodrive.envs.perception.base import Backends
from videodrive.envs.perception.pipeline import perceive_frames

pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def frames(shared_data: Path) -> list:
    stills = [cv2.imread(str(p)) for p in sorted((shared_data / "lanes_tusimple_dev" / "image").glob("*.png"))]
    clip = list(itertools.islice(video_io.iter_frames(shared_data / "videos" / "autobahn_test4.mp4"), 60))
    return stills + clip


def _lanes(joint_lines: bool, frames: list) -> Any:
    """A prepared hough backend at w = 224 (no crop) with ``joint_lines`` set."""
    lanes = Backends.build({"lanes": {"name": "hough", "joint_lines": joint_lines}}, 224).lanes
    lanes.prepare({"source_size": [frames[-1].shape[1], frames[-1].shape[0]], "crop": None})
    return lanes


@pytest.fixture(scope="module")
def joint_calls(frames: list) -> list[tuple[tuple, dict]]:
    """The arguments the hough backend hands ``joints.with_joints`` on each frame (recorded once, segments copied:
    the backend shifts the returned rows in place)."""
    calls: list[tuple[tuple, dict]] = []
    real = joints.with_joints

    def record(segments: np.ndarray, *args: Any, **kwargs: Any) -> np.ndarray:
        calls.append(((segments.copy(), *args), kwargs))
        return real(segments, *args, **kwargs)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(joints, "with_joints", record)
        lanes = _lanes(True, frames)
        for f in frames:
            lanes.find(f)
    assert len(calls) == len(frames)
    return calls


@pytest.mark.parametrize("joint_lines", [False, True])
def test_hough_find_per_frame(benchmark, frames, joint_lines):
    lanes = _lanes(joint_lines, frames)
    benchmark.pedantic(lambda: [lanes.find(f) for f in frames], rounds=3, iterations=1, warmup_rounds=1)
    ms = 1e3 * benchmark.stats.stats.median / len(frames)
    benchmark.extra_info.update({"frames": len(frames), "ms_per_frame": round(ms, 2), "joint_lines": joint_lines})
    print(f"\nhough find, joint_lines={joint_lines}: {ms:.1f} ms/frame over {len(frames)} frames")


def test_joint_lines_added_cost(benchmark, frames, joint_calls):
    """What joint_lines adds to a frame, and that as a share of ``find`` with it off (a pass of each in turn)."""
    lanes = _lanes(False, frames)
    off: list[float] = []

    def find_off() -> None:  # pedantic's setup: run (untimed by the benchmark) before each timed round
        t0 = time.perf_counter()
        for f in frames:
            lanes.find(f)
        off.append(time.perf_counter() - t0)

    def added() -> None:
        for args, kwargs in joint_calls:
            joints.with_joints(*args, **kwargs)

    benchmark.pedantic(added, setup=find_off, rounds=5, iterations=1, warmup_rounds=1)
    joint_ms = 1e3 * benchmark.stats.stats.median / len(frames)
    off_ms = 1e3 * float(np.median(off)) / len(frames)
    benchmark.extra_info.update({
        "frames": len(frames), "joints_ms_per_frame": round(joint_ms, 2), "find_off_ms_per_frame": round(off_ms, 2),
        "added_share": round(joint_ms / off_ms, 3),
    })
    print(f"\njoint_lines adds {joint_ms:.2f} ms/frame to find's {off_ms:.1f} ms/frame off ({joint_ms / off_ms:.1%})")


#: Frames of each clip the stack benchmark times (frame 0, which loads the models and picks the crop, is not timed).
STACK_FRAMES = 300


def test_default_stack_with_and_without(benchmark, shared_data):
    """The default stack's ms per frame with joint_lines on (the default) and off, interleaved frame by frame."""
    on = real_perception(shared_data, load_profile("default"))
    off = {**on, "lanes": {"name": "hough", "joint_lines": False}}
    seconds = {"on": 0.0, "off": 0.0}
    counted = [0]

    def both() -> None:
        for clip in ("solidWhiteRight", "desert", "night"):
            video = shared_data / "videos" / f"{clip}.mp4"
            frames = {k: perceive_frames(video, spec, 224) for k, spec in (("on", on), ("off", off))}
            for i in range(STACK_FRAMES + 1):
                order = ("on", "off") if i % 2 else ("off", "on")
                try:
                    for k in order:
                        t0 = time.perf_counter()
                        next(frames[k])
                        if i > 0:
                            seconds[k] += time.perf_counter() - t0
                except StopIteration:
                    break
                counted[0] += i > 0
            for gen in frames.values():
                gen.close()

    benchmark.pedantic(both, rounds=1, iterations=1)
    ms = {k: 1e3 * v / counted[0] for k, v in seconds.items()}
    ratio = ms["on"] / ms["off"]
    benchmark.extra_info.update({"frames": counted[0], "ms_per_frame": {k: round(v, 2) for k, v in ms.items()},
                                 "on_over_off": round(ratio, 3)})
    print(f"\ndefault stack over {counted[0]} frames: joint_lines on {ms['on']:.2f} ms/frame, off {ms['off']:.2f} "
          f"({ratio:.3f}x)")
