"""Re-projection of one frame's perception to a camera moved across the road, as pure functions.

The camera model is the pinhole dashcam over a flat road of :mod:`videodrive.envs.camera` (X right, Z forward; a
point projects to u = cx + f·X/Z, v = v0 + f·(h − Y)/Z). Translate the camera d metres to the right without turning
it: every point keeps its depth Z and its row v, and its lateral coordinate becomes X − d, so it moves in the image
by

    Δu = −f·d/Z  source pixels,  Δx = −f·d/Z · w/W  pixels of the w×w working frame,

near points much, far points little, the horizon (Z = ∞) not at all. Every function here applies that one formula
with the depth it has for what it moves:

* the maps (:func:`warp_maps`) and, for showing the view, the colour frame (:func:`warp_image`): each pixel by the
  depth its own inverse depth encodes (:func:`code_depth`; the cache stores z_near/Z as uint8,
  :func:`~videodrive.envs.camera.normalised_inverse_depth`), forward, the nearer pixel winning where two land on one,
  and the pixels nothing lands on marked unknown (:data:`UNKNOWN_INV_DEPTH`, :data:`UNKNOWN_SEG`);
* lane x positions and lane polylines (:func:`shift_xs`, :func:`shift_lanes`): by the road's depth at their row,
  Z = f·h/(v − v0) (:func:`row_depth`), which makes Δx = −d·(v − v0)/h · w/W, linear in the row, so a polyline moved
  point by point is the line moved (its x at any row, interpolated or extrapolated, moves by that row's Δx);
* boxes (:func:`shift_boxes`): by the road's depth at their bottom edge (an object stands on the road there, as the
  ground-plane depth backend places it).

Coordinates: the w×w working frame of :mod:`videodrive.envs.mdp`; row y of it is source row v = y·H/w. d in metres,
+ to the right. See ``docs/design.md#the-agents-view-on-recorded-clips``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from videodrive.envs.camera import Camera

#: The largest code of a uint8 map: inverse depth 255 is z_near/Z = 1.
CODE_MAX = 255
#: What :func:`warp_maps` writes where no source pixel lands (a place the moved camera sees that the recorded one
#: did not): inverse depth 0 (what the sky reads as) and segmentation 255 (an instance id only a frame with 255
#: objects would use). The boolean ``known`` map it returns beside them tells them apart exactly.
UNKNOWN_INV_DEPTH = 0
UNKNOWN_SEG = 255


def image_shift(camera: Camera, w: int, z: np.ndarray | float, d: float) -> np.ndarray:
    """Δx (w×w px) of points at depth ``z`` (m) in the view of ``camera`` moved ``d`` m to the right: −f·d/Z·w/W;
    0 where Z is infinite (the horizon and the sky do not move)."""
    z = np.asarray(z, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = -camera.focal_px * d / z * (w / camera.width)
    return np.where(np.isfinite(z) & (z > 0), shift, 0.0)


def row_depth(camera: Camera, w: int, y: np.ndarray | float) -> np.ndarray:
    """Depth Z (m) of the road at row ``y`` of the w×w frame: source row v = y·H/w, Z = f·h/(v − v0); infinite at
    and above the horizon (:meth:`~videodrive.envs.camera.Camera.ground_depth`)."""
    return camera.ground_depth(np.asarray(y, dtype=np.float64) * camera.height / w)


def bottom_row_depth(camera: Camera, w: int) -> float:
    """z_near of a map normalised at the frame's bottom row: the road's depth at row w − 1 (what the synthetic
    ground truth and the ground-plane depth backend normalise by unless told otherwise)."""
    return float(row_depth(camera, w, w - 1))


def code_depth(code: np.ndarray, z_near: float) -> np.ndarray:
    """Depth Z (m) a uint8 inverse-depth code stands for: the code is round(255·z_near/Z), so Z = 255·z_near/code;
    code 0 (the sky, or farther than 510·z_near) is infinite. Codes of 255 are at z_near or nearer (clipped)."""
    code = np.asarray(code, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return np.where(code > 0, CODE_MAX * z_near / np.where(code > 0, code, 1.0), np.inf)


def code_shifts(camera: Camera, w: int, z_near: float, d: float) -> np.ndarray:
    """Δx (w×w px, float) of each of the 256 inverse-depth codes for the camera moved ``d`` m: by the depth the code
    encodes (:func:`code_depth`, :func:`image_shift`); code 0 does not move."""
    return image_shift(camera, w, code_depth(np.arange(CODE_MAX + 1), z_near), d)


def map_shifts(inv_depth: np.ndarray, camera: Camera, w: int, z_near: float, d: float) -> np.ndarray:
    """Δx (w×w px, float) of every pixel of a w×w inverse-depth map for the camera moved ``d`` m: each by the depth
    its own code encodes (looked up in :func:`code_shifts`)."""
    return code_shifts(camera, w, z_near, d)[np.asarray(inv_depth, dtype=np.uint8)]


def landing_slots(shifts: np.ndarray) -> np.ndarray:
    """Where each pixel of an (h, w) frame lands when it moves by its x shift, as flat indices into the frame:
    pixel (y, x) lands on (y, ⌊x + shift + ½⌋) (rows do not move: a lateral move keeps every row); one landing
    outside the frame gets the slot h·w, one past the end."""
    h, w = shifts.shape
    tx = np.floor(shifts + 0.5).astype(np.int32)  # x + shift rounded half up, for whole x
    tx += np.arange(w, dtype=np.int32)
    target = np.arange(0, h * w, w, dtype=np.int32)[:, None] + tx
    target[(tx < 0) | (tx >= w)] = h * w
    return target


def nearest_landing(keys: np.ndarray, target: np.ndarray, size: int) -> np.ndarray:
    """Per slot of a frame of ``size`` pixels the largest of the ``keys`` (≥ 1, one per pixel) that land on it by
    ``target`` (:func:`landing_slots`), 0 where none lands: a key that orders by inverse depth first makes the nearer
    pixel win."""
    best = np.zeros(size + 1, keys.dtype)
    np.maximum.at(best, target.ravel(), keys.ravel())
    return best[:-1]


def warp_maps(maps: np.ndarray, shifts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward-warp (2, h, w) uint8 maps (channel 0 inverse depth, channel 1 segmentation) by per-pixel x shifts.

    Pixel (y, x) lands on (y, ⌊x + shift + ½⌋) (:func:`landing_slots`); one landing outside the frame is dropped.
    Where several land on one pixel the one with the larger inverse depth (the nearer) wins, and among equally near
    ones the larger segmentation value. Returns the warped maps and ``known`` (h, w) bool: where some pixel landed.
    The others are unknown: :data:`UNKNOWN_INV_DEPTH` in channel 0 and :data:`UNKNOWN_SEG` in channel 1. All
    shifts 0 gives the maps back.
    """
    _, h, w = maps.shape
    # One int per pixel that orders by inverse depth first, then segmentation; 0 stays "nothing landed".
    key = maps[0].astype(np.int32) << 8
    key |= maps[1]
    key += 1
    best = nearest_landing(key, landing_slots(shifts), h * w)
    known = best > 0
    best -= 1
    out = np.empty((2, h * w), np.uint8)
    out[0] = np.where(known, best >> 8, UNKNOWN_INV_DEPTH)
    out[1] = np.where(known, best & 0xFF, UNKNOWN_SEG)
    return out.reshape(2, h, w), known.reshape(h, w)


def warp_image(image: np.ndarray, inv_depth: np.ndarray, shifts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Forward-warp an (h, w, 3) uint8 colour frame by per-pixel x shifts, as :func:`warp_maps` warps the maps: each
    pixel lands where its shift takes it, the nearer (larger ``inv_depth``, the frame's (h, w) inverse-depth map)
    winning. Returns the warped frame (black where nothing landed) and ``known`` (h, w) bool."""
    h, w, _ = image.shape
    rgb = image.astype(np.int64)
    key = (inv_depth.astype(np.int64) << 24) | (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    best = nearest_landing(key + 1, landing_slots(shifts), h * w)
    known = best > 0
    best = np.where(known, best - 1, 0)
    out = np.stack([(best >> 16) & 0xFF, (best >> 8) & 0xFF, best & 0xFF], axis=-1).astype(np.uint8)
    return out.reshape(h, w, 3), known.reshape(h, w)


def shift_xs(xs: np.ndarray | Sequence[float], camera: Camera, w: int, y: float, d: float) -> np.ndarray:
    """Lane x positions at row ``y`` seen from the camera moved ``d`` m: each moved by the road's Δx at that row."""
    return np.asarray(xs, dtype=np.float64) + image_shift(camera, w, row_depth(camera, w, y), d)


def shift_lanes(lanes: Sequence[np.ndarray], camera: Camera, w: int, d: float) -> list[np.ndarray]:
    """Lane polylines (each K×2 (x, y), near to far) seen from the camera moved ``d`` m: every point moved by the
    road's Δx at its row (rows kept), as float64 arrays."""
    out = []
    for lane in lanes:
        pts = np.array(lane, dtype=np.float64).reshape(-1, 2)
        pts[:, 0] += image_shift(camera, w, row_depth(camera, w, pts[:, 1]), d)
        out.append(pts)
    return out


def shift_boxes(boxes: np.ndarray, camera: Camera, w: int, d: float) -> np.ndarray:
    """Boxes N×4 (x1, y1, x2, y2) seen from the camera moved ``d`` m: each moved sideways by the road's Δx at its
    bottom edge y2 (where it stands on the road; a box whose bottom is at or above the horizon does not move)."""
    out = np.array(boxes, dtype=np.float64).reshape(-1, 4)
    dx = image_shift(camera, w, row_depth(camera, w, out[:, 3]), d)
    out[:, 0] += dx
    out[:, 2] += dx
    return out


__all__ = [
    "CODE_MAX", "UNKNOWN_INV_DEPTH", "UNKNOWN_SEG", "bottom_row_depth", "code_depth", "code_shifts", "image_shift",
    "landing_slots", "map_shifts", "nearest_landing", "row_depth", "shift_boxes", "shift_lanes", "shift_xs", "warp_image",
    "warp_maps",
]
