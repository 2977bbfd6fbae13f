"""Drawing a synthetic dashcam frame and its exact ground truth.

:class:`Renderer` turns one instant of a :class:`~videodrive.envs.synth.world.World`
(the road in the camera frame and the vehicles on it) into

* the dashcam image, RGB uint8 at the source size (640×360), drawn with
  OpenCV: sky, scenery, asphalt with texture and wheel tracks, a concrete
  median on the left and a guard rail on the right, the painted lines (solid
  yellow left edge, dashed white separators, solid white right edge), and the
  vehicles as shaded boxes (cabin with a rear window, dark bottom band, tail
  lights, plate); at night the scene is lit by headlights that fall off with
  distance from the bottom centre, and tail lights glow;
* :class:`FrameTruth`, the exact perception of that image in the w×w working
  frame: boxes, classes, instance ids, lane polylines of every painted line,
  the normalised inverse depth and the instance segmentation.

Everything is projected with the pinhole :data:`~videodrive.envs.synth.scenarios.CAMERA`
over a flat road, so the ground-plane depth backend inverts the same geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from videodrive.envs.cache import FramePerception
from videodrive.envs.camera import normalised_inverse_depth
from videodrive.envs.synth.scenarios import (
    CAMERA,
    DASH_M,
    DASH_PERIOD_M,
    LANE_LINES,
    LANE_WIDTH_M,
    N_LANES,
    Scenario,
    lane_centre_offset,
)
from videodrive.envs.synth.world import RoadFrame, Vehicle

#: Ground-truth lanes stop at this distance (m), well before the horizon.
LANE_FAR_M = 60.0
#: Number of anchor rows of a ground-truth lane polyline (from the bottom row to LANE_FAR_M).
LANE_POINTS = 14
#: A painted line is reported only when at least this many anchor rows of it are visible.
LANE_MIN_POINTS = 3
#: Vehicles farther than this (m) are not reported as boxes.
BOX_MAX_M = 80.0
#: Vehicles farther than this (m) are not drawn.
DRAW_MAX_M = 130.0
#: Geometry closer than this to the camera (m along the road) is cut off (the near plane).
NEAR_M = 1.0
#: A box is reported when at least this fraction of it shows in the segmentation (occlusion).
MIN_VISIBLE = 0.08

_SHIFT = 4  # sub-pixel bits of the OpenCV drawing calls
_ONE = 1 << _SHIFT
_LEFT_EDGE = lane_centre_offset(-0.5)
_RIGHT_EDGE = lane_centre_offset(N_LANES - 0.5)
_MEDIAN_X = _LEFT_EDGE - 1.1  # concrete median barrier, left of the left shoulder
_RAIL_X = _RIGHT_EDGE + 2.6  # guard rail, right of the right shoulder


@dataclass
class FrameTruth:
    """Exact perception of one synthetic frame, in the w×w working frame.

    ``boxes`` N×4 (x1, y1, x2, y2) clipped to [0, w]; ``classes`` COCO ids (2
    car, 7 truck); ``scores`` all 1; ``ids`` the instance id of each box in
    ``seg``; ``distances`` the camera depth Z (m) of each box's nearest point;
    ``lanes`` one K×2 polyline (near to far) per visible painted line, in the
    order of ``lane_kinds``; ``inv_depth`` the normalised inverse depth (near =
    bright, sky 0); ``seg`` the instance map (0 = background).
    """

    boxes: np.ndarray
    classes: np.ndarray
    scores: np.ndarray
    ids: np.ndarray
    distances: np.ndarray
    lanes: list[np.ndarray]
    lane_kinds: list[str]
    inv_depth: np.ndarray
    seg: np.ndarray

    def perception(self) -> FramePerception:
        """The cache record of this frame."""
        return FramePerception(self.boxes, self.classes, self.scores, self.lanes, self.inv_depth, self.seg)


@dataclass
class _Part:
    """One convex piece of a vehicle seen by the camera: a face polygon (source px, fixed point) and its colour."""

    uv: np.ndarray
    colour: tuple[int, int, int]


def _shade(colour: tuple[int, int, int], k: float) -> tuple[int, int, int]:
    return tuple(int(min(255, max(0, c * k))) for c in colour)


def _fixed(uv: np.ndarray) -> np.ndarray:
    """Polygon points as OpenCV's fixed-point int32 (``_SHIFT`` fractional bits), clamped to a sane range."""
    return np.round(np.clip(uv, -20000.0, 20000.0) * _ONE).astype(np.int32)


class Renderer:
    """Draws the frames of one clip and computes their ground truth.

    Built once per clip: it precomputes the background (sky gradient, grass),
    a panorama of distant trees (scrolled with the heading), sensor-noise tiles,
    the night-time headlight map, the ground-plane depth rows at w×w, and the
    world-fixed texture of the asphalt. ``rng`` is used only here, at
    construction, so rendering itself is a pure function of the world state.
    """

    def __init__(self, scenario: Scenario, w: int, rng: np.random.Generator, road_length_m: float):
        self.scenario, self.w, self.cam = scenario, w, CAMERA
        self.width, self.height = CAMERA.width, CAMERA.height
        self.f, self.v0, self.cx, self.h = CAMERA.focal_px, CAMERA.v0, CAMERA.cx, CAMERA.mount_height_m
        self.sx, self.sy = w / self.width, w / self.height
        self.night = scenario.night
        self._palette()
        self._background(rng)
        self._noise = self._noise_tiles(rng)
        self._light = self._headlight_map() if self.night else None
        self._texture(rng, road_length_m)
        self._gt_setup()
        self._haze_setup()
        # Distances at which the road's long strips are sampled (dense near, sparse far).
        self._strip_d = np.geomspace(1.2, 250.0, 56)
        self._lane_d = 1.0 / np.linspace(1.0 / 3.0, 1.0 / (LANE_FAR_M + 8.0), 90)

    # ------------------------------------------------------------ set-up
    def _palette(self) -> None:
        night = self.night
        self.c_asphalt = (22, 22, 25) if night else (92, 93, 97)
        self.c_shoulder = (26, 25, 24) if night else (112, 110, 106)
        self.c_track = (19, 19, 22) if night else (85, 86, 90)
        self.c_patch = ((18, 18, 20), (27, 27, 30)) if night else ((82, 83, 87), (101, 101, 104))
        self.c_yellow = (200, 170, 60) if night else (214, 182, 62)
        self.c_white = (215, 215, 210) if night else (232, 232, 228)
        self.c_median = (62, 62, 60) if night else (142, 141, 136)
        self.c_median_top = (75, 75, 72) if night else (168, 167, 161)
        self.c_rail = (80, 82, 86) if night else (176, 180, 186)
        self.c_post = (50, 50, 52) if night else (120, 118, 112)
        self.c_shadow = (10, 10, 12) if night else (38, 38, 40)

    def _background(self, rng: np.random.Generator) -> None:
        """Sky gradient above the horizon, grass below; a wrap-around panorama of trees for the horizon."""
        H, W, v0 = self.height, self.width, int(round(self.v0))
        img = np.empty((H, W, 3), np.float32)
        t = np.linspace(0.0, 1.0, v0)[:, None]
        if self.night:
            top, low = np.array([40, 45, 85]), np.array([95, 95, 125])
            g_far, g_near = np.array([60, 70, 45]), np.array([55, 75, 40])
        else:
            top, low = np.array([105, 150, 205]), np.array([200, 214, 228])
            g_far, g_near = np.array([120, 135, 100]), np.array([78, 108, 52])
        img[:v0] = (top + (low - top) * t**1.5)[:, None, :]
        tg = np.linspace(0.0, 1.0, H - v0)[:, None]
        img[v0:] = (g_far + (g_near - g_far) * tg**0.7)[:, None, :]
        grass_noise = rng.normal(0.0, 6.0, (H - v0, W, 1)).astype(np.float32)
        img[v0:] += cv2.GaussianBlur(grass_noise, (0, 0), 1.2)[..., None]
        self._bg = np.clip(img, 0, 255).astype(np.uint8)
        # Trees: a strip around the horizon, periodic over a full turn of heading.
        period = int(round(2 * math.pi * self.f))
        heights = np.zeros(period)
        for scale, amp in ((400, 10.0), (90, 5.0), (18, 3.0)):
            knots = rng.uniform(0.0, amp, period // scale + 1)
            knots[-1] = knots[0]
            heights += np.interp(np.arange(period), np.linspace(0, period, len(knots)), knots)
        self._tree_h = int(heights.max()) + 3
        rows = np.arange(self._tree_h)[::-1][:, None]  # height above the horizon of each strip row
        mask = (rows < heights[None, :] + 2.0).astype(np.float32)
        tree = np.array([12, 16, 22]) if self.night else np.array([52, 74, 50])
        strip = self._bg[v0 - self._tree_h : v0].astype(np.float32)
        strip = np.tile(strip[:, :1], (1, period, 1))
        leaf = tree + rng.normal(0.0, 7.0, (self._tree_h, period, 1))
        self._trees = np.clip(strip * (1 - mask[..., None]) + leaf * mask[..., None], 0, 255).astype(np.uint8)
        self._trees = np.concatenate([self._trees, self._trees[:, :W]], axis=1)  # wrap-around copy
        self._period = period

    def _noise_tiles(self, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
        """Four sensor-noise tiles as (positive, negative) uint8 parts, cycled frame by frame."""
        sigma = 4.0 if self.night else 3.0
        tiles = []
        for _ in range(4):
            n = rng.normal(0.0, sigma, (self.height, self.width, 1)).repeat(3, axis=2)
            tiles.append((np.clip(n, 0, 255).astype(np.uint8), np.clip(-n, 0, 255).astype(np.uint8)))
        return tiles

    def _headlight_map(self) -> np.ndarray:
        """Night lighting: a little ambient light plus headlights that fade with distance from the bottom centre."""
        H, W = self.height, self.width
        v, u = np.mgrid[0:H, 0:W].astype(np.float32)
        r2 = ((u - self.cx) / (0.55 * W)) ** 2 + ((H - v) / (0.27 * H)) ** 2
        light = 0.1 + 0.9 * np.exp(-r2)
        light[: int(self.v0)] = np.maximum(light[: int(self.v0)], 0.12)  # the sky keeps its own glow
        return np.round(np.repeat(light[..., None], 3, axis=2) * 255).astype(np.uint8)

    def _texture(self, rng: np.random.Generator, road_length_m: float) -> None:
        """World-fixed asphalt patches (repairs, stains): position, size and shade, every few metres."""
        n = int(road_length_m / 4.0) + 1
        r = rng.random((n, 6))  # one row per patch, so a longer road extends a shorter one
        self._patch_s = np.arange(n) * 4.0 - 150.0 + 4.0 * r[:, 0]
        self._patch_x = _LEFT_EDGE - 0.5 + (_RIGHT_EDGE - _LEFT_EDGE + 2.0) * r[:, 1]
        self._patch_len = 0.8 + 3.7 * r[:, 2]
        self._patch_wid = 0.4 + 2.4 * r[:, 3]
        self._patch_dark = r[:, 4] < 0.6
        self._patch_on = r[:, 5] < 0.55

    def _haze_setup(self) -> None:
        """Day haze: rows around the horizon and their blend weights towards the haze colour."""
        v0 = int(round(self.v0))
        r0, r1 = v0 - 6, v0 + 30
        a = (np.exp(-np.abs(np.arange(r0, r1) - v0 + 1.0) / 7.0) * 0.55).astype(np.float32)
        self._haze_rows = (r0, r1)
        self._haze_alpha = np.ascontiguousarray(np.repeat(a[:, None], self.width, axis=1))
        self._haze_keep = 1.0 - self._haze_alpha
        self._haze_img = np.empty((r1 - r0, self.width, 3), np.uint8)
        self._haze_img[:] = (196, 208, 220)

    def _gt_setup(self) -> None:
        """Ground-plane inverse depth of the w×w rows, and the anchor rows of the ground-truth lanes."""
        w = self.w
        rows = np.arange(w, dtype=np.float64) / self.sy  # w×w row y ↔ source row y·H/w
        self.z_near = float(self.cam.ground_depth(rows[-1]))
        self._depth_rows = normalised_inverse_depth(self.cam.ground_depth(rows), self.z_near)
        self._depth_base = np.ascontiguousarray(np.repeat(self._depth_rows[:, None], w, axis=1))
        y_far = (self.v0 + self.f * self.h / LANE_FAR_M) * self.sy
        self._anchor_y = np.linspace(w - 1.0, y_far, LANE_POINTS)  # near → far (y descending)
        self._anchor_v = self._anchor_y / self.sy

    # ---------------------------------------------------------- projection
    def project(self, x: np.ndarray, z: np.ndarray, y: np.ndarray | float = 0.0) -> np.ndarray:
        """Source-image (u, v) of camera points (X right, Z forward, ``y`` m above the road), as k×2."""
        z = np.maximum(z, 1e-3)
        return np.stack([self.cx + self.f * x / z, self.v0 + self.f * (self.h - np.asarray(y)) / z], axis=-1)

    @staticmethod
    def _centre(rf: RoadFrame, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The centre line at distances ``d``: camera X, Z and the cosine and sine of the road heading."""
        phi = np.interp(d, rf.d, rf.phi)
        return np.interp(d, rf.d, rf.xc), np.interp(d, rf.d, rf.zc), np.cos(phi), np.sin(phi)

    def _strip(self, base: tuple[np.ndarray, ...], x0: float, x1: float, y0: float = 0.0, y1: float = 0.0) -> np.ndarray:
        """Polygon of a band along the road between laterals x0 and x1 (heights y0, y1) over ``base`` (see _centre)."""
        xc, zc, c, s = base
        a = self.project(xc + x0 * c, zc - x0 * s, y0)
        b = self.project(xc + x1 * c, zc - x1 * s, y1)
        return np.concatenate([a, b[::-1]])

    # ------------------------------------------------------------- drawing
    def render(self, rf: RoadFrame, s_cam: float, vehicles: list[Vehicle], index: int) -> tuple[np.ndarray, FrameTruth]:
        """The image (RGB uint8, source size) and ground truth of one instant."""
        img = self._bg.copy()
        self._draw_trees(img, rf.heading)
        self._draw_road(img, rf, s_cam)
        if not self.night:
            self._haze(img)
        parts = self._vehicle_parts(rf, s_cam, vehicles)
        for _, _, _, pieces, _ in parts:
            for part in pieces:
                cv2.fillConvexPoly(img, part.uv, part.colour, cv2.LINE_AA, _SHIFT)
        if self.night:
            img = cv2.multiply(img, self._light, scale=1.0 / 255.0)
            for _, _, _, _, lights in parts:
                self._draw_tail_lights(img, lights)
        pos, neg = self._noise[index % len(self._noise)]
        img = cv2.subtract(cv2.add(img, pos), neg)
        return img, self._truth(rf, parts)

    def truth(self, rf: RoadFrame, s_cam: float, vehicles: list[Vehicle]) -> FrameTruth:
        """The ground truth of one instant without drawing its image: the :class:`FrameTruth` that
        :meth:`render` returns for the same arguments (it is computed from the projected geometry alone)."""
        return self._truth(rf, self._vehicle_parts(rf, s_cam, vehicles))

    def _draw_trees(self, img: np.ndarray, heading: float) -> None:
        """Paste the tree panorama at the horizon, scrolled by the camera heading."""
        off = int(round(heading * self.f)) % self._period
        v0 = int(round(self.v0))
        img[v0 - self._tree_h : v0] = self._trees[:, off : off + self.width]

    def _draw_road(self, img: np.ndarray, rf: RoadFrame, s_cam: float) -> None:
        """Asphalt, shoulders, texture, wheel tracks, median, guard rail and the painted lines."""
        d = self._strip_d
        base = self._centre(rf, d)
        aa = cv2.LINE_AA
        cv2.fillPoly(img, [_fixed(self._strip(base, _MEDIAN_X, _RAIL_X))], self.c_shoulder, aa, _SHIFT)
        cv2.fillPoly(img, [_fixed(self._strip(base, _LEFT_EDGE - 0.3, _RIGHT_EDGE + 0.3))], self.c_asphalt, aa, _SHIFT)
        self._draw_patches(img, rf, s_cam)
        near = tuple(a[d < 90.0] for a in base)
        tracks = [
            _fixed(self._strip(near, c + side - 0.22, c + side + 0.22))
            for c in (lane_centre_offset(i) for i in range(N_LANES))
            for side in (-0.85, 0.85)
        ]
        cv2.fillPoly(img, tracks, self.c_track, aa, _SHIFT)
        # Concrete median (vertical face towards the road, and its top) and the guard rail.
        cv2.fillPoly(img, [_fixed(self._strip(base, _MEDIAN_X, _MEDIAN_X, 0.0, 0.85))], self.c_median, aa, _SHIFT)
        cv2.fillPoly(img, [_fixed(self._strip(base, _MEDIAN_X, _MEDIAN_X - 0.25, 0.85, 0.85))], self.c_median_top, aa, _SHIFT)
        self._draw_rail(img, rf, s_cam, base)
        # Painted lines.
        for x, kind in LANE_LINES:
            if kind == "dashed":
                continue
            colour = self.c_yellow if kind == "edge-left" else self.c_white
            cv2.fillPoly(img, [_fixed(self._strip(base, x - 0.1, x + 0.1))], colour, aa, _SHIFT)
        self._draw_dashes(img, rf, s_cam)

    def _draw_patches(self, img: np.ndarray, rf: RoadFrame, s_cam: float) -> None:
        """The world-fixed asphalt patches between 2 m and 70 m ahead."""
        d = self._patch_s - s_cam
        sel = np.nonzero(self._patch_on & (d > -5.0) & (d < 70.0))[0]
        if len(sel) == 0:
            return
        d0 = np.maximum(d[sel], NEAR_M)
        d1 = np.maximum(d[sel] + self._patch_len[sel], NEAR_M + 0.1)
        x0 = self._patch_x[sel] - self._patch_wid[sel] / 2
        x1 = x0 + self._patch_wid[sel]
        corners_d = np.stack([d0, d0, d1, d1], axis=1)
        corners_x = np.stack([x0, x1, x1, x0], axis=1)
        cx_, cz_ = rf.to_camera(corners_d.ravel(), corners_x.ravel())
        quads = _fixed(self.project(cx_, cz_).reshape(-1, 4, 2))
        dark = self._patch_dark[sel]
        for flag, colour in ((True, self.c_patch[0]), (False, self.c_patch[1])):
            polys = list(quads[dark == flag])
            if polys:
                cv2.fillPoly(img, polys, colour, cv2.LINE_AA, _SHIFT)

    def _draw_rail(self, img: np.ndarray, rf: RoadFrame, s_cam: float, base: tuple[np.ndarray, ...]) -> None:
        """Guard rail on the right: a band 0.45–0.75 m high on posts every 4 m."""
        cv2.fillPoly(img, [_fixed(self._strip(base, _RAIL_X, _RAIL_X, 0.45, 0.75))], self.c_rail, cv2.LINE_AA, _SHIFT)
        first = math.ceil((s_cam + 2.0) / 4.0) * 4.0
        posts_d = np.arange(first, s_cam + 60.0, 4.0) - s_cam
        if len(posts_d) == 0:
            return
        xs, zs = rf.to_camera(np.repeat(posts_d, 2), np.tile([_RAIL_X, _RAIL_X + 0.12], len(posts_d)))
        base = self.project(xs, zs, 0.0).reshape(-1, 2, 2)
        top = self.project(xs, zs, 0.45).reshape(-1, 2, 2)
        quads = _fixed(np.concatenate([base, top[:, ::-1]], axis=1))
        cv2.fillPoly(img, list(quads), self.c_post, cv2.LINE_AA, _SHIFT)

    def _draw_dashes(self, img: np.ndarray, rf: RoadFrame, s_cam: float) -> None:
        """The dashes of the lane separators: world-fixed, so they stream towards the camera."""
        first = math.floor((s_cam - DASH_M) / DASH_PERIOD_M) * DASH_PERIOD_M
        starts = np.arange(first, s_cam + 160.0, DASH_PERIOD_M) - s_cam
        d0 = np.maximum(starts, NEAR_M)
        d1 = starts + DASH_M
        keep = d1 > d0 + 0.05
        d0, d1 = d0[keep], d1[keep]
        xs = [x for x, kind in LANE_LINES if kind == "dashed"]
        if len(d0) == 0 or not xs:
            return
        cd = np.tile(np.stack([d0, d0, d1, d1], axis=1).ravel(), len(xs))
        cx_ = np.concatenate([np.tile([x - 0.075, x + 0.075, x + 0.075, x - 0.075], len(d0)) for x in xs])
        px, pz = rf.to_camera(cd, cx_)
        quads = _fixed(self.project(px, pz).reshape(-1, 4, 2))
        cv2.fillPoly(img, list(quads), self.c_white, cv2.LINE_AA, _SHIFT)

    def _haze(self, img: np.ndarray) -> None:
        """Day: blend the rows around the horizon towards the haze colour (aerial perspective)."""
        r0, r1 = self._haze_rows
        img[r0:r1] = cv2.blendLinear(img[r0:r1], self._haze_img, self._haze_keep, self._haze_alpha)

    # ------------------------------------------------------------ vehicles
    def _vehicle_parts(
        self, rf: RoadFrame, s_cam: float, vehicles: list[Vehicle]
    ) -> list[tuple[Vehicle, np.ndarray, float, list[_Part], list[np.ndarray]]]:
        """Every drawable vehicle, far to near: (vehicle, silhouette hulls, nearest Z, parts, tail lights)."""
        out = []
        for veh in sorted(vehicles, key=lambda o: -o.s):
            d_r = veh.s - s_cam
            if d_r > DRAW_MAX_M or d_r + veh.length < NEAR_M + 0.3:
                continue
            out.append(self._vehicle(rf, veh, d_r))
        return out

    def _vehicle(self, rf: RoadFrame, veh: Vehicle, d_r: float) -> tuple[Vehicle, list[np.ndarray], float, list[_Part], list[np.ndarray]]:
        """Project one vehicle: its convex parts (with colours), its silhouette hulls and its tail lights.

        Parts are listed in painting order (shadow, far faces, near faces,
        rear-face details). The vehicle is cut at the near plane when it
        reaches past the camera. All points go through one projection call.
        """
        L, W, H = veh.length, veh.width, veh.height
        xc = lane_centre_offset(veh.lane)
        yaw = 0.0
        if veh.changing and veh.v > 1.0:
            p = veh.progress
            yaw = (veh.lane_to - veh.lane_from) * LANE_WIDTH_M * 6 * p * (1 - p) / (veh.change_s * veh.v)
        a0 = max(0.0, NEAR_M - d_r)  # cut at the near plane
        clipped = a0 > 0.0
        far = d_r > 90.0  # a few pixels: the silhouette is enough
        quads: list[tuple[tuple, tuple, tuple]] = []  # (a×4, b×4, y×4) in vehicle coordinates
        colours: list[tuple[int, int, int] | None] = []  # None: not painted (hull corners, tail lights)

        def rear(a, b0, b1, y0, y1, colour):
            quads.append(((a, a, a, a), (b0, b1, b1, b0), (y0, y0, y1, y1)))
            colours.append(colour)

        def side(b, a0_, a1_, y0, y1, colour):
            quads.append(((a0_, a1_, a1_, a0_), (b, b, b, b), (y0, y0, y1, y1)))
            colours.append(colour)

        def top(y, a0_, a1_, b0, b1, colour):
            quads.append(((a0_, a0_, a1_, a1_), (b0, b1, b1, b0), (y, y, y, y)))
            colours.append(colour)

        def box(a0_, a1_, b0, b1, y0, y1):  # 8 corners as two "quads" that are not painted
            rear(a0_, b0, b1, y0, y1, None)
            rear(a1_, b0, b1, y0, y1, None)

        rear_x = rf.to_camera(np.array([d_r + a0, d_r + a0]), np.array([xc - W / 2, xc + W / 2]))
        left_visible, right_visible = bool(rear_x[0][0] > 0.0), bool(rear_x[0][1] < 0.0)
        side_b = -W / 2 if left_visible else W / 2
        colour = veh.colour
        glass = (22, 26, 34) if self.night else (38, 44, 56)
        n_lights = 0
        if veh.cls == 7:  # truck: one tall cargo box
            box(a0, L, -W / 2, W / 2, 0.0, H)
            n_hull = 1
            if not far:
                top(0.0, max(a0, -0.2), L + 0.15, -W / 2 - 0.15, W / 2 + 0.15, self.c_shadow)
                if left_visible or right_visible:
                    side(side_b, a0, L, 0.5, H, _shade(colour, 0.72))
                    side(side_b, a0, L, 0.0, 0.5, (28, 28, 30))
            rear(a0, -W / 2, W / 2, 0.0, H, _shade(colour, 0.9))
            if not clipped and not far:
                rear(0.0, -W / 2, W / 2, 0.0, 0.55, (26, 26, 28))
                rear(0.0, -0.03, 0.03, 0.6, H - 0.1, _shade(colour, 0.55))
                rear(0.0, -W / 2 + 0.08, -W / 2 + 0.4, 0.62, 0.82, None)
                rear(0.0, W / 2 - 0.4, W / 2 - 0.08, 0.62, 0.82, None)
                n_lights = 2
        else:  # car: lower body and a narrower cabin
            h1, c0, c1, cw = 0.58 * H, 0.24 * L, 0.76 * L, 0.42 * W
            ca0 = max(c0, a0)
            cabin = ca0 < c1
            box(a0, L, -W / 2, W / 2, 0.0, h1)
            n_hull = 1
            if cabin:
                box(ca0, c1, -cw, cw, h1, H)
                n_hull = 2
            if not far:
                top(0.0, max(a0, -0.2), L + 0.15, -W / 2 - 0.15, W / 2 + 0.15, self.c_shadow)
                top(h1, a0, L, -W / 2, W / 2, _shade(colour, 1.08))
                if cabin:
                    if left_visible or right_visible:
                        side(-cw if left_visible else cw, ca0, c1, h1, H, glass)
                    top(H, ca0, c1, -cw, cw, _shade(colour, 1.12))
                    rear(ca0, -cw, cw, h1, H, _shade(colour, 0.95))
                    if ca0 == c0:
                        rear(c0, -cw + 0.07, cw - 0.07, h1 + 0.04, H - 0.06, glass)
                if left_visible or right_visible:
                    side(side_b, a0, L, 0.0, h1, _shade(colour, 0.7))
                    side(side_b, a0, L, 0.0, 0.28, (24, 24, 26))
            else:
                rear(ca0, -cw, cw, h1, H, glass)
            rear(a0, -W / 2, W / 2, 0.0, h1, _shade(colour, 0.88))
            if not clipped and not far:
                rear(0.0, -W / 2, W / 2, 0.0, 0.3, (26, 26, 28))
                rear(0.0, -0.26, 0.26, 0.33, 0.46, (205, 205, 196))
                rear(0.0, -W / 2 + 0.05, -W / 2 + 0.36, h1 - 0.3, h1 - 0.07, None)
                rear(0.0, W / 2 - 0.36, W / 2 - 0.05, h1 - 0.3, h1 - 0.07, None)
                n_lights = 2
        qa, qb, qy = (np.asarray(c, np.float64) for c in zip(*quads))
        x, z = rf.to_camera(d_r + qa.ravel(), xc + qb.ravel() + (qa.ravel() - L / 2) * yaw)
        uv = self.project(x, z, qy.ravel()).reshape(-1, 4, 2)
        hulls = [uv[2 * k : 2 * k + 2].reshape(8, 2) for k in range(n_hull)]
        lights = [uv[-1 - k] for k in range(n_lights)][::-1]
        light_colour = None if self.night else (165, 22, 24)
        fixed = _fixed(uv)
        parts = [_Part(q, c) for q, c in zip(fixed[2 * n_hull :], colours[2 * n_hull :]) if c is not None]
        if light_colour is not None:
            parts += [_Part(fixed[len(fixed) - n_lights + k], light_colour) for k in range(n_lights)]
        # Nearest point: the rear bottom edge (camera depth Z of the rear corners).
        return veh, hulls, float(max(rear_x[1].min(), 1e-3)), parts, lights

    def _draw_tail_lights(self, img: np.ndarray, lights: list[np.ndarray]) -> None:
        """Night: glowing red tail lights (a soft halo and a bright core), drawn over the lit scene."""
        for q in lights:
            centre = q.mean(axis=0)
            size = max(float(np.ptp(q[:, 0])), float(np.ptp(q[:, 1])), 1.0)
            cu, cv = int(round(centre[0] * _ONE)), int(round(centre[1] * _ONE))
            cv2.circle(img, (cu, cv), int(round((0.75 * size + 2.5) * _ONE)), (70, 6, 6), -1, cv2.LINE_AA, _SHIFT)
            cv2.circle(img, (cu, cv), int(round((0.55 * size + 1.2) * _ONE)), (150, 18, 14), -1, cv2.LINE_AA, _SHIFT)
            cv2.fillConvexPoly(img, _fixed(q), (255, 70, 50), cv2.LINE_AA, _SHIFT)

    # -------------------------------------------------------- ground truth
    def _truth(self, rf: RoadFrame, parts: list) -> FrameTruth:
        """Boxes, lanes, inverse depth and segmentation of the frame at w×w."""
        w = self.w
        seg = np.zeros((w, w), np.uint8)
        depth = self._depth_base.copy()
        scale = np.array([self.sx, self.sy])
        cand = []
        for veh, hulls, z_near, _, _ in parts:  # far to near: nearer ones overwrite
            if z_near > BOX_MAX_M:
                continue
            value = int(normalised_inverse_depth(np.array([z_near]), self.z_near)[0])
            allpts = np.concatenate(hulls) * scale
            x1, y1 = np.clip(allpts.min(axis=0), 0.0, w)
            x2, y2 = np.clip(allpts.max(axis=0), 0.0, w)
            if x2 - x1 < 1.0 or y2 - y1 < 1.0:
                continue
            for hull in hulls:
                poly = _fixed(cv2.convexHull((hull * scale).astype(np.float32)).reshape(-1, 2))
                cv2.fillConvexPoly(seg, poly, veh.vid, cv2.LINE_8, _SHIFT)
                cv2.fillConvexPoly(depth, poly, value, cv2.LINE_8, _SHIFT)
            cand.append((veh, (x1, y1, x2, y2), z_near))
        counts = np.bincount(seg.ravel(), minlength=256)
        boxes, classes, ids, dists = [], [], [], []
        for veh, (x1, y1, x2, y2), z in cand:
            visible = counts[veh.vid]
            if visible < max(3.0, MIN_VISIBLE * (x2 - x1) * (y2 - y1)):
                if visible:  # hidden behind nearer vehicles: not a detection, not in the maps
                    hidden = seg == veh.vid
                    seg[hidden] = 0
                    depth[hidden] = np.broadcast_to(self._depth_rows[:, None], (w, w))[hidden]
                continue
            boxes.append((x1, y1, x2, y2))
            classes.append(veh.cls)
            ids.append(veh.vid)
            dists.append(z)
        n = len(boxes)
        lanes, kinds = self._lanes(rf)
        return FrameTruth(
            boxes=np.asarray(boxes, np.float32).reshape(n, 4),
            classes=np.asarray(classes, np.int16),
            scores=np.ones(n, np.float32),
            ids=np.asarray(ids, np.uint8),
            distances=np.asarray(dists, np.float32),
            lanes=lanes,
            lane_kinds=kinds,
            inv_depth=depth,
            seg=seg,
        )

    def _line_uv(self, rf: RoadFrame, offset_m: float) -> tuple[np.ndarray, np.ndarray]:
        """The painted line at lateral ``offset_m`` (m right of the ego lane's centre) sampled along the road and
        projected: its source-image rows v, ascending, and columns u there."""
        px, pz = rf.to_camera(self._lane_d, offset_m)
        uv = self.project(px, pz)
        order = np.argsort(uv[:, 1])
        return uv[order, 1], uv[order, 0]

    def lanes(self, rf: RoadFrame) -> list[np.ndarray]:
        """The painted lines of one instant as its :class:`FrameTruth` holds them (polylines at w×w), without the
        rest of the ground truth."""
        return self._lanes(rf)[0]

    def line_x(self, rf: RoadFrame, offset_m: float, y: float) -> float | None:
        """The x (w×w) where the line at lateral ``offset_m`` crosses row ``y`` of the w×w frame, inside the frame or
        not (a line beside the frame lies left of 0 or right of w); None where the road at that row is nearer or
        farther than the line is sampled."""
        v_sorted, u_sorted = self._line_uv(rf, offset_m)
        v = y / self.sy
        if not v_sorted[0] <= v <= v_sorted[-1]:
            return None
        return float(np.interp(v, v_sorted, u_sorted) * self.sx)

    def _lanes(self, rf: RoadFrame) -> tuple[list[np.ndarray], list[str]]:
        """One polyline per painted line: its x at the anchor rows it is visible on, near to far, at w×w.

        The line is sampled densely along the road, projected, and its image x
        read at each anchor row (from the bottom row up to the row of
        ``LANE_FAR_M``); the nearest unbroken run of anchors that lie inside
        the frame is kept if it has at least ``LANE_MIN_POINTS`` points.
        """
        lanes, kinds = [], []
        for x, kind in LANE_LINES:
            v_sorted, u_sorted = self._line_uv(rf, x)
            inside_v = (self._anchor_v >= v_sorted[0]) & (self._anchor_v <= v_sorted[-1])
            u_at = np.interp(self._anchor_v, v_sorted, u_sorted)
            ok = inside_v & (u_at >= 0.0) & (u_at <= self.width)
            idx = np.nonzero(ok)[0]
            if len(idx) == 0:
                continue
            run_end = idx[0]
            while run_end + 1 < len(ok) and ok[run_end + 1]:
                run_end += 1
            sel = slice(idx[0], run_end + 1)
            if run_end + 1 - idx[0] < LANE_MIN_POINTS:
                continue
            lanes.append(np.stack([u_at[sel] * self.sx, self._anchor_y[sel]], axis=1).astype(np.float32))
            kinds.append(kind)
        return lanes, kinds


__all__ = ["FrameTruth", "Renderer"]
