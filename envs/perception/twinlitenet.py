"""Lanes from TwinLiteNet: its lane-line mask turned into polylines by the shared segment fit.

TwinLiteNet (chequanghuy/TwinLiteNet, trained on BDD100K) takes the frame
plainly resized to 320×320 (RGB/255) and outputs two 1×2×320×320 logit maps,
``drivable_area`` and ``lanes``; the lane mask is the argmax of the latter. The
mask's pixels form stripes along the painted lines: HoughLinesP on the mask
gives their segments, and :class:`~videodrive.envs.perception.lane_fit.LaneFitter`
separates the lines, fits each (following bends) and orders the points near
to far — the same polyline format as the Hough backend. The mask is
computed in the model's 320×320 frame, so the fit runs there and is scaled
to w×w.

The model runs in OpenCV's ``cv2.dnn`` by default: ≈ 80 ms a frame on one
core here, against ≈ 200–330 ms in onnxruntime (``runtime`` option).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from videodrive.envs.errors import ModelError
from videodrive.envs.perception.base import register
from videodrive.envs.perception.lane_fit import SegmentLanes
from videodrive.envs.perception.onnx_model import OnnxModel


@register
class TwinLiteNetLanes(SegmentLanes):
    """TwinLiteNet lane-line segmentation → lane polylines.

    Options: ``model`` (path, required); ``runtime`` ("opencv" or
    "onnxruntime"); ``output`` (name of the lane output, "lanes"); ``hold``
    (frames a side without a lane keeps its last one, 0); ``grid_fill``/``grid_symmetric``
    (the lane grid, :mod:`~videodrive.envs.perception.lane_grid`, both on); and the fit's
    ``top``, ``bottom``, ``max_lanes``, ``points``, ... (see
    :class:`~videodrive.envs.perception.lane_fit.FitParams`).
    """

    name = "twinlitenet"
    version = 5
    summary = "TwinLiteNet ONNX lane-line mask → polylines"
    defaults: dict[str, Any] = {
        **SegmentLanes.defaults,
        "model": None,
        "runtime": "opencv",
        "output": "lanes",
    }
    model_options = ("model",)

    def __init__(self, w: int, **options: Any):
        super().__init__(w, **options)
        o = self.options
        self.model = OnnxModel(o["model"], what="lane", runtime=o["runtime"], default_size=(320, 320))
        self.model.check_outputs(self._check)

    def _check(self, outputs: list[np.ndarray]) -> None:
        """The lane output must be 1×2×H×W logits (background, lane)."""
        name = self.options["output"]
        if name not in self.model.output_names:
            raise ModelError(
                f"lane model {self.model.path} has outputs {self.model.output_names}, none called {name!r}; "
                "give the name of its lane-mask output as option 'output'"
            )
        out = outputs[self.model.output_names.index(name)]
        if out.ndim != 4 or out.shape[0] != 1 or out.shape[1] != 2:
            raise ModelError(
                f"lane model {self.model.path} output {name!r} has shape {list(out.shape)}; expected 1×2×H×W "
                "lane logits as TwinLiteNet gives"
            )

    def mask(self, frame: np.ndarray) -> np.ndarray:
        """The lane-line mask of a BGR frame, uint8 0/255 at the model's input size."""
        logits = self.model.run(self.model.blob(frame), [self.options["output"]])[0][0]
        return np.where(logits[1] > logits[0], 255, 0).astype(np.uint8)

    def segments(self, frame: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
        """Hough segments of the lane mask (N×4, in the model's input frame) and that frame's size."""
        m = self.mask(frame)
        h, w_in = m.shape
        segs = cv2.HoughLinesP(m, 1, np.pi / 180, 12, minLineLength=max(4, int(0.03 * h)), maxLineGap=max(2, int(0.03 * h)))
        segs = np.zeros((0, 4), np.float32) if segs is None else segs.reshape(-1, 4).astype(np.float32)
        return segs, (w_in, h)
