"""Scoring perception: lanes against ground truth, boxes at IoU 0.5, and checks without ground truth.

All functions take the cache's per-frame values in the w×w working frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from videodrive.envs import mdp

#: Lane positions farther apart than this (px at w = 224, scaled with w) at the agent row do not match.
LANE_GATE_224 = 12.0


def sides_at_row(lanes: Sequence[np.ndarray], y: float, w: int) -> tuple[list[float], list[float]]:
    """x of the lanes at row ``y``, split into those left of the centre and the rest (each sorted outwards)."""
    xs = [mdp.lane_x_at_row(lane, y) for lane in lanes]
    left = sorted((x for x in xs if x < w / 2), reverse=True)
    right = sorted(x for x in xs if x >= w / 2)
    return left, right


def ego_pair(lanes: Sequence[np.ndarray], y: float, w: int) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The ego lane's two lines: the lanes nearest the centre on each side at row ``y`` (None when absent)."""
    best: list[tuple[float, np.ndarray] | None] = [None, None]
    for lane in lanes:
        x = mdp.lane_x_at_row(lane, y)
        side = 0 if x < w / 2 else 1
        d = abs(x - w / 2)
        if best[side] is None or d < best[side][0]:  # type: ignore[index]
            best[side] = (d, lane)
    return tuple(b[1] if b is not None else None for b in best)  # type: ignore[return-value]


def has_both_sides(lanes: Sequence[np.ndarray], y: float, w: int) -> bool:
    """Whether a frame has a lane on each side of the centre at row ``y`` (both ego lines found)."""
    left, right = sides_at_row(lanes, y, w)
    return bool(left) and bool(right)


@dataclass
class LaneScore:
    """Per-frame lane errors against ground truth, for the ego lane's two lines.

    ``position`` the |x error| (px) at the agent row of each ground-truth ego
    line that was matched; ``missed`` how many were not; ``angle`` |θ_lane
    error| (degrees) of the frame's ego lane (mean angle of its two lines,
    ours clipped to the rows the ground truth covers); ``theta_env`` |θ_lane
    error| of the frame as the env sees it (mean over all lanes each side
    reports; ours against the ground truth's); ``theta_band`` the same with
    every lane of both sides cut to one band of rows, the rows all of our
    lanes and the ground truth's cover (see :func:`band_theta_error`).
    """

    position: list[float]
    missed: int
    angle: float | None
    theta_env: float
    theta_band: float


def _clip_rows(lane: np.ndarray, lo: float, hi: float, k: int = 8) -> np.ndarray | None:
    """The lane resampled at k rows between ``hi`` (near) and ``lo`` (far), within the rows it covers."""
    ys = lane[:, 1]
    a, b = max(lo, float(ys.min())), min(hi, float(ys.max()))
    if b - a < 2.0:
        return None
    yy = np.linspace(b, a, k)
    return np.stack([[mdp.lane_x_at_row(lane, y) for y in yy], yy], 1)


def score_lanes(found: Sequence[np.ndarray], truth: Sequence[np.ndarray], y: float, w: int) -> LaneScore:
    """Compare a frame's lanes with its ground truth (see :class:`LaneScore`)."""
    gate = LANE_GATE_224 * w / 224
    gt_pair = ego_pair(truth, y, w)
    position: list[float] = []
    missed = 0
    matched: list[tuple[np.ndarray, np.ndarray]] = []
    xs_found = [(mdp.lane_x_at_row(lane, y), lane) for lane in found]
    for gt in gt_pair:
        if gt is None:
            continue
        x_gt = mdp.lane_x_at_row(gt, y)
        near = min(xs_found, key=lambda xl: abs(xl[0] - x_gt), default=None)
        if near is None or abs(near[0] - x_gt) > gate:
            missed += 1
            continue
        position.append(abs(near[0] - x_gt))
        matched.append((near[1], gt))
    angle = None
    if len(matched) == 2:
        ours, theirs = [], []
        for lane, gt in matched:
            clipped = _clip_rows(lane, float(gt[:, 1].min()), float(gt[:, 1].max()))
            if clipped is None:
                break
            ours.append(mdp.lane_angle(clipped))
            theirs.append(mdp.lane_angle(_clip_rows(gt, float(clipped[:, 1].min()), float(clipped[:, 1].max()))))
        else:
            angle = abs(float(np.mean(ours)) - float(np.mean(theirs)))
    theta_env = abs(mdp.frame_lane_angle(list(found)) - mdp.frame_lane_angle(list(truth)))
    return LaneScore(position, missed, angle, theta_env, band_theta_error(found, truth, theta_env))


def band_theta_error(found: Sequence[np.ndarray], truth: Sequence[np.ndarray], theta_env: float) -> float:
    """|θ_lane error| of a frame with every lane, ours and the truth's, cut to the rows all of them cover.

    A lane's angle is that of its near-to-far chord, so on a curve it depends
    on how far up the lane runs: the generator draws its lines to 60 m,
    a detector stops where it stops seeing them. Over one band of rows that
    difference drops out and what is left is the error of the lanes found
    (their positions, and which of the road's lines they are). A frame
    without lanes, or whose lanes share fewer than 4 rows, keeps its plain
    ``theta_env``.
    """
    if not found or not truth:
        return theta_env
    lanes = [*found, *truth]
    lo = max(float(lane[:, 1].min()) for lane in lanes)
    hi = min(float(lane[:, 1].max()) for lane in lanes)
    if hi - lo < 4.0:
        return theta_env
    ours = [_clip_rows(lane, lo, hi) for lane in found]
    theirs = [_clip_rows(lane, lo, hi) for lane in truth]
    return abs(mdp.frame_lane_angle(ours) - mdp.frame_lane_angle(theirs))


def iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU matrix of boxes a (N×4) and b (M×4), (x1, y1, x2, y2)."""
    a, b = np.asarray(a, np.float64).reshape(-1, 4), np.asarray(b, np.float64).reshape(-1, 4)
    ix = np.clip(np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0]), 0, None)
    iy = np.clip(np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1]), 0, None)
    inter = ix * iy
    area = lambda x: (x[:, 2] - x[:, 0]) * (x[:, 3] - x[:, 1])  # noqa: E731
    union = area(a)[:, None] + area(b)[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def match_boxes(found: np.ndarray, truth: np.ndarray, threshold: float = 0.5) -> tuple[int, int, int]:
    """(true positives, detections, ground-truth boxes), greedy one-to-one matching at IoU ≥ ``threshold``.

    Classes are not compared: every box is a road user (the detector's car and
    truck on a rendered vehicle are both right).
    """
    found, truth = np.asarray(found).reshape(-1, 4), np.asarray(truth).reshape(-1, 4)
    if len(found) == 0 or len(truth) == 0:
        return 0, len(found), len(truth)
    m = iou(found, truth)
    tp = 0
    while m.size and m.max() >= threshold:
        i, j = np.unravel_index(int(m.argmax()), m.shape)
        tp += 1
        m[i, :] = -1
        m[:, j] = -1
    return tp, len(found), len(truth)


def scenery_shift(prev_gray: np.ndarray, gray: np.ndarray, band: tuple[float, float] = (0.25, 0.5)) -> float:
    """Horizontal shift (px of the given frames) of the distant scenery from one frame to the next.

    A model-free reference for the way the road bends: turning right moves the
    scenery left (negative), turning left moves it right. Phase correlation of
    the horizon band.
    """
    import cv2

    h = gray.shape[0]
    r0, r1 = int(band[0] * h), int(band[1] * h)
    a = np.float32(prev_gray[r0:r1])
    b = np.float32(gray[r0:r1])
    win = cv2.createHanningWindow((a.shape[1], a.shape[0]), cv2.CV_32F)
    (dx, _dy), _ = cv2.phaseCorrelate(a, b, win)
    return float(dx)
