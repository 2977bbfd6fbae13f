"""Bonnet and borders: find the parts of the frame that never change, and crop them before resizing to w×w.

A dashcam often sees its own car's bonnet at the bottom of the frame, and
some recordings carry black or grey bars at the sides. Both stay where they
are while the road moves past, so their *edges* are in the same place in
every frame: the bonnet's top edge is a wide horizontal edge, a bar's inner
edge a tall vertical one. :func:`static_box` takes frames sampled over the
video (its keyframes, decoded alone, when it has enough: :func:`sample_frames`), keeps, per pixel, the gradient that is there in nearly all of them
(a low percentile over time: a moving edge — a car, a shadow, a raindrop
that the wiper clears — drops out), and crops

* at the side: the innermost column within ``_SIDE`` of each edge where a
  persistent vertical edge runs over most of the height (a bar's edge);
* at the bottom: above the highest row in the lower ``_BOTTOM`` of the
  frame where a persistent horizontal edge spans most of the width left
  between the bars (the bonnet's edge, which may curve by a few rows).

A static edge is taken for a bonnet or a bar only where the scene just
inside it moves (:func:`moving_share`: the road ahead of a bonnet, the
scenery beside a bar): in a still, or a car waiting at a light for the whole
clip, *every* edge is static, and the road's own markings would pass for a
bonnet. A side whose inside band does not move is not cropped.

The top is never cropped: a static sky or horizon looks the same. The crop
is resolved once per video (:func:`resolve_crop`: ``"auto"``, ``"none"``
or an explicit box), recorded in the cache metadata, and applied to every
frame (:func:`apply_crop`) before any backend sees it.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from videodrive.envs.errors import ConfigError

#: The crop choices: "auto" (found from the video), "none", or an explicit "x0,y0,x1,y1" box in source pixels.
CROP_MODES: tuple[str, ...] = ("auto", "none")
#: Version of the "auto" search, part of the cache key of every cache made with ``crop="auto"``: bump it when a
#: change may find another box (2: frames sampled from the keyframes with PyAV; 3: a static scene is not cropped).
AUTO_VERSION = 3
#: Frames sampled for "auto": the keyframes when there are at least ``_MIN_KEYFRAMES`` (at most
#: ``_MOST_KEYFRAMES``), else ``_SAMPLES`` frames spread over at most the first ``_SPAN`` frames.
_MIN_KEYFRAMES = 8
_MOST_KEYFRAMES = 200
_SAMPLES = 32
_SPAN = 900
#: Width of the analysis image (px).
_WIDTH = 320
#: A gradient (grey levels over 2 px) that counts as an edge, and the percentile over time that must keep it.
_EDGE = 10.0
_PERCENTILE = 20
#: Bars are searched within this share of the width from each side; the bonnet's edge within this share of the height from the bottom.
_SIDE = 0.2
_BOTTOM = 0.3
#: The least share of the rows (a bar's edge) or of the columns between the bars (the bonnet's edge) an edge must cover.
_COVER_SIDE = 0.5
_COVER_BOTTOM = 0.45
#: Rows left off above the bonnet's edge (a share of the height: the edge curves).
_MARGIN = 0.01
#: A pixel moves when its grey level spans more than ``_MOVING_LEVEL`` between the 10th and 90th percentile over
#: the samples; the band inside a crop edge (``_INSIDE_BOTTOM`` of the height above the bonnet, ``_INSIDE_SIDE`` of
#: the width inside a bar) must have ``_MIN_MOVING`` of its pixels moving. Measured on the shared clips: the bands
#: inside the crops of cattle_day.mp4 and udacity_test_video.mp4 move at 0.80 to 1.0, a repeated still at 0.0.
_MOVING_LEVEL = 6.0
_MIN_MOVING = 0.25
_INSIDE_BOTTOM = 0.15
_INSIDE_SIDE = 0.1


def parse_crop(spec: Any) -> str | tuple[int, int, int, int]:
    """``"auto"``, ``"none"`` or an (x0, y0, x1, y1) box from a crop option (string "x0,y0,x1,y1" or a list); ConfigError otherwise."""
    if isinstance(spec, str) and spec in CROP_MODES:
        return spec
    values: Sequence[Any] | None = None
    if isinstance(spec, str) and re.fullmatch(r"\s*\d+\s*(,\s*\d+\s*){3}", spec):
        values = spec.split(",")
    elif isinstance(spec, (list, tuple)) and len(spec) == 4 and all(isinstance(v, int) and not isinstance(v, bool) for v in spec):
        values = spec
    if values is not None:
        x0, y0, x1, y1 = (int(v) for v in values)
        if 0 <= x0 < x1 and 0 <= y0 < y1:
            return x0, y0, x1, y1
    raise ConfigError(
        f"crop {spec!r} is not valid: use 'auto' (find a bonnet and side bars), 'none', "
        "or 'x0,y0,x1,y1' (source pixels, x0 < x1, y0 < y1)"
    )


def static_box(frames: Sequence[np.ndarray]) -> tuple[int, int, int, int] | None:
    """The (x0, y0, x1, y1) box (in the frames' pixels) without the static bonnet and side bars; None if there are none."""
    if len(frames) < 4:
        return None
    H, W = frames[0].shape[:2]
    h = max(8, int(round(H * _WIDTH / W)))
    grey = np.stack([cv2.cvtColor(cv2.resize(f, (_WIDTH, h), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2GRAY) for f in frames]).astype(np.float32)
    gx = np.percentile(np.abs(grey[:, :, 2:] - grey[:, :, :-2]), _PERCENTILE, axis=0)
    gy = np.percentile(np.abs(grey[:, 2:] - grey[:, :-2]), _PERCENTILE, axis=0)
    cols = (cv2.dilate(gx, np.ones((1, 3), np.uint8)) > _EDGE).mean(0)  # column c + 1 of the image
    side = int(_SIDE * _WIDTH)
    left = [c + 2 for c in range(side) if cols[c] >= _COVER_SIDE]
    right = [c + 1 for c in range(len(cols) - side, len(cols)) if cols[c] >= _COVER_SIDE]
    moving = (np.percentile(grey, 90, axis=0) - np.percentile(grey, 10, axis=0)) > _MOVING_LEVEL
    inside = int(_INSIDE_SIDE * _WIDTH)
    x0 = max(left) if left and moving_share(moving[:, max(left) : max(left) + inside]) >= _MIN_MOVING else 0
    x1 = min(right) if right and moving_share(moving[:, max(0, min(right) - inside) : min(right)]) >= _MIN_MOVING else _WIDTH
    rows = (cv2.dilate(gy[:, x0:x1], np.ones((5, 1), np.uint8)) > _EDGE).mean(1)  # row r + 1 of the image
    bottom = [r + 1 for r in range(int((1.0 - _BOTTOM) * h), len(rows)) if rows[r] >= _COVER_BOTTOM]
    y1 = max(0, min(bottom) - int(np.ceil(_MARGIN * h))) if bottom else h
    if y1 < h and moving_share(moving[max(0, y1 - int(_INSIDE_BOTTOM * h)) : y1, x0:x1]) < _MIN_MOVING:
        y1 = h  # the road ahead of this "bonnet" does not move: a static scene, not a bonnet
    if (x0, x1, y1) == (0, _WIDTH, h):
        return None
    sx, sy = W / _WIDTH, H / h
    return int(np.ceil(x0 * sx)), 0, int(np.floor(x1 * sx)), int(np.floor(y1 * sy))


def moving_share(moving: np.ndarray) -> float:
    """Share of True in a boolean map of moving pixels (0 for an empty one)."""
    return float(moving.mean()) if moving.size else 0.0


def keyframes(video: str | os.PathLike[str], size: Sequence[int], most: int = _MOST_KEYFRAMES) -> list[np.ndarray]:
    """The video's keyframes (BGR, at most ``most``), decoded alone with PyAV — a few ms each, spread over the whole clip.

    Empty when PyAV cannot read the video or gives frames of another ``size`` (W, H) than OpenCV (a rotated phone clip).
    """
    try:
        import av

        out: list[np.ndarray] = []
        with av.open(str(video)) as container:
            stream = container.streams.video[0]
            stream.codec_context.skip_frame = "NONKEY"
            for frame in container.decode(stream):
                out.append(frame.to_ndarray(format="bgr24"))
                if len(out) >= most:
                    break
    except Exception:  # any PyAV failure: the caller samples with OpenCV instead
        return []
    return out if out and (out[0].shape[1], out[0].shape[0]) == tuple(size) else []


def sample_frames(video: str | os.PathLike[str], announced: int, size: Sequence[int] | None = None) -> list[np.ndarray]:
    """Frames spread over the video: its keyframes when it has at least ``_MIN_KEYFRAMES`` (cheap), else about
    ``_SAMPLES`` frames of its first ``_SPAN`` (every frame decoded, the others grabbed, not converted)."""
    from videodrive.envs.video_io import open_video

    if size is not None:
        keys = keyframes(video, size)
        if len(keys) >= _MIN_KEYFRAMES:
            return keys

    span = min(announced, _SPAN) if announced > 0 else _SPAN
    step = max(1, span // _SAMPLES)
    cap = open_video(video)
    out: list[np.ndarray] = []
    try:
        for i in range(span):
            if not cap.grab():
                break
            if i % step == 0:
                ok, frame = cap.retrieve()
                if ok:
                    out.append(frame)
    finally:
        cap.release()
    return out


def resolve_crop(spec: Any, video: str | os.PathLike[str], info: dict[str, Any]) -> list[int] | None:
    """The crop box [x0, y0, x1, y1] (source pixels) of ``video`` under a crop option, None for the whole frame.

    An explicit box must lie inside the frame (ConfigError otherwise).
    """
    mode = parse_crop(spec)
    W, H = info["source_size"]
    if mode == "none":
        return None
    if mode == "auto":
        box = static_box(sample_frames(video, int(info.get("container_frames") or 0), info["source_size"]))
        return list(box) if box is not None else None
    if mode[2] > W or mode[3] > H:
        raise ConfigError(f"crop {list(mode)} reaches outside the {W}×{H} frame of {video}; give a box inside it, or 'auto' / 'none'")
    return list(mode)


def apply_crop(frame: np.ndarray, box: Sequence[int] | None) -> np.ndarray:
    """The frame inside ``box`` (x0, y0, x1, y1), or the frame itself for None."""
    if box is None:
        return frame
    x0, y0, x1, y1 = box
    return frame[y0:y1, x0:x1]


def cropped_info(spec: Any, video: str | os.PathLike[str], info: dict[str, Any]) -> dict[str, Any]:
    """``info`` (:func:`~videodrive.envs.video_io.video_info`) with the resolved ``crop`` box and the cropped ``source_size``."""
    box = resolve_crop(spec, video, info)
    size = list(info["source_size"]) if box is None else [box[2] - box[0], box[3] - box[1]]
    return {**info, "crop": box, "source_size": size, "uncropped_size": list(info["source_size"])}
