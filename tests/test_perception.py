"""Perception backends and the cache build, on drawn clips and hand-written ONNX models (no shared data)."""

from __future__ import annotations

import json
import warnings

import cv2
import numpy as np
import pytest

from videodrive.bench import cli
from videodrive.envs import cache as cache_mod
from videodrive.envs import mdp, sources
from videodrive.envs.errors import ConfigError, ModelError, VideoError
from videodrive.envs.perception import NULL_PERCEPTION, PerceptionWarning, build_cache, canonical_perception, perceive_frames
from videodrive.envs.perception.base import Backends, Detections, make_backend
from videodrive.envs.perception.ground_plane import GroundPlaneDepth, vanishing_row
from videodrive.envs.perception.lane_fit import LaneHold
from videodrive.envs.perception.maps import instance_map, nearest_first
from videodrive.envs.perception.metrics import has_both_sides, match_boxes, score_lanes
from videodrive.envs.perception.pipeline import cache_location
from helpers import onnx_models
from helpers.perception_clips import LEFT_BOTTOM, RIGHT_BOTTOM, road_frame, true_x, write_road, write_truncated, write_zero_frames

W = 224
Y_AGENT = mdp.agent_row(W, 40)


def bgr(rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)


def no_partial_cache(cache_dir) -> bool:
    """Nothing (not even a temporary build directory) was left in the cache directory."""
    return not any(cache_dir.iterdir()) if cache_dir.exists() else True


@pytest.fixture
def road(tmp_path):
    return write_road(tmp_path / "road.mp4", n=24)


@pytest.fixture
def detector(tmp_path):
    rows = np.stack(
        [
            onnx_models.yolo_row(0.50, 0.70, 0.20, 0.20, 2, 0.90),  # car, near
            onnx_models.yolo_row(0.51, 0.70, 0.20, 0.20, 2, 0.60),  # same car, suppressed by NMS
            onnx_models.yolo_row(0.51, 0.70, 0.20, 0.20, 7, 0.50),  # a truck on it: another class survives NMS
            onnx_models.yolo_row(0.30, 0.40, 0.05, 0.05, 2, 0.45),  # far car
            onnx_models.yolo_row(0.80, 0.50, 0.10, 0.10, 2, 0.30),  # below the score threshold
            onnx_models.yolo_row(0.10, 0.10, 0.10, 0.10, 13, 0.95),  # a bench: not a road user
        ]
    )
    return onnx_models.constant_detector(tmp_path / "det.onnx", rows)


# ------------------------------------------------------------------- config
class TestConfig:
    def test_null_perception_is_its_own_canonical_form(self):
        assert canonical_perception(NULL_PERCEPTION) == NULL_PERCEPTION
        assert canonical_perception({}) == NULL_PERCEPTION

    def test_defaults_are_filled_and_order_does_not_matter(self):
        a = canonical_perception({"lanes": "hough", "depth": "ground-plane"})
        b = canonical_perception({"depth": {"name": "ground-plane"}, "lanes": {"name": "hough", "max_lanes": 4}})
        assert a == b
        assert a["lanes"]["name"] == "hough" and "canny" in a["lanes"] and a["lanes"]["version"] >= 1

    def test_model_paths_are_absolute_and_fingerprinted(self, detector, tmp_path, monkeypatch):
        monkeypatch.chdir(tmp_path)
        c = canonical_perception({"objects": {"name": "yolo", "model": "det.onnx"}})
        assert c["objects"]["model"] == str(detector.resolve())
        assert c["objects"]["model_sha256"] == cache_mod.file_sha256(detector)

    def test_a_changed_model_changes_the_cache_key(self, road, detector, tmp_cache):
        config = {"objects": {"name": "yolo", "model": str(detector)}}
        before = cache_location(road, config, cache_dir=tmp_cache)[0]
        onnx_models.constant_detector(detector, np.stack([onnx_models.yolo_row(0.5, 0.5, 0.1, 0.1, 2, 0.9)]))
        assert cache_location(road, config, cache_dir=tmp_cache)[0] != before

    def test_a_new_auto_crop_search_changes_the_cache_key(self, road, tmp_cache, monkeypatch):
        from videodrive.envs.perception import pipeline

        auto, fixed = {"lanes": "hough"}, {"lanes": "hough", "crop": "0,0,64,48"}
        before = {k: cache_location(road, c, cache_dir=tmp_cache)[0] for k, c in (("auto", auto), ("fixed", fixed))}
        monkeypatch.setattr(pipeline, "AUTO_VERSION", pipeline.AUTO_VERSION + 1)
        assert cache_location(road, auto, cache_dir=tmp_cache)[0] != before["auto"]
        assert cache_location(road, fixed, cache_dir=tmp_cache)[0] == before["fixed"]  # a given box is not searched for
        assert "crop_version" not in cache_location(road, auto, cache_dir=tmp_cache)[2]  # the config itself is unchanged

    @pytest.mark.parametrize(
        "config, message",
        [
            ({"lane": "hough"}, r"unknown perception keys \['lane'\]"),
            ({"lanes": "ufld"}, r"unknown lanes backend 'ufld'; choose one of \['hough', 'none', 'twinlitenet'\]"),
            ({"lanes": {"name": "hough", "cany": [1, 2]}}, r"unknown option\(s\) \['cany'\] for the lanes backend 'hough'"),
            ({"objects": "yolo"}, r"needs a model file: give it as option 'model'"),
            ({"lanes": {"name": "hough", "top": 0.9, "bottom": 0.5}}, r"top=0.9, bottom=0.5 must satisfy"),
        ],
    )
    def test_bad_configs_are_one_clear_error(self, config, message):
        with pytest.raises(ConfigError, match=message):
            Backends.build(config, W)


# ----------------------------------------------------------------- objects
class TestYolo:
    def test_threshold_class_filter_nms_and_mapping(self, detector):
        det = make_backend("objects", {"name": "yolo", "model": str(detector), "score": 0.4, "track": False}, W).detect(
            np.zeros((90, 160, 3), np.uint8)
        )
        assert sorted(det.classes.tolist()) == [2, 2, 7]
        car = det.boxes[np.argmax(det.scores)]
        assert det.scores.max() == pytest.approx(0.9)
        np.testing.assert_allclose(car, [0.4 * W, 0.6 * W, 0.6 * W, 0.8 * W], atol=1e-3)  # normalised → w×w
        assert det.boxes.dtype == np.float32 and det.classes.dtype == np.int16

    def test_score_and_class_options(self, detector):
        det = make_backend("objects", {"name": "yolo", "model": str(detector), "score": 0.55, "classes": [2], "track": False}, W).detect(
            np.zeros((64, 64, 3), np.uint8)
        )
        assert det.classes.tolist() == [2] and det.scores.tolist() == [pytest.approx(0.9)]

    def test_missing_model(self, tmp_path):
        with pytest.raises(ModelError, match=r"objects model file .*nope.onnx does not exist"):
            Backends.build({"objects": {"name": "yolo", "model": str(tmp_path / "nope.onnx")}}, W)

    def test_not_an_onnx_file(self, tmp_path):
        fake = tmp_path / "weights.onnx"
        fake.write_text("[net]\nbatch=1\n")  # a Darknet .cfg renamed
        with pytest.raises(ModelError, match=r"weights.onnx is not a valid ONNX model"):
            Backends.build({"objects": {"name": "yolo", "model": str(fake)}}, W)

    def test_output_shape_that_does_not_fit(self, tmp_path):
        bad = onnx_models.misshaped_detector(tmp_path / "seg.onnx")
        with pytest.raises(ModelError, match=r"outputs 'dets' of shape \[1, 3, 64, 64\]; a YOLO-style detector must output N×\(5\+C\)"):
            Backends.build({"objects": {"name": "yolo", "model": str(bad)}}, W)

    def test_too_few_classes_for_the_road_users(self, tmp_path):
        rows = np.zeros((3, 5 + 3), np.float32)
        small = onnx_models.constant_detector(tmp_path / "three.onnx", rows)
        with pytest.raises(ModelError, match=r"scores 3 classes, but the kept class ids go up to 23 \(COCO road users, train and animals\)"):
            Backends.build({"objects": {"name": "yolo", "model": str(small)}}, W)
        Backends.build({"objects": {"name": "yolo", "model": str(small), "classes": [0, 2]}}, W)


class TestMaps:
    def test_instance_ids_nearest_first_and_near_covers_far(self):
        det = Detections(
            np.array([[10, 10, 60, 40], [30, 20, 90, 100]], np.float32), np.array([2, 7], np.int16), np.array([0.9, 0.8], np.float32)
        )
        near = nearest_first(det)
        assert near.classes.tolist() == [7, 2]  # the box reaching lower (y2 = 100) is nearer
        seg = instance_map(near, W)
        assert seg[50, 50] == 1 and seg[15, 15] == 2 and seg[30, 50] == 1  # overlap: the nearer one
        assert seg[150, 150] == 0 and seg.dtype == np.uint8


# ------------------------------------------------------------------- lanes
class TestHough:
    @pytest.mark.parametrize("brightness", [1.0, 0.06])  # day, and a night frame (mean luma ≈ 5/255)
    def test_finds_both_lines_where_they_are(self, brightness):
        lanes = make_backend("lanes", "hough", W).find(bgr(road_frame(3, brightness=brightness)))
        assert has_both_sides(lanes, Y_AGENT, W)
        xs = sorted(mdp.lane_x_at_row(lane, Y_AGENT) for lane in lanes)
        assert xs[0] == pytest.approx(true_x(LEFT_BOTTOM, Y_AGENT), abs=2.0)
        assert xs[-1] == pytest.approx(true_x(RIGHT_BOTTOM, Y_AGENT), abs=2.0)
        for lane in lanes:  # near end first, K points
            assert lane.shape == (8, 2) and lane[0, 1] > lane[-1, 1]
        assert mdp.frame_lane_angle(lanes) == pytest.approx(90.0, abs=3.0)

    @pytest.mark.parametrize("curve, side", [(90.0, "right"), (-90.0, "left")])
    def test_theta_lane_leans_to_the_bend(self, curve, side):
        lanes = make_backend("lanes", "hough", W).find(bgr(road_frame(0, curve=curve)))
        theta = mdp.frame_lane_angle(lanes)
        assert (theta < 85.0) if side == "right" else (theta > 95.0)

    def test_no_lane_on_an_empty_road(self):
        assert make_backend("lanes", "hough", W).find(bgr(road_frame(0, lanes=False))) == []

    def test_hold_keeps_a_missing_side_for_a_few_frames(self):
        left = [np.array([[50.0, 220.0], [100.0, 120.0]], np.float32)]
        right = [np.array([[180.0, 220.0], [130.0, 120.0]], np.float32)]
        hold = LaneHold(W, 2)
        assert len(hold(left + right)) == 2
        assert len(hold(left)) == 2 and len(hold(left)) == 2  # right held for 2 frames
        assert len(hold(left)) == 1


# ------------------------------------------------------------------- depth
class TestGroundPlane:
    def test_rows_follow_the_camera_and_objects_take_their_bottom_edge(self):
        gp = GroundPlaneDepth(W, horizon=0.5)
        det = Detections(np.array([[100, 120, 140, 170]], np.float32), np.array([2], np.int16), np.array([0.9], np.float32))
        depth = gp.inverse_depth(None, [], det)
        assert depth.shape == (W, W) and depth.dtype == np.uint8
        assert depth[W - 1, 0] == 255 and depth[100, 0] == 0  # near = bright, sky = 0
        assert np.all(np.diff(depth[:, 0].astype(int)) >= 0)  # brighter going down
        assert np.all(depth[120:170, 100:140] == depth[169, 0])  # the box takes its bottom row's depth

    def test_horizon_from_the_vanishing_point_smoothed(self):
        lanes = [np.array([[40.0, 223.0], [100.0, 123.0]], np.float32), np.array([[184.0, 223.0], [124.0, 123.0]], np.float32)]
        v = vanishing_row(lanes, W)
        assert v == pytest.approx(103.0, abs=0.5)  # both lines reach x = 112 at y = 103
        gp = GroundPlaneDepth(W, horizon=0.5, smoothing=0.5)
        gp.inverse_depth(None, lanes, Detections.empty())
        assert gp.horizon_row == pytest.approx(0.5 * 112 + 0.5 * 103, abs=0.5)
        gp.inverse_depth(None, [], Detections.empty())  # no pair: held
        assert gp.horizons[-1] == gp.horizons[-2]

    def test_onnx_depth_model(self, tmp_path):
        model = onnx_models.brightness_depth(tmp_path / "depth.onnx")
        depth = make_backend("depth", {"name": "onnx", "model": str(model)}, W)
        frame = np.zeros((90, 160, 3), np.uint8)
        frame[45:] = 200  # a bright lower half: "near"
        out = depth.inverse_depth(depth.estimate(frame), [], Detections.empty())
        assert out.shape == (W, W) and out[W - 1, 5] == 255 and out[5, 5] == 0

    def test_onnx_depth_model_that_does_not_fit(self, tmp_path):
        bad = onnx_models.misshaped_detector(tmp_path / "rgb.onnx")
        with pytest.raises(ModelError, match=r"expected one depth map"):
            make_backend("depth", {"name": "onnx", "model": str(bad)}, W)


# ------------------------------------------------------------------ metrics
def test_metrics():
    truth = [np.array([[67.0, 223.0], [100.0, 120.0]]), np.array([[157.0, 223.0], [124.0, 120.0]])]
    found = [truth[0] + [1.5, 0.0]]
    s = score_lanes(found, truth, Y_AGENT, W)
    assert s.position == [pytest.approx(1.5)] and s.missed == 1 and s.angle is None
    assert match_boxes(np.array([[0, 0, 10, 10], [50, 50, 60, 60]]), np.array([[1, 1, 10, 10]])) == (1, 2, 1)


def test_theta_lane_over_one_band_drops_the_lanes_extent_but_not_which_lanes():
    rows = np.linspace(223.0, 137.0, 12)
    curve = lambda x0, b: np.stack([x0 + b * (223.0 - rows) + 0.004 * (223.0 - rows) ** 2, rows], 1)  # noqa: E731
    truth = [curve(30.0, 0.5), curve(84.0, 0.2), curve(136.0, -0.1), curve(190.0, -0.4)]
    seen = [lane[:7] for lane in truth]  # exactly the truth's lines, seen only two thirds of the way up
    s = score_lanes(seen, truth, Y_AGENT, W)
    assert s.theta_env > 2.0  # the chords of shorter lanes on a curve lean less
    assert s.theta_band == pytest.approx(0.0, abs=1e-6)
    lopsided = score_lanes([seen[1], seen[3]], truth, Y_AGENT, W)  # which lanes still counts
    assert lopsided.theta_band > 5.0


# ------------------------------------------------------------ cache builds
class TestBuildCache:
    def test_build_then_hit(self, road, detector, tmp_cache):
        config = {"objects": {"name": "yolo", "model": str(detector), "score": 0.4}, "lanes": "hough", "depth": "ground-plane"}
        cache = build_cache(road, config, cache_dir=tmp_cache)
        assert cache.n_frames == 24 and cache.w == W
        assert cache.meta["perception"] == canonical_perception(config)
        assert cache.meta["stats"]["frames_both_sides"] == 24
        boxes, classes, _ = cache.boxes(0)
        assert len(boxes) == 3 and classes[0] == 2  # nearest first
        assert cache.maps[0, 1].max() == 3  # three instances in the segmentation map
        table = cache.lane_table(cache.meta["y_agent"])
        assert table.left[0] == pytest.approx(true_x(LEFT_BOTTOM, Y_AGENT), abs=2.0)
        mtime = (cache.path / "meta.json").stat().st_mtime_ns
        again = build_cache(road, config, cache_dir=tmp_cache)  # a hit: opened, not rebuilt (its speed: benchmarks)
        assert again.path == cache.path and (cache.path / "meta.json").stat().st_mtime_ns == mtime

    def test_a_moved_video_hits_its_cache_and_plays_from_where_it_is(self, road, tmp_cache, tmp_path):
        import gymnasium as gym

        import videodrive.envs  # noqa: F401

        config = {"lanes": "hough", "depth": "ground-plane"}
        built = build_cache(road, config, cache_dir=tmp_cache)
        moved = tmp_path / "elsewhere" / "road.mp4"
        moved.parent.mkdir()
        road.rename(moved)  # same content, another path; the recorded one is gone
        for hit in (build_cache(moved, config, cache_dir=tmp_cache), sources.open_source(str(moved), "auto", w=W, cache_dir=tmp_cache)):
            assert hit.path == built.path and hit.video_path == moved.resolve()
        env = gym.make("videodrive/VideoDrive-v0", video=str(moved), perception=config, cache_dir=tmp_cache, render_mode="rgb_array")
        env.reset(seed=0)
        frame = env.render()  # drawn on the frames read from the moved file
        assert frame.ndim == 3 and frame.std() > 0
        env.close()

    def test_workers_give_the_same_cache(self, road, tmp_cache, tmp_path):
        config = {"lanes": "hough", "depth": "ground-plane"}
        one = build_cache(road, config, cache_dir=tmp_cache)
        two = build_cache(road, config, cache_dir=tmp_path / "other", workers=2)
        assert two.meta["tables_sha256"] == one.meta["tables_sha256"] and two.meta["maps_sha256"] == one.meta["maps_sha256"]

    def test_null_perception_still_builds(self, road, tmp_cache):
        cache = build_cache(road, NULL_PERCEPTION, cache_dir=tmp_cache)
        assert cache.meta["perception"] == NULL_PERCEPTION and cache.meta["stats"]["frames_without_lanes"] == 24

    def test_bad_model_fails_before_decoding_and_leaves_nothing(self, road, tmp_path, tmp_cache):
        bad = onnx_models.misshaped_detector(tmp_path / "seg.onnx")
        with pytest.raises(ModelError):
            build_cache(road, {"objects": {"name": "yolo", "model": str(bad)}}, cache_dir=tmp_cache)
        assert no_partial_cache(tmp_cache)

    @pytest.mark.parametrize("workers", [1, 2])
    def test_video_failing_part_way_names_the_frame_and_leaves_nothing(self, tmp_path, tmp_cache, workers):
        broken = write_truncated(tmp_path / "broken.avi")
        with pytest.raises(VideoError, match=r"failed to decode at frame \d+ of the 60"):
            build_cache(broken, {"lanes": "hough"}, cache_dir=tmp_cache, workers=workers)
        assert no_partial_cache(tmp_cache)

    def test_empty_video(self, tmp_path, tmp_cache):
        with pytest.raises(VideoError, match=r"no decodable frames|not a readable video"):
            build_cache(write_zero_frames(tmp_path / "empty.avi"), {"lanes": "hough"}, cache_dir=tmp_cache)
        assert no_partial_cache(tmp_cache)

    def test_no_lane_anywhere_warns_and_falls_back(self, tmp_path, tmp_cache):
        blank = write_road(tmp_path / "blank.mp4", n=10, lanes=False)
        with pytest.warns(PerceptionWarning, match=r"10 of 10 frames had no lane and use the paper's fallbacks"):
            cache = build_cache(blank, {"lanes": "hough", "depth": "ground-plane"}, cache_dir=tmp_cache)
        table = cache.lane_table(cache.meta["y_agent"])
        assert np.all(table.theta == 90.0) and np.all(table.left == 0.2 * W) and np.all(table.right == 0.8 * W)
        import gymnasium as gym

        import videodrive.envs  # noqa: F401

        env = gym.make("videodrive/VideoDrive-v0", video=str(blank), perception={"lanes": "hough", "depth": "ground-plane"}, cache_dir=tmp_cache)
        obs, info = env.reset(seed=0)
        assert info["l_lane"] == 0.2 * W and info["r_lane"] == 0.8 * W and info["theta_lane"] == 90.0
        env.step(env.action_space.sample())

    def test_perceive_frames_yields_every_frame(self, road):
        frames = list(perceive_frames(road, {"lanes": "hough", "depth": "ground-plane"}, W))
        assert len(frames) == 24 and all(f.inv_depth.shape == (W, W) for f in frames)


# --------------------------------------------------------------------- CLI
class TestCli:
    def test_build_hit_overlay_and_sheet(self, road, detector, tmp_cache, tmp_path, capsys):
        args = ["perceive", str(road), "--detector", str(detector), "--cache-dir", str(tmp_cache), "--workers", "1", "--no-progress"]
        overlay, sheet = tmp_path / "overlay.mp4", tmp_path / "sheet.png"
        assert cli.main([*args, "--overlay", str(overlay), "--contact-sheet", str(sheet)]) == 0
        out = capsys.readouterr().out
        assert "built " in out and "24 frames" in out and "lanes on both sides in 24/24 frames" in out
        assert cv2.VideoCapture(str(overlay)).get(cv2.CAP_PROP_FRAME_COUNT) == 24
        assert cv2.imread(str(sheet)) is not None
        assert cli.main(args) == 0
        assert "cache hit " in capsys.readouterr().out

    def test_set_and_bench(self, road, capsys):
        assert cli.main(["perceive", str(road), "--set", "lanes.max_lanes=2", "--bench", "--workers", "1"]) == 0
        result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert result["frames"] == 24 and result["fps"] > 0 and result["cache_hit_s"] > 0

    def test_no_lane_warning_is_printed(self, tmp_path, tmp_cache, capsys):
        blank = write_road(tmp_path / "blank.mp4", n=6, lanes=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert cli.main(["perceive", str(blank), "--cache-dir", str(tmp_cache), "--no-progress", "--workers", "1"]) == 0
        assert "warning: blank.mp4 (lanes: hough): 6 of 6 frames had no lane" in capsys.readouterr().err

    @pytest.mark.parametrize(
        "extra, message",
        [
            (["--detector", "missing.onnx"], "objects model file"),
            (["--lanes", "ufld"], "--lanes 'ufld': use hough, none or twinlitenet:MODEL.onnx"),
            (["--set", "lanes=3"], "write KIND.OPTION=VALUE"),
        ],
    )
    def test_bad_input_is_one_clear_error(self, road, tmp_cache, capsys, extra, message):
        assert cli.main(["perceive", str(road), "--cache-dir", str(tmp_cache), *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("videodrive perceive: error: ") and message in err and len(err.strip().splitlines()) == 1
        assert no_partial_cache(tmp_cache)

    def test_missing_video(self, tmp_path, capsys):
        assert cli.main(["perceive", str(tmp_path / "none.mp4")]) == 2
        assert "does not exist" in capsys.readouterr().err


def test_env_runs_on_a_perceived_clip(road, tmp_cache):
    """VideoDrive-v0 on a cache this package built, with both env checkers."""
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    import videodrive.envs  # noqa: F401

    env = gym.make("videodrive/VideoDrive-v0", video=str(road), perception={"lanes": "hough", "depth": "ground-plane"}, cache_dir=tmp_cache)
    gym_check_env(env.unwrapped)
    sb3_check_env(env.unwrapped)
    obs, info = env.reset(seed=0)
    assert info["l_lane"] == pytest.approx(true_x(LEFT_BOTTOM, Y_AGENT), abs=2.0)
    assert obs["map"].shape == (2, W, W) and obs["map"][0, -1].max() == 255


