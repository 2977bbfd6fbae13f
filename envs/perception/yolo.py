"""Objects: any YOLO-style ONNX detector (N×(5+C) rows) through onnxruntime.

Each output row is ``cx, cy, w, h, objectness, s_1 … s_C`` — the layout of the
shared YOLO-Fastest 1.1 files (``data/models/yolo-fastest-1.1/``), where the
class columns already hold objectness·p(class) and the box is normalised to
0..1 of the (plainly resized) input. A YOLOv5-style export whose class
columns are bare p(class) and whose boxes are in input pixels is read too
(``class_scores="conditional"``, ``coords="pixels"``; ``"auto"`` guesses the
coordinates). The backend keeps road users only (COCO person, bicycle, car,
motorcycle, bus, truck by default), applies the score threshold and per-class
NMS, and maps the boxes into the w×w frame.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from videodrive.envs.cache import ROAD_USER_CLASSES
from videodrive.envs.errors import ConfigError, ModelError
from videodrive.envs.perception.base import Detections, ObjectBackend, register
from videodrive.envs.perception.onnx_model import OnnxModel


@register
class YoloDetector(ObjectBackend):
    """A YOLO-style ONNX detector, filtered to road users.

    Options: ``model`` (path, required); ``score`` (threshold on
    objectness·p(class), 0.4); ``nms_iou`` (per-class NMS IoU, 0.45);
    ``classes`` (COCO ids kept; default the road users); ``max_boxes`` (most
    boxes kept per frame, 32); ``coords`` ("normalised", "pixels" or "auto");
    ``class_scores`` ("joint": columns are objectness·p(class), as in
    YOLO-Fastest; "conditional": multiply by objectness); ``size`` (input
    size for a model with a dynamic input, 320).
    """

    name = "yolo"
    version = 1
    summary = "YOLO-style ONNX detector (onnxruntime), road users only"
    defaults: dict[str, Any] = {
        "model": None,
        "score": 0.4,
        "nms_iou": 0.45,
        "classes": sorted(ROAD_USER_CLASSES),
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
        size = int(o["size"])
        self.model = OnnxModel(o["model"], what="detector", runtime="onnxruntime", default_size=(size, size))
        self.classes = np.asarray(o["classes"], np.int64)
        self.model.check_outputs(self._check)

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
        if len(self.classes) and int(self.classes.max()) >= n_classes:
            raise ModelError(
                f"detector {self.model.path} scores {n_classes} classes, but the kept class ids go up to "
                f"{int(self.classes.max())} (COCO road users); give the ids of its own classes as option 'classes'"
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
        keep = score >= float(o["score"])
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
            xywh.tolist(), score.tolist(), cls.astype(np.int32).tolist(), float(o["score"]), float(o["nms_iou"])
        )
        idx = np.asarray(idx, np.int64).reshape(-1)
        idx = idx[np.argsort(-score[idx], kind="stable")][: int(o["max_boxes"])]
        good = (boxes[idx, 2] > boxes[idx, 0]) & (boxes[idx, 3] > boxes[idx, 1])
        idx = idx[good]
        return Detections(boxes[idx], cls[idx].astype(np.int16), score[idx].astype(np.float32))
