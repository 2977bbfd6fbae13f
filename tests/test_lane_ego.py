"""The uncertainty flag of an ego line extrapolated from far above the agent row (envs/perception/lane_ego.py)."""

from __future__ import annotations

import numpy as np

from videodrive.envs.perception import lane_ego, pipeline
from videodrive.envs.perception.lane_ego import EGO_REACH, extrapolated_ego, near_gap

W = 224
Y = 213.0


def line(x_near: float, y_near: float, x_far: float, y_far: float) -> np.ndarray:
    return np.array([[x_near, y_near], [x_far, y_far]], np.float32)


def test_near_gap():
    assert near_gap(line(40, 220, 100, 120), Y) < 0 and near_gap(line(40, 150, 100, 120), Y) == Y - 150


def test_a_far_ego_line_is_flagged_and_a_reaching_one_is_not():
    reaching = [line(30, 215, 100, 120), line(200, 215, 130, 120)]
    far_right = [reaching[0], line(170, Y - EGO_REACH * W - 5, 130, 120)]
    assert not extrapolated_ego(reaching, Y, W)
    assert extrapolated_ego(far_right, Y, W)
    # A far line outside the ego pair does not flag the frame: the ego lines reach the row.
    assert not extrapolated_ego([*reaching, line(-60, 150, 60, 120)], Y, W)


def test_the_cache_stats_list_the_flagged_frames():
    reaching = [line(30, 215, 100, 120), line(200, 215, 130, 120)]
    far = [reaching[0], line(170, 140, 130, 120)]
    stats = pipeline.lane_stats([reaching, far, reaching, far], W)
    assert stats["lanes_extrapolated_frames"] == [1, 3]
    assert lane_ego.EGO_REACH * W < Y - 140  # the far line of the test is far by the module's own measure
