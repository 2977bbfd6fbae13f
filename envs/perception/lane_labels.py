"""Lane positions against labelled frames: TuSimple-format ``labels.json`` files and their scores.

A TuSimple label file holds one JSON object per line and frame: ``lanes``
(per line, its x at each row of ``h_samples``, −2 where the line is absent),
``h_samples`` (the rows, source pixels) and ``raw_file`` (the image's path in
TuSimple); the shared data folder adds ``local_image``, the image beside the
file. :func:`load_labels` reads such a file, :func:`label_lanes` turns a frame's
labels into polylines of the w×w working frame (near to far, like the cache's),
and :func:`score_frame` scores the lanes perception found on that frame:

* the ego lane's two lines (:func:`~videodrive.envs.perception.metrics.ego_pair`
  at the agent row, ours and the labels') — whether each was found, and the
  |x error| in px of w at the agent row (what l_lane and r_lane are made of);
* TuSimple's point accuracy (:func:`tusimple_accuracy`, the benchmark's own
  formula: a point is right within 20 px of 1280, over every row of every
  labelled line, absent rows included);
* θ_lane of ours against θ_lane of the labels, in one θ mode.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.envs import mdp
from videodrive.envs.errors import ConfigError
from videodrive.envs.perception import metrics

#: The name of a TuSimple label file beside its images.
LABELS_FILE = "labels.json"
#: TuSimple's point threshold (px at 1280 wide, divided by the cosine of the line's angle) and its absent value.
PIXEL_THRESHOLD = 20.0
ABSENT = -2


@dataclass(frozen=True)
class LabelledFrame:
    """One labelled still: its image file, the label rows (source px) and each line's x there (−2: absent)."""

    image: Path
    h_samples: np.ndarray
    lanes: list[np.ndarray]

    @property
    def name(self) -> str:
        return self.image.name


def load_labels(folder: str | os.PathLike[str]) -> list[LabelledFrame]:
    """The labelled frames of ``folder/labels.json`` (ConfigError naming the line for a bad one)."""
    path = Path(folder) / LABELS_FILE
    frames = []
    for n, text in enumerate(path.read_text().splitlines(), 1):
        if not text.strip():
            continue
        try:
            row: dict[str, Any] = json.loads(text)
            image = Path(folder) / str(row.get("local_image") or row["raw_file"])
            h = np.asarray(row["h_samples"], np.float64)
            lanes = [np.asarray(xs, np.float64) for xs in row["lanes"]]
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(f"{path} line {n} is not a TuSimple label ({exc!r}); each line needs lanes, h_samples and raw_file") from None
        if any(len(xs) != len(h) for xs in lanes):
            raise ConfigError(f"{path} line {n}: every lane needs one x per row of h_samples ({len(h)})")
        if not image.is_file():
            raise ConfigError(f"{path} line {n}: image {image} does not exist; give local_image relative to the label file")
        frames.append(LabelledFrame(image, h, lanes))
    return frames


def label_folders(data: str | os.PathLike[str]) -> list[Path]:
    """The folders directly under ``data`` that hold a TuSimple ``labels.json``."""
    return sorted(p.parent for p in Path(data).glob(f"*/{LABELS_FILE}"))


def to_source(lanes: Sequence[np.ndarray], w: int, size: Sequence[int], crop: Sequence[int] | None = None) -> list[np.ndarray]:
    """Lane polylines from the w×w working frame back to source pixels of a ``size`` (W, H) frame, through its ``crop`` box."""
    x0, y0, x1, y1 = crop if crop is not None else (0, 0, size[0], size[1])
    scale, offset = np.array([(x1 - x0) / w, (y1 - y0) / w]), np.array([x0, y0], np.float64)
    return [np.asarray(lane, np.float64) * scale + offset for lane in lanes]


def label_lanes(frame: LabelledFrame, w: int, size: Sequence[int]) -> list[np.ndarray]:
    """The frame's labelled lines as w×w polylines (K×2, near to far) of a ``size`` (W, H) image; lines of < 2 points go."""
    scale = np.array([w / size[0], w / size[1]])
    out = []
    for xs in frame.lanes:
        on = xs >= 0
        if on.sum() >= 2:
            pts = np.stack([xs[on], frame.h_samples[on]], 1)
            out.append(pts[np.argsort(-pts[:, 1])] * scale)
    return out


def at_samples(lanes: Sequence[np.ndarray], h_samples: np.ndarray, size: Sequence[int]) -> list[np.ndarray]:
    """Each source-pixel polyline's x at the label rows, TuSimple style: −2 above its far end and outside the ``size`` (W, H) frame.

    Below its near end a line is continued down to the frame's last row, as
    the env's lane quantities continue it (:func:`~videodrive.envs.mdp.lane_x_at_row`).
    """
    out = []
    for lane in lanes:
        far = float(np.min(lane[:, 1]))
        xs = np.array([mdp.lane_x_at_row(lane, y) if far <= y <= size[1] - 1 else ABSENT for y in h_samples], np.float64)
        out.append(np.where((xs >= 0) & (xs < size[0]), xs, ABSENT))
    return out


def line_accuracy(pred: np.ndarray, gt: np.ndarray, threshold: float) -> float:
    """TuSimple's accuracy of one predicted line against one labelled line (absent rows agree when both are absent)."""
    p = np.where(pred >= 0, pred, -100.0)
    g = np.where(gt >= 0, gt, -100.0)
    return float(np.sum(np.abs(p - g) < threshold) / len(g))


def tusimple_accuracy(pred: Sequence[np.ndarray], gt: Sequence[np.ndarray], h_samples: np.ndarray, width: int = 1280) -> float:
    """TuSimple's point accuracy of a frame (its ``LaneEval.bench``), at ``PIXEL_THRESHOLD`` px of 1280, scaled to ``width``.

    Each labelled line takes its best-matching predicted line; the threshold
    is divided by the cosine of the labelled line's angle (a least-squares
    fit of x on y); with more than 4 labelled lines the worst is dropped; the
    sum is over at most 4 lines.
    """
    threshold = PIXEL_THRESHOLD * width / 1280
    accs = []
    for xs in gt:
        on = xs >= 0
        angle = math.atan(np.polyfit(h_samples[on], xs[on], 1)[0]) if on.sum() > 1 else 0.0
        t = threshold / math.cos(angle)
        accs.append(max((line_accuracy(p, xs, t) for p in pred), default=0.0))
    if not accs:
        return float("nan")
    total = sum(accs) - (min(accs) if len(accs) > 4 else 0.0)
    return total / max(min(4.0, len(accs)), 1.0)


def score_frame(
    found: Sequence[np.ndarray], frame: LabelledFrame, *, w: int, y: float, size: Sequence[int],
    crop: Sequence[int] | None = None, theta_mode: str = "ego",
) -> dict[str, Any]:
    """The scores of one frame's lanes (w×w, as perceived inside ``crop``) against its labels, at agent row ``y``.

    ``left_err``/``right_err`` are None where that ego line was not found (or is not labelled).
    """
    src = to_source(found, w, size, crop)
    ours = [lane * np.array([w / size[0], w / size[1]]) for lane in src]  # w×w of the whole frame, like the labels
    truth = label_lanes(frame, w, size)
    pair, gt_pair = metrics.ego_pair(ours, y, w), metrics.ego_pair(truth, y, w)
    errs = [
        abs(mdp.lane_x_at_row(a, y) - mdp.lane_x_at_row(b, y)) if a is not None and b is not None else None
        for a, b in zip(pair, gt_pair)
    ]
    return {
        "image": frame.name,
        "left_found": pair[0] is not None,
        "right_found": pair[1] is not None,
        "left_err": errs[0],
        "right_err": errs[1],
        "accuracy": tusimple_accuracy(at_samples(src, frame.h_samples, size), frame.lanes, frame.h_samples, int(size[0])),
        "theta": mdp.theta_lane(ours, y, w, theta_mode),
        "theta_label": mdp.theta_lane(truth, y, w, theta_mode),
    }
