"""Perception speed end to end: mp4 → written cache, and a cache hit (run with `make benchmarks`).

Targets (issue: perception on the CPU): ≥ 60 frames/s on solidWhiteRight.mp4
(221 frames, 960×540) with YOLO-Fastest-320 + Hough + ground-plane depth on
this 2-core machine, model loading and the cache commit included; a cache hit
in ≤ 1 s; the frames/s with TwinLiteNet reported. Each build starts from an
empty cache directory. Numbers are printed and stored in ``extra_info``.

``test_speed_against_a_baseline`` compares this checkout with another one side
by side in one run (issue 19: within 10 % of the code before it): set
``VIDEODRIVE_BASELINE_TREE`` to a checkout of the older commit (``git worktree
add /tmp/perc-base 979b048``); both build solidWhiteRight in fresh
subprocesses, alternately, each importing ``videodrive`` from its own tree.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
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


#: A fresh build in a subprocess; prints its frames/s (the import and the interpreter's start not counted).
_BUILD = """
import json, shutil, sys, tempfile, time
from pathlib import Path
from videodrive.envs.perception import build_cache
from videodrive.envs.perception.evaluate import Models, real_config
if __name__ == "__main__":
    data, workers = Path(sys.argv[1]), int(sys.argv[2])
    config, root = real_config(Models.find(data), "hough"), tempfile.mkdtemp()
    t = time.perf_counter()
    n = build_cache(data / "videos" / "solidWhiteRight.mp4", config, cache_dir=root, workers=workers).n_frames
    print(json.dumps({"fps": n / (time.perf_counter() - t)}))
    shutil.rmtree(root, ignore_errors=True)
"""


def _fps_in(tree: Path | None, data: Path, workers: int, tmp: Path) -> float:
    """frames/s of one fresh build with ``videodrive`` imported from ``tree`` (None: this checkout)."""
    import json

    env = dict(os.environ)
    if tree is not None:  # the package is its repository root: a folder named videodrive pointing at it
        link = tmp / "import" / "videodrive"
        link.parent.mkdir(exist_ok=True)
        if not link.exists():
            link.symlink_to(tree.resolve())
        env["PYTHONPATH"] = str(link.parent)
    script = tmp / "build.py"
    script.write_text(_BUILD)
    out = subprocess.run([sys.executable, str(script), str(data), str(workers)], env=env, cwd=tmp, capture_output=True, text=True, check=True)
    return float(json.loads(out.stdout.strip().splitlines()[-1])["fps"])


@pytest.mark.parametrize("workers", [1, 2])
def test_speed_against_a_baseline(benchmark, shared_data, tmp_path, workers):
    base = os.environ.get("VIDEODRIVE_BASELINE_TREE")
    if not base:
        pytest.skip("set VIDEODRIVE_BASELINE_TREE to a checkout of the code to compare with")
    fps: dict[str, list[float]] = {"current": [], "baseline": []}

    def both() -> None:
        fps["baseline"].append(_fps_in(Path(base), shared_data, workers, tmp_path))
        fps["current"].append(_fps_in(None, shared_data, workers, tmp_path))

    benchmark.pedantic(both, rounds=3, iterations=1)
    median = {k: float(sorted(v)[len(v) // 2]) for k, v in fps.items()}
    ratio = median["current"] / median["baseline"]
    benchmark.extra_info.update({"workers": workers, "fps": fps, "ratio": round(ratio, 3)})
    print(f"\n{workers} worker(s): current {median['current']:.1f} frames/s, baseline {median['baseline']:.1f} ({ratio:.2f}×)")
    assert ratio >= 0.9
