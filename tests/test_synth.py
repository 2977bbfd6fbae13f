"""Tests of the synthetic dashcam generator (videodrive.envs.synth) and `videodrive synth`.

Short clips (tens of frames) for everything that writes files; two longer
in-memory runs (no mp4, no cache) shared by the tests that need curves, lane
changes and approaching cars.
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np
import pytest

from videodrive.bench import cli
from videodrive.envs import mdp
from videodrive.envs.cache import PerceptionCache
from videodrive.envs.cache import iter_frames as cache_frames
from videodrive.envs.errors import ConfigError
from videodrive.envs import synth
from videodrive.envs.synth import clips as clips_module
from videodrive.envs.synth import render as render_module
from videodrive.envs.synth import scenarios
from videodrive.envs.video_io import iter_frames

W = 224
Y_AGENT = mdp.agent_row(W, 40)  # 203


def _truths(scenario: str, frames: int, seed: int = 0) -> list[synth.FrameTruth]:
    return [truth for _, truth, _ in synth.iter_clip(scenario, frames=frames, seed=seed)]


def _luma(path: Path) -> float:
    return float(np.mean([cv2.cvtColor(f, cv2.COLOR_BGR2GRAY).mean() for f in iter_frames(path)]))


@dataclasses.dataclass
class LongRun:
    """What a long in-memory run of a scenario showed, frame by frame."""

    theta: np.ndarray
    xs: list[list[float]]
    heights: dict[int, list[float]]
    lane_changes: int
    n: int


def _long_run(scenario: str, frames: int) -> LongRun:
    theta, xs, heights = [], [], defaultdict(list)
    world = None
    for _, truth, world in synth.iter_clip(scenario, frames=frames, seed=0):
        theta.append(mdp.frame_lane_angle(truth.lanes))
        xs.append(sorted(mdp.lane_x_at_row(lane, Y_AGENT) for lane in truth.lanes))
        for vid, box in zip(truth.ids.tolist(), truth.boxes):
            heights[vid].append(float(box[3] - box[1]))
    return LongRun(np.array(theta), xs, dict(heights), world.lane_changes, frames)


@pytest.fixture(scope="module")
def curved() -> LongRun:
    return _long_run("curved-day", 600)


@pytest.fixture(scope="module")
def straight() -> LongRun:
    return _long_run("straight-day", 300)


@pytest.fixture(scope="module")
def day_clip(tmp_path_factory) -> tuple[Path, PerceptionCache]:
    root = tmp_path_factory.mktemp("day")
    cache = synth.generate("curved-day", root / "day.mp4", frames=30, seed=0, cache_dir=root / "cache")
    return root / "day.mp4", cache


# ----------------------------------------------------------------- the API


def test_scenarios_and_version():
    assert set(synth.SCENARIOS) == {"straight-day", "curved-day", "curved-night"}
    assert synth.SCENARIOS["straight-day"].frames == 983
    assert synth.SCENARIOS["curved-day"].frames == synth.SCENARIOS["curved-night"].frames == 1800
    assert synth.SCENARIOS["curved-night"].night and not synth.SCENARIOS["curved-day"].night
    assert isinstance(synth.GENERATOR_VERSION, int) and synth.GENERATOR_VERSION >= 1


def test_generate_writes_mp4_and_cache(day_clip):
    video, cache = day_clip
    assert video.is_file()
    assert cache.n_frames == 30 and cache.w == W
    assert cache.meta["perception"] == {
        "source": "synthetic-ground-truth", "scenario": "curved-day", "seed": 0, "frames": 30,
        "traffic": synth.SCENARIOS["curved-day"].traffic, "generator": synth.GENERATOR_VERSION,
    }
    meta = cache.meta["video"]
    assert meta["path"] == str(video.resolve()) and meta["fps"] == 25.0
    assert meta["source_size"] == [640, 360] and meta["container_frames"] == 30
    decoded = list(iter_frames(video))
    assert len(decoded) == 30 and decoded[0].shape == (360, 640, 3)
    cache.verify_maps()
    # The cache holds exactly the ground truth the generator computed.
    for stored, truth in zip(cache_frames(cache), _truths("curved-day", 30)):
        np.testing.assert_array_equal(stored.boxes, truth.boxes)
        np.testing.assert_array_equal(stored.classes, truth.classes)
        np.testing.assert_array_equal(stored.inv_depth, truth.inv_depth)
        np.testing.assert_array_equal(stored.seg, truth.seg)
        assert len(stored.lanes) == len(truth.lanes)
        for a, b in zip(stored.lanes, truth.lanes):
            np.testing.assert_array_equal(a, b)


def test_same_seed_same_clip_other_seed_other_clip(tmp_path, day_clip):
    video, cache = day_clip
    again = synth.generate("curved-day", tmp_path / "again.mp4", frames=30, seed=0, cache_dir=tmp_path / "c")
    np.testing.assert_array_equal(np.asarray(again.maps), np.asarray(cache.maps))
    for i in range(30):
        for a, b in zip(again.boxes(i), cache.boxes(i)):
            np.testing.assert_array_equal(a, b)
    for f1, f2 in zip(iter_frames(video), iter_frames(tmp_path / "again.mp4")):
        np.testing.assert_array_equal(f1, f2)
    other = synth.generate("curved-day", tmp_path / "other.mp4", frames=30, seed=1, cache_dir=tmp_path / "c")
    assert not np.array_equal(np.asarray(other.maps), np.asarray(cache.maps))
    f_other = next(iter(iter_frames(tmp_path / "other.mp4")))
    assert not np.array_equal(f_other, next(iter(iter_frames(video))))


def test_shorter_clip_is_a_prefix_of_a_longer_one():
    short, long = _truths("straight-day", 10), _truths("straight-day", 25)
    for a, b in zip(short, long):
        np.testing.assert_array_equal(a.boxes, b.boxes)
        np.testing.assert_array_equal(a.seg, b.seg)


# ---------------------------------------------------------- ground truth


@pytest.mark.parametrize("scenario", ["straight-day", "curved-day", "curved-night"])
def test_lanes_boxes_and_maps_are_consistent(scenario):
    truths = _truths(scenario, 20, seed=2)
    y_far = truths[0].lanes[0][:, 1].min()
    assert y_far > W * 0.5  # lanes stop well before the horizon (mid-height)
    for t in truths:
        assert 3 <= len(t.lanes) <= 4  # every painted line: two edges, two separators
        for lane in t.lanes:
            assert lane.shape[1] == 2 and 3 <= len(lane) <= 16
            assert np.all((lane[:, 0] >= 0) & (lane[:, 0] <= W))
            assert np.all((lane[:, 1] >= y_far - 1e-3) & (lane[:, 1] <= W - 1))
            assert np.all(np.diff(lane[:, 1]) < 0)  # near to far: y descending
        b = t.boxes
        assert b.dtype == np.float32 and b.shape == (len(t.classes), 4)
        assert np.all((b >= 0) & (b <= W))
        assert np.all(b[:, 2] > b[:, 0]) and np.all(b[:, 3] > b[:, 1])
        assert set(t.classes.tolist()) <= {2, 7} and np.all(t.scores == 1.0)
        # Segmentation ids are exactly the boxes' ids, each inside its box.
        assert set(np.unique(t.seg).tolist()) - {0} == set(t.ids.tolist())
        assert len(set(t.ids.tolist())) == len(t.ids)
        for vid, (x1, y1, x2, y2) in zip(t.ids.tolist(), b):
            ys, xs = np.nonzero(t.seg == vid)
            assert xs.min() >= x1 - 1 and xs.max() <= x2 + 1
            assert ys.min() >= y1 - 1 and ys.max() <= y2 + 1


def test_inverse_depth_follows_the_ground_plane():
    for t in _truths("curved-day", 15):
        depth, seg = t.inv_depth.astype(int), t.seg
        road_cols = np.nonzero((seg == 0).all(axis=0))[0]  # columns with no vehicle
        assert len(road_cols) >= 20
        col = depth[:, road_cols]
        assert np.all(col[-1] >= 250)  # bottom row: nearest, brightest
        horizon = int(synth.CAMERA.horizon * W)
        assert np.all(col[: horizon - 1] == 0)  # sky
        assert np.all(np.diff(col, axis=0) >= 0)  # brighter towards the bottom
        assert np.all(col[horizon + 3] < 30)
        # Vehicles are filled with one depth each, brighter than the road far behind them.
        for vid in t.ids.tolist():
            values = np.unique(depth[seg == vid])
            assert len(values) == 1 and values[0] > 0


def test_night_is_dark_and_day_is_bright(tmp_path, day_clip):
    video, _ = day_clip
    synth.generate("curved-night", tmp_path / "night.mp4", frames=20, cache_dir=tmp_path / "c")
    day, night = _luma(video), _luma(tmp_path / "night.mp4")
    assert 5.0 <= night <= 35.0
    assert day > 90.0 and day > 4 * night


def test_curved_road_bends_both_ways_straight_road_does_not(curved, straight):
    assert curved.theta.max() > 94.0 and curved.theta.min() < 86.0
    assert np.mean(np.abs(curved.theta - 90.0) > 3.0) > 0.3
    assert np.all(np.abs(straight.theta - 90.0) < 2.5)


def test_ego_lane_lines_straddle_the_agent(curved, straight):
    for run in (curved, straight):
        both = [any(0.25 * W < x < W / 2 for x in xs) and any(W / 2 < x < 0.75 * W for x in xs) for xs in run.xs]
        assert np.mean(both) > 0.95
        # Ego lane at about 0.38w / 0.62w; the road edges inside the frame (about 0.15w / 0.85w).
        left = np.median([max(x for x in xs if x < W / 2) for xs in run.xs])
        right = np.median([min(x for x in xs if x > W / 2) for xs in run.xs])
        assert abs(left - 0.38 * W) < 0.04 * W and abs(right - 0.62 * W) < 0.04 * W
        edges = np.median([xs[0] for xs in run.xs]), np.median([xs[-1] for xs in run.xs])
        assert 0.08 * W < edges[0] < 0.2 * W and 0.8 * W < edges[1] < 0.92 * W


def test_traffic_approaches_recedes_and_changes_lanes(curved):
    assert curved.lane_changes >= 1
    tracked = [h for h in curved.heights.values() if len(h) >= 25]
    grew = [h for h in tracked if max(h[len(h) // 2 :]) > 1.5 * min(h[: len(h) // 2])]
    shrank = [h for h in tracked if min(h[len(h) // 2 :]) < max(h[: len(h) // 2]) / 1.5]
    assert grew and shrank
    # Some vehicles come close enough to reach the agent's rows.
    reached = [t for t in _truths("straight-day", 250) if len(t.boxes) and (t.boxes[:, 3] > Y_AGENT - 20).any()]
    assert reached


def test_traffic_density_changes_the_number_of_vehicles():
    empty = [len(t.boxes) for _, t, _ in synth.iter_clip("straight-day", frames=10, traffic=0.0)]
    dense = [len(t.boxes) for _, t, _ in synth.iter_clip("straight-day", frames=10, traffic=3.0)]
    assert sum(empty) == 0 and np.mean(dense) > 3


# ------------------------------------------------------------------ errors


@pytest.mark.parametrize(
    "kwargs",
    [
        {"scenario": "rainy-day"},
        {"scenario": "curved-day", "frames": 0},
        {"scenario": "curved-day", "frames": -5},
        {"scenario": "curved-day", "seed": -1},
        {"scenario": "curved-day", "traffic": -1.0},
        {"scenario": "curved-day", "w": 8},
    ],
)
def test_bad_arguments_raise_config_error_and_write_nothing(tmp_path, kwargs):
    out, cache_dir = tmp_path / "out" / "clip.mp4", tmp_path / "cache"
    with pytest.raises(ConfigError) as err:
        synth.generate(kwargs.pop("scenario"), out, cache_dir=cache_dir, **kwargs)
    if "rainy" in str(err.value):
        assert "straight-day" in str(err.value) and "curved-night" in str(err.value)
    assert not out.exists() and not cache_dir.exists()
    assert not any(p.is_file() for p in tmp_path.rglob("*"))


def test_failure_mid_clip_leaves_nothing_behind(tmp_path, monkeypatch):
    render = render_module.Renderer.render
    calls = {"n": 0}

    def flaky(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 5:
            raise RuntimeError("boom")
        return render(self, *args, **kwargs)

    monkeypatch.setattr(render_module.Renderer, "render", flaky)
    with pytest.raises(RuntimeError, match="boom"):
        synth.generate("straight-day", tmp_path / "clip.mp4", frames=20, cache_dir=tmp_path / "cache")
    assert list(tmp_path.iterdir()) == []  # no mp4, no cache, not even the cache folder


# ----------------------------------------------------------------- builtin


def test_builtin_generates_once_then_reuses(tmp_path, monkeypatch):
    short = dataclasses.replace(scenarios.SCENARIOS["straight-day"], frames=12)
    monkeypatch.setitem(scenarios.SCENARIOS, "straight-day", short)
    first = synth.builtin("straight-day", cache_dir=tmp_path)
    video = synth.builtin_video_path("straight-day", tmp_path)
    assert video == tmp_path / "synthetic" / f"straight-day-s0-g{synth.GENERATOR_VERSION}.mp4"
    assert video.is_file() and first.n_frames == 12 and first.video_path == video.resolve()
    stamp = (video.stat().st_mtime_ns, (first.path / "meta.json").stat().st_mtime_ns)

    def no_render(*args, **kwargs):
        raise AssertionError("builtin() regenerated a clip that exists")

    monkeypatch.setattr(clips_module, "iter_clip", no_render)
    again = synth.builtin("straight-day", cache_dir=tmp_path)
    assert again.path == first.path
    assert (video.stat().st_mtime_ns, (again.path / "meta.json").stat().st_mtime_ns) == stamp
    # Another w: the mp4 is kept, only the ground truth is recomputed.
    monkeypatch.undo()
    monkeypatch.setitem(scenarios.SCENARIOS, "straight-day", short)
    other_w = synth.builtin("straight-day", w=112, cache_dir=tmp_path)
    assert other_w.w == 112 and other_w.path != first.path
    assert video.stat().st_mtime_ns == stamp[0]
    with pytest.raises(ConfigError):
        synth.builtin("foggy", cache_dir=tmp_path)


# --------------------------------------------------------------------- CLI


def test_cli_synth(tmp_path, capsys):
    out = tmp_path / "clip.mp4"
    rc = cli.main(["synth", "--scenario", "curved-night", "--frames", "8", "--seed", "3", "--traffic", "2",
                   "--cache-dir", str(tmp_path / "cache"), "-w", "96", "-o", str(out), "--quiet"])
    assert rc == 0 and out.is_file()
    text = capsys.readouterr().out
    assert str(out.resolve()) in text and str(tmp_path / "cache") in text
    assert "8 frames" in text and "boxes/frame" in text and "lanes/frame" in text
    rc = cli.main(["synth", "--scenario", "curved-night", "--frames", "0", "-o", str(tmp_path / "bad.mp4"),
                   "--cache-dir", str(tmp_path / "cache2")])
    assert rc == 2 and not (tmp_path / "bad.mp4").exists()


def test_cli_help_describes_every_option(capsys):
    with pytest.raises(SystemExit):
        cli.main(["synth", "--help"])
    text = capsys.readouterr().out
    for option in ("--scenario", "--frames", "--seed", "--traffic", "--cache-dir", "-w", "-o"):
        assert option in text
    assert "vehicles per lane per 100 m" in text and "straight-day" in text
