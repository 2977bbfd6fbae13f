"""Obstacles over time (envs/perception/object_track.py, ByteTrack) and the yolo class policy, on made-up detections."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import onnx_models

from videodrive.envs.errors import ConfigError
from videodrive.envs.perception.base import Detections, make_backend
from videodrive.envs.perception.coco import ANIMAL_CLASSES, OBSTACLE_CLASSES, class_name
from videodrive.envs.perception.object_track import ObjectTracker, tracker_confidence

W = 224
TRUCK = np.array([[90.0, 100.0, 134.0, 150.0]], np.float32)


def det(boxes: np.ndarray, score: float, cls: int = 7) -> Detections:
    n = len(boxes)
    return Detections(np.asarray(boxes, np.float32).reshape(-1, 4), np.full(n, cls, np.int16), np.full(n, score, np.float32))


class TestObjectTracker:
    def test_a_missed_obstacle_is_held_then_dropped(self):
        tracker = ObjectTracker(W, 0.3, hold=3)
        for _ in range(5):
            assert len(tracker(det(TRUCK, 0.6))) == 1
        held = [tracker(Detections.empty()) for _ in range(5)]
        assert [len(d) for d in held] == [1, 1, 1, 0, 0]
        np.testing.assert_allclose(held[0].boxes[0], TRUCK[0], atol=3.0)  # where the motion model puts it
        assert held[0].classes[0] == 7 and held[0].scores[0] == pytest.approx(0.6)

    def test_a_low_score_box_counts_only_when_it_continues_a_track(self):
        alone = ObjectTracker(W, 0.3)
        assert all(len(alone(det(TRUCK, 0.2))) == 0 for _ in range(3))  # never confident: never an obstacle
        tracked = ObjectTracker(W, 0.3)
        for _ in range(3):
            tracked(det(TRUCK, 0.6))
        out = tracked(det(TRUCK + 1.0, 0.2))  # the same truck, seen only faintly
        assert len(out) == 1 and out.scores[0] == pytest.approx(0.2)

    def test_a_track_started_just_above_the_threshold_is_kept_by_faint_boxes(self):
        # ByteTrack confirms a new track only by a match of IoU·confidence >= 0.3: on raw scores a truck seen at
        # 0.35 and then at 0.15 (rainy.mp4) was never confirmed; relative confidences keep it.
        tracker = ObjectTracker(W, 0.3)
        assert [len(tracker(det(TRUCK, 0.35))) for _ in range(3)] == [1, 1, 1]
        faint = [tracker(det(TRUCK + 0.5 * k, 0.15)) for k in range(20)]
        assert all(len(d) == 1 and d.scores[0] == pytest.approx(0.15) for d in faint)
        assert tracker_confidence(np.array([0.15, 0.3, 0.6]), 0.3).tolist() == pytest.approx([0.5, 1.0, 1.0])

    def test_boxes_stay_inside_the_frame(self):
        tracker = ObjectTracker(W, 0.3, hold=5)
        for k in range(6):
            tracker(det(np.array([[180.0 + 8 * k, 100.0, 222.0, 150.0]]), 0.6))
        for _ in range(5):
            out = tracker(Detections.empty())
            assert (out.boxes >= 0).all() and (out.boxes <= W).all()


class TestClassPolicy:
    def test_default_classes_are_road_users_and_animals(self):
        assert set(OBSTACLE_CLASSES) == {0, 1, 2, 3, 5, 6, 7, *range(14, 24)}
        assert ANIMAL_CLASSES[19] == "cow" and class_name(6) == "train" and class_name(99) == "99"

    def test_all_keeps_every_class_and_bad_values_are_one_error(self, tmp_path):
        rows = np.stack([onnx_models.yolo_row(0.5, 0.5, 0.2, 0.2, 13, 0.9), onnx_models.yolo_row(0.2, 0.6, 0.1, 0.1, 19, 0.8)])
        model = str(onnx_models.constant_detector(tmp_path / "det.onnx", rows))
        frame = np.zeros((90, 160, 3), np.uint8)
        default = make_backend("objects", {"name": "yolo", "model": model, "track": False}, W).detect(frame)
        assert default.classes.tolist() == [19]  # the cow stays, the bench goes
        every = make_backend("objects", {"name": "yolo", "model": model, "classes": "all", "track": False}, W).detect(frame)
        assert sorted(every.classes.tolist()) == [13, 19]
        with pytest.raises(ConfigError, match="classes='animals' must be 'all' or a list of class ids"):
            make_backend("objects", {"name": "yolo", "model": model, "classes": "animals"}, W)

    def test_tracking_backend_reports_a_missed_frame(self, tmp_path):
        rows = np.stack([onnx_models.yolo_row(0.5, 0.6, 0.2, 0.2, 7, 0.9)])
        model = str(onnx_models.constant_detector(tmp_path / "det.onnx", rows))
        backend = make_backend("objects", {"name": "yolo", "model": model}, W)
        frame = np.zeros((90, 160, 3), np.uint8)
        for _ in range(3):
            assert len(backend.track(backend.detect(frame))) == 1
        assert len(backend.track(Detections.empty())) == 1  # missed by the detector, still in the cache
