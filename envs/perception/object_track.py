"""Obstacles over time: detections associated from frame to frame by ByteTrack (the ``supervision`` library).

A small detector on a hard frame (rain on the windscreen, dusk) finds the
truck ahead in most frames but not in all, and often only at a low score.
:class:`ObjectTracker` runs ByteTrack (``supervision.ByteTrack``: Kalman
motion model, IoU association, high-score boxes first and low-score ones
only to continue a track) on each frame's detections in frame order, and
reports

* every detection at or above the ``score`` threshold, as the detector gave it;
* a detection below it (down to ``low``) only when ByteTrack joins it to a
  track that was started by confident detections;
* for up to ``hold`` frames, the box ByteTrack predicts for a track whose
  object was not detected (score: its last one), so that an obstacle
  missed for a few frames stays in the cache.

ByteTrack's own constants assume a detector whose sure boxes score near 1:
it multiplies the IoU by the score when it matches a box to a track, and a
new track is confirmed only by a match of IoU·score ≥ 0.3. YOLO-Fastest's
scores (objectness·p(class)) lie between 0.1 and 0.5 on hard footage, so
with its raw scores a track started below 0.3 could never be confirmed and
the truck of ``rainy.mp4`` was lost again and again. ByteTrack therefore
sees each score relative to the threshold, min(1, score / ``score``): every
box at or above the threshold counts as sure, the lower ones keep their
order (:func:`tracker_confidence`).

Boxes, classes and scores are those of :class:`~videodrive.envs.perception.base.Detections`.
"""

from __future__ import annotations

import warnings

import numpy as np

from videodrive.envs.perception.base import Detections

#: The tracker's settings (the yolo backend's ``track_*`` options): frames a lost track is still reported,
#: the lowest detection score used to continue a track, and ByteTrack's IoU matching threshold.
DEFAULTS: dict[str, float | int] = {"hold": 10, "low": 0.1, "match": 0.8}

#: ByteTrack's activation threshold on the relative confidence: a box starts a track when its score reaches ``score``.
_SURE = 1.0 - 1e-6


def tracker_confidence(scores: np.ndarray, score: float) -> np.ndarray:
    """The confidence ByteTrack is given for detector ``scores``: min(1, s / ``score``) (see the module text)."""
    return np.minimum(1.0, np.asarray(scores, np.float32) / np.float32(score)).astype(np.float32)


def _byte_track(hold: int, match: float):
    """A supervision ByteTrack on relative confidences that keeps lost tracks ``hold`` frames (at any frame rate)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ByteTrack is deprecated in supervision 0.28+ in favour of the `trackers` package
        import supervision as sv

        return sv.ByteTrack(
            track_activation_threshold=_SURE, lost_track_buffer=int(hold), minimum_matching_threshold=float(match),
            frame_rate=30.0, minimum_consecutive_frames=1,
        )


class ObjectTracker:
    """Sequential object filter of one video (see the module text); call it on each frame's detections in order."""

    def __init__(
        self, w: int, score: float, *, hold: int = DEFAULTS["hold"], low: float = DEFAULTS["low"], match: float = DEFAULTS["match"]
    ):
        self.w, self.score, self.hold, self.low = w, float(score), int(hold), float(low)
        self._bt = _byte_track(hold, match)
        self._labels: dict[int, tuple[int, float]] = {}

    def __call__(self, det: Detections) -> Detections:
        import supervision as sv

        keep = det.scores >= self.low
        boxes, classes, scores = det.boxes[keep], det.classes[keep], det.scores[keep]
        tracked = self._bt.update_with_detections(
            sv.Detections(
                xyxy=boxes.astype(np.float32).reshape(-1, 4), confidence=tracker_confidence(scores, self.score),
                class_id=classes.astype(int), data={"index": np.arange(len(boxes))},
            )
        )
        index = np.asarray(tracked.data.get("index", []), np.int64).reshape(-1)
        for t, i in zip(tracked.tracker_id, index):
            self._labels[int(t)] = (int(classes[i]), float(scores[i]))
        sure = scores >= self.score
        low = index[~sure[index]]
        out_b, out_c, out_s = [boxes[sure], boxes[low]], [classes[sure], classes[low]], [scores[sure], scores[low]]
        held = [t for t in self._bt.lost_tracks if t.external_track_id in self._labels and self._bt.frame_id - t.frame_id <= self.hold]
        if held:
            out_b.append(np.array([t.tlbr for t in held], np.float32).reshape(-1, 4))
            out_c.append(np.array([self._labels[t.external_track_id][0] for t in held], np.int16))
            out_s.append(np.array([self._labels[t.external_track_id][1] for t in held], np.float32))
        b = np.clip(np.concatenate(out_b).reshape(-1, 4), 0, self.w)
        ok = (b[:, 2] > b[:, 0]) & (b[:, 3] > b[:, 1])
        return Detections(b[ok], np.concatenate(out_c).astype(np.int16)[ok], np.concatenate(out_s).astype(np.float32)[ok])
