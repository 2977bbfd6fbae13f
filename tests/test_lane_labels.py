"""Scoring lanes against TuSimple-format labels (envs/perception/lane_labels.py)."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from videodrive.envs import mdp
from videodrive.envs.errors import ConfigError
from videodrive.envs.perception import lane_labels as LL

W = 224
Y = mdp.agent_row(W, 20.0)
SIZE = (1280, 720)
H_SAMPLES = list(range(160, 720, 10))


def straight(x_bottom: float, x_top: float, top: int = 300) -> list[int]:
    """A labelled line from (x_top, top) to (x_bottom, 710), −2 above ``top``."""
    return [int(round(x_top + (x_bottom - x_top) * (y - top) / (710 - top))) if y >= top else -2 for y in H_SAMPLES]


@pytest.fixture
def folder(tmp_path):
    cv2.imwrite(str(tmp_path / "f.png"), np.zeros((720, 1280, 3), np.uint8))
    row = {"raw_file": "clips/x/20.jpg", "local_image": "f.png", "h_samples": H_SAMPLES,
           "lanes": [straight(150, 600), straight(1150, 680), straight(-600, 500, 350)]}
    (tmp_path / "labels.json").write_text(json.dumps(row) + "\n")
    return tmp_path


def test_the_labels_score_perfectly_against_themselves(folder):
    frame = LL.load_labels(folder)[0]
    truth = LL.label_lanes(frame, W, SIZE)
    s = LL.score_frame(truth, frame, w=W, y=Y, size=SIZE)
    assert s["left_found"] and s["right_found"] and s["left_err"] < 1e-6 and s["right_err"] < 1e-6
    assert s["accuracy"] == pytest.approx(1.0) and s["theta"] == pytest.approx(s["theta_label"])


def test_errors_and_accuracy_of_shifted_lines(folder):
    frame = LL.load_labels(folder)[0]
    truth = LL.label_lanes(frame, W, SIZE)
    shift = np.array([10.0 * W / 1280, 0.0])  # 10 px of 1280: inside TuSimple's 20 px
    s = LL.score_frame([lane + shift for lane in truth], frame, w=W, y=Y, size=SIZE)
    assert s["left_err"] == pytest.approx(10 * W / 1280, abs=1e-3) and s["accuracy"] == pytest.approx(1.0)
    far = np.array([200.0 * W / 1280, 0.0])  # 200 px: the labelled points are missed, the absent rows still agree
    s = LL.score_frame([lane + far for lane in truth], frame, w=W, y=Y, size=SIZE)
    assert 0.2 < s["accuracy"] < 0.6


def test_line_accuracy_counts_the_rows_both_leave_absent():
    gt = np.array([-2, -2, 100, 110, 120, 130], np.float64)
    assert LL.line_accuracy(gt + np.array([0, 0, 25, 25, 25, 25]), gt, 20.0) == pytest.approx(2 / 6)
    assert LL.line_accuracy(gt + np.array([0, 0, 5, 5, 25, 25]), gt, 20.0) == pytest.approx(4 / 6)


def test_a_missing_ego_line_is_not_found(folder):
    frame = LL.load_labels(folder)[0]
    left_only = LL.label_lanes(frame, W, SIZE)[:1]
    s = LL.score_frame(left_only, frame, w=W, y=Y, size=SIZE)
    assert s["left_found"] and not s["right_found"] and s["right_err"] is None


def test_crop_maps_lanes_back_to_the_frame(folder):
    frame = LL.load_labels(folder)[0]
    truth = LL.label_lanes(frame, W, SIZE)
    crop = [0, 0, 1280, 640]  # perceived in a cropped frame: rows scale by 640/720
    src = [lane * np.array([1280 / W, 720 / W]) for lane in truth]
    in_crop = [(lane - [0, 0]) * np.array([W / 1280, W / 640]) for lane in src]
    s = LL.score_frame(in_crop, frame, w=W, y=Y, size=SIZE, crop=crop)
    assert s["left_err"] < 1e-3 and s["accuracy"] == pytest.approx(1.0)


def test_tusimple_drops_the_worst_of_five_lines():
    h = np.array(H_SAMPLES, np.float64)
    gt = [np.array(straight(100 + 200 * k, 600), np.float64) for k in range(5)]
    pred = gt[:4]  # the fifth is missed: TuSimple drops the worst of more than four
    assert LL.tusimple_accuracy(pred, gt, h) == pytest.approx(1.0)


def test_bad_label_files_are_one_clear_error(tmp_path):
    (tmp_path / "labels.json").write_text('{"lanes": [[1, 2]], "h_samples": [1, 2]}\n')
    with pytest.raises(ConfigError, match="line 1 is not a TuSimple label"):
        LL.load_labels(tmp_path)
    (tmp_path / "labels.json").write_text('{"lanes": [[1, 2]], "h_samples": [1, 2], "raw_file": "nope.jpg"}\n')
    with pytest.raises(ConfigError, match="image .*nope.jpg does not exist"):
        LL.load_labels(tmp_path)


@pytest.mark.shared
def test_the_shared_dev_labels_load_and_match_themselves(shared_data):
    folders = LL.label_folders(shared_data)
    assert [f.name for f in folders] == ["lanes_tusimple_dev"]
    for frame in LL.load_labels(folders[0]):
        s = LL.score_frame(LL.label_lanes(frame, W, SIZE), frame, w=W, y=Y, size=SIZE)
        # Not 1: a labelled line that stops above the bottom row inside the frame is continued down here
        # (as the env continues every line), and those rows count as wrong.
        assert s["left_err"] < 1e-6 and s["right_err"] < 1e-6 and s["accuracy"] >= 0.95
