"""Concrete joints: a dark line that carries a lane, told from a tar seam by the paint beside it.

On a concrete road a lane boundary is often a slab joint — a thin, dark,
straight line — with the lane's paint (Botts' dots, short dashes) set a few
centimetres to one side of it. The paint test (:mod:`~videodrive.envs.perception.paint`)
rejects the joint on purpose, since a tar seam is dark too; what the Hough
keeps near the joint is then the lighter slab texture beside it, and the fit
takes those bands for the lines (TuSimple dev frame ``0001.png``). A tar seam
is long and dark as well, and mostly straight; what only a joint that carries
a lane has is *paint running beside it, parallel to it*. So, on the contrast
image ``v`` of the search region (rows ``0..h``):

1. :func:`dark_segments`: Canny on the *dark* ridge (the row mean minus the
   pixel), and Hough on its edges next to :func:`groove_pixels` only; long
   pieces, kept where the dark excess beats the bright one (the reverse of
   the paint test) and where the line is darker than the road on both sides
   of it (:func:`groove_depth`: a groove, not the dark rim beside a painted
   stripe);
2. :func:`joint_lines`: collinear pieces merged into lines ``x = a + b·y``,
   and :func:`near_lines` of them the near parts of lines of the road (steep,
   reaching the lower half of the region: not a far rail or kerb);
   :func:`vanishing_row` is where the strongest left- and right-leaning lines
   cross (lines beside each other on the road meet there);
3. :func:`paint_beside`: the lines through that vanishing point within
   ``±SPAN``·w (at the bottom row) of a joint, each scored by the rows on which
   it runs over paint (a bright excess of at least ``PAINT_LEVEL`` grey levels:
   dots and dashes are short bright blobs on one line). A joint is a lane line
   only when the best such line runs over paint on at least ``MIN_PAINT`` of
   the rows and on ``PROMINENCE`` times as many as a typical line beside it
   (paint on one line, not bright clutter all around); that line — the paint's, not the joint's — is the lane line, the
   joint giving it its length and direction;
4. :func:`with_joints`: a segment along each such line is added, and the
   bright segments beside it (between the paint's own half-width and
   ``CLEAR``·w at the bottom row: the slab texture, which the fit would
   otherwise take as a line's edge) are dropped; so are those inside the ego
   lane when both its lines are joints (more than ``CLEAR``·w inside each: a
   stain or a patch in the middle of the lane is not a line).

The hough backend runs this with ``joint_lines=True`` (off by default).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from videodrive.envs.perception.paint import paint_segments

#: The width of the row mean the dark ridge is taken against (the hough backend's bright ridge's), a share of the width.
RIDGE = 0.04
#: The shortest joint piece the Hough keeps, as a share of the frame height.
MIN_LENGTH = 0.1
#: A joint is darker than the road on *both* sides of it (at ``SIDE``·w away) by at least ``DEPTH`` grey levels: the
#: dark rim beside a painted line (the row mean lifted by the paint) is not darker than the road on its other side.
SIDE, DEPTH = 0.008, 12.0
#: The least angle (degrees) of a joint from the horizontal, and how far down the region (share of its rows) its
#: near end must reach: a joint that carries a lane line is the near part of a line of the road, not a far rail.
MIN_ANGLE, MIN_REACH = 20.0, 0.5
#: How far (share of the width, at the bottom row) beside a joint its paint is looked for.
SPAN = 0.06
#: The least bright excess (grey levels over the row mean) of paint.
PAINT_LEVEL = 40
#: The least share of a joint's rows (from the top of the region to its near end) that run over paint, and how many
#: times the rows of a typical line beside it (the median over the offsets, plus one) the paint line must have.
MIN_PAINT, PROMINENCE = 0.08, 5.0
#: Bright segments within this share of the width (bottom row) beside a joint's lane line are dropped.
CLEAR = 0.15
#: Collinear pieces: ends within this share of the width of the line, directions within this many degrees.
_MERGE_DX, _MERGE_DEG = 0.012, 3.0
#: The Hough keeps the edges within one pixel of a groove pixel.
_K3 = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class JointLine:
    """A joint (or its lane line) in the search region: ``x = a + b·y``, over rows ``y_far``..``y_near``, of pieces' ``length``."""

    a: float
    b: float
    y_far: float
    y_near: float
    length: float

    def x(self, y: np.ndarray | float) -> np.ndarray:
        return self.a + self.b * np.asarray(y, np.float64)


def ridge_mean(v: np.ndarray, width: int) -> np.ndarray:
    """The row mean of ``v`` over ``RIDGE``·``width`` px: what the hough backend's bright ridge and the dark one subtract."""
    return cv2.blur(v, (int(RIDGE * width) | 1, 1))


def dark_segments(
    v: np.ndarray, bright: np.ndarray, dark: np.ndarray, *, width: int, height: int, canny: tuple[float, float],
    mean: np.ndarray | None = None,
) -> np.ndarray:
    """Long straight thin dark lines of the contrast image ``v`` (N×4 in its rows), where dark beats bright (``paint`` maps).

    ``mean`` is :func:`ridge_mean` of ``v`` when the caller has it (the hough backend's bright ridge), else made here.
    """
    side = max(2, int(round(SIDE * width)))
    edges = cv2.Canny(cv2.subtract(ridge_mean(v, width) if mean is None else mean, v), canny[0], canny[1])
    # The Hough sees only the edges next to groove pixels: its cost is in the edges it visits (desert: ≈ 6,700 a
    # frame), and a piece that is no groove along its length fails groove_depth below anyway.
    edges = cv2.bitwise_and(edges, cv2.dilate(groove_pixels(v, side), _K3))
    segs = cv2.HoughLinesP(edges, 2, np.pi / 180, 30, minLineLength=int(MIN_LENGTH * height), maxLineGap=max(2, int(0.01 * height)))
    if segs is None:
        return np.zeros((0, 4), np.float32)
    segs = segs.reshape(-1, 4).astype(np.float32)
    segs = segs[segs[:, 1] != segs[:, 3]]  # a horizontal piece is no lane joint
    segs = segs[paint_segments(segs, dark, bright)]
    return segs[groove_depth(v, segs, side) >= DEPTH]


def groove_pixels(v: np.ndarray, side: int) -> np.ndarray:
    """255 where a pixel of ``v`` lies in a groove, 0 elsewhere: the road ``side`` px to either side of it is at least
    ``DEPTH`` grey levels brighter than the darkest of it and its two neighbours (what :func:`groove_depth` reads
    along a segment, here per pixel)."""
    w = v.shape[1]
    centre = cv2.erode(v, np.ones((1, 3), np.uint8))
    pad = cv2.copyMakeBorder(v, 0, 0, side, side, cv2.BORDER_REPLICATE)
    return cv2.compare(cv2.subtract(cv2.min(pad[:, :w], pad[:, 2 * side:]), centre), DEPTH - 0.5, cv2.CMP_GT)


def groove_depth(v: np.ndarray, segments: np.ndarray, side: int) -> np.ndarray:
    """How much darker (grey levels) each segment is than the road ``side`` px to either side of it, the lesser side, along it."""
    if len(segments) == 0:
        return np.zeros(0)
    f = np.linspace(0.0, 1.0, 9)
    xs = segments[:, None, 0] + f * (segments[:, None, 2] - segments[:, None, 0])
    ys = np.clip(np.round(segments[:, None, 1] + f * (segments[:, None, 3] - segments[:, None, 1])).astype(np.int64), 0, v.shape[0] - 1)
    # v at x − side, x − 1, x, x + 1, x + side, read in one gather (each offset rounded on its own, as x + dx).
    dx = np.array([-side, -1, 0, 1, side], np.float64)[:, None, None]
    at = v[ys, np.clip(np.round(xs + dx).astype(np.int64), 0, v.shape[1] - 1)]
    centre = at[1:4].min(0).astype(np.float64)
    return np.median(np.minimum(at[0], at[4]) - centre, axis=1)


def joint_lines(segments: np.ndarray, width: int) -> list[JointLine]:
    """Collinear segments merged into lines, longest first (a length-weighted fit of x on y through their ends)."""
    seg = np.asarray(segments, np.float64).reshape(-1, 4)
    seg = seg[seg[:, 1] != seg[:, 3]]
    length = np.hypot(seg[:, 2] - seg[:, 0], seg[:, 3] - seg[:, 1])
    slope = (seg[:, 2] - seg[:, 0]) / (seg[:, 3] - seg[:, 1])
    used = np.zeros(len(seg), bool)
    lines = []
    for i in np.argsort(-length):
        if used[i]:
            continue
        a = seg[i, 0] - slope[i] * seg[i, 1]
        off = np.abs(seg[:, [0, 2]] - (a + slope[i] * seg[:, [1, 3]])).max(1)
        same = ~used & (off <= _MERGE_DX * width) & (np.abs(np.degrees(np.arctan(slope) - np.arctan(slope[i]))) <= _MERGE_DEG)
        used |= same
        ys, xs = seg[same][:, [1, 3]].ravel(), seg[same][:, [0, 2]].ravel()
        b, a = np.polyfit(ys, xs, 1, w=np.sqrt(np.repeat(length[same], 2)))
        lines.append(JointLine(float(a), float(b), float(ys.min()), float(ys.max()), float(length[same].sum())))
    return lines


def near_lines(lines: list[JointLine], height: int) -> list[JointLine]:
    """The lines steep enough (``MIN_ANGLE``) whose near end reaches the lower part (``MIN_REACH``) of a region ``height`` rows high."""
    steep = 1.0 / np.tan(np.radians(MIN_ANGLE))
    return [ln for ln in lines if abs(ln.b) <= steep and ln.y_near >= MIN_REACH * height]


def vanishing_row(lines: list[JointLine], height: int) -> float | None:
    """The row where the longest left-leaning and the longest right-leaning line cross (None without such a pair, or
    when it is not 0.35–1.8 region heights above the bottom row: the plausible horizon, as the lane fit takes it)."""
    left = [ln for ln in lines if ln.b < 0]
    right = [ln for ln in lines if ln.b > 0]
    if not left or not right:
        return None
    lo, ro = left[0], right[0]  # longest first
    y = (ro.a - lo.a) / (lo.b - ro.b)
    return float(y) if 0.35 * height <= height - y <= 1.8 * height else None


def paint_beside(
    excess: np.ndarray, line: JointLine, vanish: float | None, *, width: int, check: bool = True
) -> tuple[JointLine, float, float] | None:
    """The lane line of a joint: the line through ``vanish`` beside it that runs over paint on the most rows.

    ``excess`` is the bright excess image (int16, the pixel minus its row mean).
    Returns (that line, its paint's half-width at the bottom row, the share of
    rows on paint), or None when the best line runs over paint on fewer than
    ``MIN_PAINT`` of the rows or not on ``PROMINENCE`` times a typical line's
    (with ``check`` off: only when no row is on paint — the joint is known to carry it).
    """
    h = excess.shape[0]
    ys = np.arange(0, min(h, int(np.ceil(line.y_near)) + 1))
    if len(ys) < 2:
        return None
    scale = (ys - vanish) / (h - vanish) if vanish is not None else np.ones(len(ys))
    span = int(SPAN * width)
    ds = np.arange(-span, span + 1)
    x = np.round(line.x(ys)[None, :] + ds[:, None] * scale[None, :]).astype(np.int64)
    inside = (x >= 1) & (x < width - 1)
    xc = np.clip(x, 1, width - 2)
    rows = np.broadcast_to(ys, x.shape)
    near = np.maximum(np.maximum(excess[rows, xc - 1], excess[rows, xc]), excess[rows, xc + 1])
    hits = ((near >= PAINT_LEVEL) & inside).sum(1)
    best = int(np.argmax(hits))
    share = float(hits[best]) / len(ys)
    if hits[best] == 0 or (check and (share < MIN_PAINT or hits[best] < PROMINENCE * (np.median(hits) + 1.0))):
        return None
    strong = hits >= 0.5 * hits[best]
    lo = hi = best
    while lo > 0 and strong[lo - 1]:
        lo -= 1
    while hi < len(ds) - 1 and strong[hi + 1]:
        hi += 1
    d = 0.5 * (ds[lo] + ds[hi])
    # x + d·(y − vy)/(h − vy) is again a line in y: a − k·vy + (b + k)·y with k = d/(h − vy).
    k = d / (h - vanish) if vanish is not None else 0.0
    a = line.a - k * vanish if vanish is not None else line.a + d
    lane = JointLine(a, line.b + k, line.y_far, line.y_near, line.length)
    return lane, 0.5 * (ds[hi] - ds[lo]), share


def with_joints(
    segments: np.ndarray, v: np.ndarray, bright: np.ndarray, dark: np.ndarray, *, width: int, height: int,
    window: int, canny: tuple[float, float], mean: np.ndarray | None = None,
) -> np.ndarray:
    """The paint ``segments`` (N×4, rows of ``v``) with the joints that carry paint: their lane lines added, the texture beside them dropped.

    ``bright``/``dark`` are :func:`~videodrive.envs.perception.paint.contrast_maps`
    of ``v``, ``window`` the width of its row mean; ``height`` is the frame's (the
    region ``v`` is a band of it); ``mean`` is :func:`ridge_mean` of ``v`` where the caller has it.
    """
    h = v.shape[0]
    segs = dark_segments(v, bright, dark, width=width, height=height, canny=canny, mean=mean)
    if len(segs) == 0:  # no dark line: nothing to add or drop (most frames of a tar road)
        return segments
    lines = near_lines(joint_lines(segs, width), h)
    if not lines:
        return segments
    excess = v.astype(np.int16) - cv2.blur(v, (window | 1, 1)).astype(np.int16)
    # Which joints carry paint, with the paint at one offset all along; then the vanishing point of those, and
    # their lane lines through it (the offset of a line beside another grows towards the bottom row).
    carrying = [ln for ln in lines if paint_beside(excess, ln, None, width=width) is not None]
    vanish = vanishing_row(carrying, h)
    seg = np.asarray(segments, np.float32).reshape(-1, 4)
    mx, my = (seg[:, 0] + seg[:, 2]) / 2, (seg[:, 1] + seg[:, 3]) / 2
    scale = (my - vanish) / (h - vanish) if vanish is not None else np.ones(len(my))
    scale = np.maximum(scale, 1e-3)
    keep = np.ones(len(seg), bool)
    lanes = []
    for line in carrying:
        found = paint_beside(excess, line, vanish, width=width, check=False)
        if found is None:
            continue
        lane, half, _ = found
        lanes.append(lane)
        if vanish is None:  # without the vanishing point the band beside a line cannot narrow with distance: keep all
            continue
        beside = np.abs(mx - lane.x(my)) / scale
        rows = (my >= lane.y_far) & (my <= lane.y_near)
        keep &= ~(rows & (beside > half + 0.01 * width) & (beside <= CLEAR * width))
    if not lanes:
        return segments
    left = [ln for ln in lanes if ln.x(h) < width / 2]
    right = [ln for ln in lanes if ln.x(h) >= width / 2]
    if left and right and vanish is not None:  # the ego lane between two joints: nothing inside it is a line
        lo, ro = max(left, key=lambda ln: ln.x(h)), min(right, key=lambda ln: ln.x(h))
        keep &= ~(((mx - lo.x(my)) / scale > CLEAR * width) & ((ro.x(my) - mx) / scale > CLEAR * width))
    added = np.array([[ln.x(ln.y_near), ln.y_near, ln.x(ln.y_far), ln.y_far] for ln in lanes], np.float32)
    return np.concatenate([seg[keep], added])
