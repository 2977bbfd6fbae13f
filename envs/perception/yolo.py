"""Objects: any YOLO-style ONNX detector (N×(5+C) rows) through onnxruntime.

Each output row is ``cx, cy, w, h, objectness, s_1 … s_C`` — the layout of the
shared YOLO-Fastest 1.1 files (``data/models/yolo-fastest-1.1/``), where the
class columns already hold objectness·p(class) and the box is normalised to
0..1 of the (plainly resized) input. A YOLOv5-style export whose class
columns are bare p(class) and whose boxes are in input pixels is read too
(``class_scores="conditional"``, ``coords="pixels"``; ``"auto"`` guesses the
coordinates). The backend keeps the obstacle classes (COCO road users and
animals by default, :data:`~videodrive.envs.perception.coco.OBSTACLE_CLASSES`;
``classes="all"`` keeps every class), applies the score threshold and per-class
NMS, and maps the boxes into the w×w frame; in frame order it associates the
detections over time (:class:`~videodrive.envs.perception.object_track.ObjectTracker`,
ByteTrack), so that an obstacle missed for a few frames stays.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from videodrive.envs.perception import object_track
from videodrive.envs.perception.coco import OBSTACLE_CLASSES
from videodrive.envs.errors import ConfigError, ModelError
from videodrive.envs.perception.base import Detections, ObjectBackend, register
from videodrive.envs.perception.onnx_model import OnnxModel


@register
class YoloDetector(ObjectBackend):
    """A YOLO-style ONNX detector, filtered to the obstacle classes and tracked over time.

    Options: ``model`` (path, required); ``score`` (threshold on
    objectness·p(class), 0.3); ``nms_iou`` (per-class NMS IoU, 0.45);
    ``classes`` (COCO ids kept, or ``"all"``; default road users, train and animals); ``track``
    (associate detections over time with ByteTrack, on) with ``track_hold`` (frames a
    lost obstacle is still reported), ``track_low`` (the least score that continues a
    track) and ``track_match`` (ByteTrack's matching threshold); ``max_boxes`` (most
    boxes kept per frame, 32); ``coords`` ("normalised", "pixels" or "auto");
    ``class_scores`` ("joint": columns are objectness·p(class), as in
    YOLO-Fastest; "conditional": multiply by objectness); ``size`` (input
    size for a model with a dynamic input, 320).
    """

    name = "yolo"
    version = 3  # 3: ByteTrack on relative confidences (object_track.tracker_confidence)
    summary = "YOLO-style ONNX detector (onnxruntime), road users, train and animals, tracked over time (ByteTrack)"
    defaults: dict[str, Any] = {
        "model": None,
        "score": 0.3,
        "nms_iou": 0.45,
        "classes": sorted(OBSTACLE_CLASSES),
        "track": True,
        **{f"track_{k}": v for k, v in object_track.DEFAULTS.items()},
        "max_boxes": 32,
        "coords": "auto",
        "class_scores": "joint",
        "size": 320,
    }
    model_options = ("model",)

    def __init__(self, w: int, **options: Any):
        super().__init__(w, **options)
        o = self.options
        if not 0.0 < float(o["score"]) < 1.0 or not 0.0 < float(o["nms_iou"]) <= 1.0:
            raise ConfigError(f"yolo score={o['score']} and nms_iou={o['nms_iou']} must lie in (0, 1)")
        if o["coords"] not in ("auto", "normalised", "pixels") or o["class_scores"] not in ("joint", "conditional"):
            raise ConfigError("yolo coords must be auto|normalised|pixels and class_scores joint|conditional")
        classes = o["classes"]
        if not (classes == "all" or (isinstance(classes, list) and all(isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in classes))):
            raise ConfigError(f"yolo classes={classes!r} must be 'all' or a list of class ids (COCO: 0 person … 79 toothbrush)")
        if not isinstance(o["track"], bool):
            raise ConfigError(f"yolo track={o['track']!r} must be true or false")
        size = int(o["size"])
        self.model = OnnxModel(o["model"], what="detector", runtime="onnxruntime", default_size=(size, size))
        self.classes = None if classes == "all" else np.asarray(classes, np.int64)
        self.model.check_outputs(self._check)
        #: Boxes are decoded down to the tracker's low score when tracking (it decides which low ones continue a track).
        self.threshold = min(float(o["score"]), float(o["track_low"])) if o["track"] else float(o["score"])
        self._tracker: object_track.ObjectTracker | None = None  # made on the first track() call: only the main process tracks

    def _check(self, outputs: list[np.ndarray]) -> None:
        """The first output must be N×(5+C) (or 1×N×(5+C)) with every kept class id < C."""
        out = outputs[0]
        shape = tuple(out.shape)
        rows = out.reshape(-1, shape[-1]) if out.ndim in (2, 3) and (out.ndim == 2 or shape[0] == 1) else None
        if rows is None or shape[-1] < 6:
            raise ModelError(
                f"detector {self.model.path} outputs {self.model.output_names[0]!r} of shape {list(shape)}; a "
                "YOLO-style detector must output N×(5+C) rows (cx, cy, w, h, objectness, C class scores), "
                "as the shared YOLO-Fastest files do"
            )
        n_classes = shape[-1] - 5
        if self.classes is None:
            self.classes = np.arange(n_classes, dtype=np.int64)
        if len(self.classes) and int(self.classes.max()) >= n_classes:
            raise ModelError(
                f"detector {self.model.path} scores {n_classes} classes, but the kept class ids go up to "
                f"{int(self.classes.max())} (COCO road users, train and animals); give the ids of its own classes as option 'classes'"
            )
        self.n_classes = n_classes

    def detect(self, frame: np.ndarray) -> Detections:
        """Road users in a BGR source frame, boxes in the w×w frame, highest score first."""
        rows = self.model.run(self.model.blob(frame))[0]
        return self.decode(rows.reshape(-1, rows.shape[-1]))

    def decode(self, rows: np.ndarray) -> Detections:
        """Threshold, class filter, per-class NMS and mapping to w×w of raw N×(5+C) output rows."""
        o, w = self.options, self.w
        scores = rows[:, 5:][:, self.classes]
        if o["class_scores"] == "conditional":
            scores = scores * rows[:, 4:5]
        best = scores.argmax(1)
        score = scores[np.arange(len(rows)), best]
        keep = score >= self.threshold
        if not keep.any():
            return Detections.empty()
        rows, score, cls = rows[keep], score[keep], self.classes[best[keep]]
        cx, cy, bw, bh = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
        ih, iw = self.model.input_size
        pixels = o["coords"] == "pixels" or (o["coords"] == "auto" and float(np.abs(rows[:, :4]).max()) > 2.0)
        sx, sy = (w / iw, w / ih) if pixels else (w, w)
        boxes = np.stack([(cx - bw / 2) * sx, (cy - bh / 2) * sy, (cx + bw / 2) * sx, (cy + bh / 2) * sy], 1)
        boxes = np.clip(boxes, 0, w).astype(np.float32)
        xywh = np.stack([boxes[:, 0], boxes[:, 1], boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]], 1)
        idx = cv2.dnn.NMSBoxesBatched(
            xywh.tolist(), score.tolist(), cls.astype(np.int32).tolist(), self.threshold, float(o["nms_iou"])
        )
        idx = np.asarray(idx, np.int64).reshape(-1)
        idx = idx[np.argsort(-score[idx], kind="stable")][: int(o["max_boxes"])]
        good = (boxes[idx, 2] > boxes[idx, 0]) & (boxes[idx, 3] > boxes[idx, 1])
        idx = idx[good]
        return Detections(boxes[idx], cls[idx].astype(np.int16), score[idx].astype(np.float32))

    def track(self, detections: Detections) -> Detections:
        """Frame order: the detections associated over time (ByteTrack), or as found with ``track`` off."""
        o = self.options
        if not o["track"]:
            return detections
        if self._tracker is None:
            self._tracker = object_track.ObjectTracker(
                self.w, float(o["score"]), hold=o["track_hold"], low=o["track_low"], match=o["track_match"]
            )
        return self._tracker(detections)
