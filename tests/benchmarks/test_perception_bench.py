"""Perception speed end to end: mp4 → written cache, and a cache hit (run with `make benchmarks`).

Targets (issue: perception on the CPU): ≥ 60 frames/s on solidWhiteRight.mp4
(221 frames, 960×540) with YOLO-Fastest-320 + Hough + ground-plane depth on
this 2-core machine, model loading and the cache commit included; a cache hit
in ≤ 1 s; the frames/s with TwinLiteNet reported. Each build starts from an
empty cache directory. Numbers are printed and stored in ``extra_info``.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

from videodrive.envs.perception import build_cache
from videodrive.envs.perception.evaluate import Models, real_config

pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def clip(shared_data) -> Path:
    return shared_data / "videos" / "solidWhiteRight.mp4"


@pytest.fixture(scope="module")
def models(shared_data) -> Models:
    return Models.find(shared_data)


def fresh_build(video: Path, config: dict, workers: int) -> int:
    root = Path(tempfile.mkdtemp(prefix="videodrive-bench-"))
    try:
        return build_cache(video, config, cache_dir=root, workers=workers).n_frames
    finally:
        shutil.rmtree(root, ignore_errors=True)


def frames_per_second(benchmark, video: Path, config: dict, workers: int, rounds: int) -> float:
    frames = benchmark.pedantic(fresh_build, args=(video, config, workers), rounds=rounds, iterations=1, warmup_rounds=1)
    fps = frames / benchmark.stats.stats.median
    benchmark.extra_info.update({"frames": frames, "fps": round(fps, 1), "workers": workers})
    print(f"\n{video.name}: {fps:.1f} frames/s end to end ({workers} worker(s), {list(config)})")
    return fps


@pytest.mark.parametrize("workers", [1, 2])
def test_yolo_hough_ground_plane(benchmark, clip, models, workers):
    fps = frames_per_second(benchmark, clip, real_config(models, "hough"), workers, rounds=3)
    if workers == 2:
        assert fps >= 60.0


def test_twinlitenet(benchmark, clip, models):
    frames_per_second(benchmark, clip, real_config(models, models.lane_specs()["twinlitenet"]), 2, rounds=1)


def test_cache_hit(benchmark, clip, models, tmp_path):
    config = real_config(models, "hough")
    build_cache(clip, config, cache_dir=tmp_path, workers=2)
    benchmark(build_cache, clip, config, cache_dir=tmp_path)
    print(f"\ncache hit: {benchmark.stats.stats.median * 1e3:.1f} ms")
    assert benchmark.stats.stats.median <= 1.0
