"""Concrete joints as lane lines (envs/perception/joints.py, the hough backend's ``joint_lines`` option)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from videodrive.envs import mdp
from videodrive.envs.config import DEFAULT_AGENT_HEIGHT
from videodrive.envs.errors import ConfigError
from videodrive.envs.perception import joints
from videodrive.envs.perception import lane_labels as LL
from videodrive.envs.perception.base import Backends, canonical_perception
from videodrive.envs.perception.evaluate import labelled_clip
from videodrive.envs.perception.paint import contrast_maps
from videodrive.envs.perception.pipeline import perceive_frames

#: A search region of a 960×540 frame: its rows 270..518, the vanishing point above it.
WIDTH, HEIGHT, ROWS = 960, 540, 249
VANISH = (480.0, -100.0)
WINDOW = int(0.1 * WIDTH)


def ray(x_bottom: float, y: np.ndarray | float) -> np.ndarray:
    """x at row ``y`` of the road line through the vanishing point that meets the bottom row at ``x_bottom``."""
    vx, vy = VANISH
    return vx + (x_bottom - vx) * (np.asarray(y, np.float64) - vy) / (ROWS - vy)


def scene(
    *, paint: bool, joints_at: tuple[float, ...] = (150.0, 810.0), offset: float = -30.0, specks: int = 0, seed: int = 0
) -> np.ndarray:
    """A concrete lane: grey slab texture with ``specks`` bright grains, thin dark joints meeting the bottom row at
    ``joints_at``, and (``paint``) short bright dashes on the road line ``offset`` px (at the bottom row) beside each."""
    rng = np.random.default_rng(seed)
    v = np.clip(rng.normal(120, 6, (ROWS, WIDTH)), 0, 255).astype(np.uint8)
    for x, y in zip(rng.integers(0, WIDTH, specks), rng.integers(0, ROWS, specks)):
        cv2.circle(v, (int(x), int(y)), 1, 200, -1)
    for x in joints_at:
        cv2.line(v, (int(ray(x, 0)), 0), (int(ray(x, ROWS - 1)), ROWS - 1), 70, 2)
        if paint:
            for y0 in range(10, ROWS - 30, 60):  # a dash of 25 rows every 60 rows
                yy = np.array([y0, y0 + 25])
                xx = ray(x + offset, yy)
                cv2.line(v, (int(xx[0]), int(yy[0])), (int(xx[1]), int(yy[1])), 230, 5)
    return v


def texture_beside(joint_x: float, gap: float) -> np.ndarray:
    """Paint-test segments of lighter slab ``gap`` px (bottom row) inside the joint: what the fit took for the line."""
    yy = np.array([[60, 110], [130, 180], [190, 240]], np.float64)
    xx = ray(joint_x + gap, yy)
    return np.stack([xx[:, 1], yy[:, 1], xx[:, 0], yy[:, 0]], 1).astype(np.float32)


def run(v: np.ndarray, segments: np.ndarray) -> np.ndarray:
    bright, dark = contrast_maps(v, WINDOW, max(2, int(0.015 * WIDTH)))
    return joints.with_joints(segments, v, bright, dark, width=WIDTH, height=HEIGHT, window=WINDOW, canny=(40.0, 120.0))


def x_bottom(seg: np.ndarray) -> float:
    """Where a segment's line meets the bottom row."""
    x1, y1, x2, y2 = seg
    return float(x1 + (x2 - x1) * (ROWS - 1 - y1) / (y2 - y1))


def test_a_joint_with_paint_beside_it_becomes_the_paint_line_and_the_texture_goes():
    texture = np.concatenate([texture_beside(150.0, 60.0), texture_beside(150.0, -90.0)])  # inside the lane, and outside
    out = run(scene(paint=True), texture)
    assert not any(np.array_equal(t, o) for t in texture for o in out)  # the slab texture beside the joint is dropped
    assert len(out) >= 1
    # The added lines run through the dashes, 30 px beside each joint at the bottom row, not along the joints.
    for paint_x, joint_x in ((120.0, 150.0), (780.0, 810.0)):
        assert min(abs(x_bottom(o) - paint_x) for o in out) < 4.0
        assert all(abs(x_bottom(o) - joint_x) > 15.0 for o in out)


def test_a_dark_seam_without_paint_beside_it_changes_nothing():
    texture = texture_beside(150.0, 60.0)
    out = run(scene(paint=False, specks=3000), texture)  # bright grains here and there, but on no line
    np.testing.assert_array_equal(out, texture)


def test_groove_pixels_lie_on_a_thin_dark_line_and_not_on_a_step_edge():
    v = np.full((40, 200), 120, np.uint8)
    v[:, 60:62] = 70  # a joint: 2 px, darker than the road on both sides
    v[:, 140:] = 60  # a step: dark on one side only (the edge of a shadow or a kerb)
    side = max(2, int(round(joints.SIDE * WIDTH)))
    cols = np.flatnonzero(joints.groove_pixels(v, side).any(0))
    assert set(cols) == {59, 60, 61, 62}  # the line and the pixel either side, whose centre (x − 1..x + 1) reaches it


def test_the_dark_rim_beside_a_wide_painted_line_is_no_joint():
    rng = np.random.default_rng(1)
    v = np.clip(rng.normal(120, 6, (ROWS, WIDTH)), 0, 255).astype(np.uint8)
    for x in (150.0, 810.0):  # solid lines 60 px wide at the bottom row: the row mean beside them is lifted
        pts = np.array([[ray(x - 30, 0), 0], [ray(x + 30, 0), 0], [ray(x + 30, ROWS - 1), ROWS - 1], [ray(x - 30, ROWS - 1), ROWS - 1]])
        cv2.fillPoly(v, [pts.astype(np.int32)], 230)
    bright, dark = contrast_maps(v, WINDOW, max(2, int(0.015 * WIDTH)))
    assert len(joints.dark_segments(v, bright, dark, width=WIDTH, height=HEIGHT, canny=(40.0, 120.0))) == 0
    texture = texture_beside(150.0, 60.0)
    np.testing.assert_array_equal(run(v, texture), texture)


def test_paint_beside_finds_the_offset_and_refuses_bare_lines():
    v = scene(paint=True, joints_at=(150.0,), offset=25.0)
    excess = v.astype(np.int16) - cv2.blur(v, (WINDOW | 1, 1)).astype(np.int16)
    joint = joints.JointLine(a=float(ray(150.0, 0)), b=float(ray(150.0, 1) - ray(150.0, 0)), y_far=0.0, y_near=ROWS - 1.0, length=300.0)
    lane, half, share = joints.paint_beside(excess, joint, VANISH[1], width=WIDTH)
    assert lane.x(ROWS - 1) == pytest.approx(175.0, abs=3.0) and half < 10.0 and share >= joints.MIN_PAINT
    assert lane.x(VANISH[1]) == pytest.approx(VANISH[0], abs=2.0)  # still a line of the road: through the vanishing point
    bare = scene(paint=False, joints_at=(150.0,))
    excess = bare.astype(np.int16) - cv2.blur(bare, (WINDOW | 1, 1)).astype(np.int16)
    assert joints.paint_beside(excess, joint, VANISH[1], width=WIDTH) is None


def test_joint_lines_merges_collinear_pieces_and_finds_the_vanishing_row():
    yy = np.array([[20, 100], [120, 240]], np.float64)
    left = np.stack([ray(150, yy[:, 0]), yy[:, 0], ray(150, yy[:, 1]), yy[:, 1]], 1)
    right = np.stack([ray(800, yy[:, 0]), yy[:, 0], ray(800, yy[:, 1]), yy[:, 1]], 1)
    lines = joints.joint_lines(np.concatenate([left, right]), WIDTH)
    assert len(lines) == 2
    assert {round(float(ln.x(ROWS))) for ln in lines} == {150, 800}
    assert joints.vanishing_row(lines, ROWS) == pytest.approx(VANISH[1], abs=0.5)
    assert joints.vanishing_row(lines[:1], ROWS) is None  # one side only: no crossing


# ------------------------------------------------------------------ the hough option
def test_joint_lines_is_on_by_default_and_is_in_every_canonical_record():
    default = canonical_perception({"lanes": "hough"})
    assert default["lanes"]["joint_lines"] is True and default["lanes"]["version"] == 5
    assert Backends.build({"lanes": "hough"}, 224).lanes.options["joint_lines"] is True
    off = canonical_perception({"lanes": {"name": "hough", "joint_lines": False}})
    assert off["lanes"]["joint_lines"] is False and off != default
    assert canonical_perception(off) == off  # canonical again: a cache's record builds the backends it was made with
    assert Backends.build(off, 224).lanes.options["joint_lines"] is False


def test_bad_joint_lines_values_are_one_clear_error():
    with pytest.raises(ConfigError, match="joint_lines='yes' is invalid: it must be true or false"):
        Backends.build({"lanes": {"name": "hough", "joint_lines": "yes"}}, 224)
    with pytest.raises(ConfigError, match=r"joint_lines=True \(the default\) needs paint_ratio > 0: .* set joint_lines=false too"):
        Backends.build({"lanes": {"name": "hough", "joint_lines": True, "paint_ratio": 0}}, 224)


# ------------------------------------------------------------------ the TuSimple dev frames
def _scores(frame: LL.LabelledFrame, lanes_per_frame: list[list[np.ndarray]], size: tuple[int, int]) -> list[dict]:
    y = mdp.agent_row(224, DEFAULT_AGENT_HEIGHT)
    return [LL.score_frame(lanes, frame, w=224, y=y, size=size) for lanes in lanes_per_frame]


@pytest.mark.shared
def test_the_default_hough_puts_both_ego_lines_within_6px_on_the_dev_frames(shared_data: Path, tmp_path: Path):
    spec = {"name": "hough"}  # joint_lines on: the default
    for frame in LL.load_labels(shared_data / "lanes_tusimple_dev"):
        bgr = cv2.imread(str(frame.image))
        size = (bgr.shape[1], bgr.shape[0])
        lanes = Backends.build({"lanes": spec}, 224).lanes
        lanes.prepare({"source_size": list(size), "crop": None})
        clip = labelled_clip(frame.image, tmp_path / f"{frame.image.stem}.mp4")
        played = [fp.lanes for fp in perceive_frames(clip, {"lanes": spec, "depth": "ground-plane"}, 224)]
        for what, scores in (("still", _scores(frame, [lanes.track(lanes.find(bgr))], size)), ("clip", _scores(frame, played, size))):
            for s in scores:
                assert s["left_found"] and s["right_found"], (frame.name, what)
                assert max(s["left_err"], s["right_err"]) <= 6.0, (frame.name, what, s["left_err"], s["right_err"])
            assert np.mean([s["accuracy"] for s in scores]) >= 0.45, (frame.name, what)
