"""``videodrive perceive --evaluate``: score every backend and write ``reports/perception.md``.

What it measures, each with the data it needs from the data folder (``--data DIR``
or ``$VIDEODRIVE_DATA``, see :mod:`videodrive.envs.paths`: clips in ``videos/``, stills in
``images/``, YOLO-Fastest and TwinLiteNet ONNX files in ``models/``; stills or models that are
absent are skipped):

* synthetic clips (exact ground truth, :mod:`videodrive.envs.synth`), first
  ``frames`` frames of each built-in clip, perceived from its mp4: lane
  position error at the agent row and θ_lane error per lane backend;
  detection recall and precision at IoU 0.5 per detector;
* the real clips: how often each lane backend finds both ego-lane lines,
  how often θ_lane jumps by more than 10° from one frame to the next (under
  both θ_lane modes, "all" and "ego"), how θ_lane leaves 90° on the bends of
  ``desert.mp4`` (against the turn read from the scenery's motion), how often
  the near cars of ``udacity_test_video.mp4`` are detected, how often the
  obstacle really there is in the cache (:mod:`~videodrive.envs.perception.obstacles`:
  the truck of ``rainy.mp4``, the cattle of ``cattle_day.mp4``), the class-policy
  trade-off (which classes and score, false boxes included), and the detections
  on the stills;
* the labelled stills (a TuSimple ``labels.json`` beside its images, any folder
  of the data folder, :mod:`~videodrive.envs.perception.lane_labels`): per
  frame and lane backend, the ego lines found, their error at the agent
  row, TuSimple's point accuracy and θ_lane against the labels' — each
  still perceived alone and as a short clip (the still repeated
  ``LABELLED_CLIP_FRAMES`` times, perceived from its mp4 with the default
  crop, as the tracker needs frames), with a contact sheet;
* speed end to end (mp4 → written cache) and a cache hit;
* VideoDrive-v0 made on every real clip with the chosen perception, checked
  with gymnasium's and SB3's env checkers;
* a contact sheet per clip in ``reports/perception/``.
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env as gym_check
from stable_baselines3.common.env_checker import check_env as sb3_check

import videodrive.envs  # noqa: F401  (registers VideoDrive-v0, which check_envs makes)
from videodrive.envs import lane_steadiness, mdp, synth, video_io
from videodrive.envs.cache import ROAD_USER_CLASSES, PerceptionCache, default_cache_dir
from videodrive.envs.config import DEFAULT_AGENT_HEIGHT, DEFAULT_W
from videodrive.envs.errors import ConfigError
from videodrive.envs.paths import Found, find_data_dir
from videodrive.envs.perception import lane_labels, metrics
from videodrive.envs.perception.base import Backends, Detections
from videodrive.envs.perception.lane_ego import extrapolated_ego
from videodrive.envs.perception.maps import nearest_first
from videodrive.envs.perception.obstacles import CHECKS, frames_rate, policy_table
from videodrive.envs.perception.overlay import contact_sheet
from videodrive.envs.perception.pipeline import build_cache, extrapolated_frames, perceive_frames
from videodrive.envs.perception.report import write_report

W = DEFAULT_W
#: Ground-truth boxes at least this tall (px at w = 224) count as "near" for recall.
NEAR_BOX_PX = 20.0
#: Score thresholds of the class-policy table.
POLICY_SCORES: tuple[float, ...] = (0.4, 0.3, 0.2, 0.15)
#: Frames of the clip a labelled still is played as (each the still again).
LABELLED_CLIP_FRAMES = 8


@dataclass(frozen=True)
class Models:
    """The model files the evaluation uses (inside the data folder's ``models/``)."""

    detectors: dict[str, Path]
    twinlitenet: Path | None

    @classmethod
    def find(cls, data: Path, detector: str | os.PathLike[str] | None = None) -> Models:
        """The data folder's models; ``detector`` (a YOLO-style ONNX file of the user's) becomes the main one, ahead of them."""
        user: dict[str, Path] = {}
        if detector is not None:
            path = Path(detector).expanduser().resolve()
            if not path.is_file():
                raise ConfigError(f"--detector {detector}: no such file; give a YOLO-style ONNX detector (docs/perception.md#models)")
            user = {path.stem: path}
        yolo = data / "models" / "yolo-fastest-1.1"
        names = ["yolo-fastest-1.1-320", "yolo-fastest-1.1-416", "yolo-fastest-1.1-xl-320", "yolo-fastest-1.1-xl-416"]
        shared = {n.replace("yolo-fastest-1.1", "YF1.1"): yolo / f"{n}.onnx" for n in names if (yolo / f"{n}.onnx").is_file()}
        detectors = {**user, **{k: p for k, p in shared.items() if k not in user and p.resolve() not in user.values()}}  # the user's first
        twin = data / "models" / "twinlitenet" / "twinlitenet.onnx"
        return cls(detectors, twin if twin.is_file() else None)

    @property
    def main_detector(self) -> Path | None:
        """The detector of the real perception stack: the user's, else the fastest shared one (YOLO-Fastest-320)."""
        return next(iter(self.detectors.values()), None)

    @property
    def main_name(self) -> str:
        """The main detector's short name (its key in :attr:`detectors`; "none" without one)."""
        return next(iter(self.detectors), "none")

    def lane_specs(self) -> dict[str, Any]:
        specs: dict[str, Any] = {"hough": "hough"}
        if self.twinlitenet is not None:
            specs["twinlitenet"] = {"name": "twinlitenet", "model": str(self.twinlitenet)}
        return specs


def real_config(models: Models, lanes: Any) -> dict[str, Any]:
    """The real perception stack: the main detector (YOLO-Fastest-320 by default) + ``lanes`` + ground-plane depth."""
    det = models.main_detector
    return {"objects": {"name": "yolo", "model": str(det)} if det else "none", "lanes": lanes, "depth": "ground-plane"}


# ------------------------------------------------------------ synthetic scoring
@dataclass
class LaneTally:
    """Accumulated lane scores of one backend on one clip."""

    position: list[float] = field(default_factory=list)
    missed: int = 0
    angle: list[float] = field(default_factory=list)
    theta_env: list[float] = field(default_factory=list)
    theta_band: list[float] = field(default_factory=list)
    no_lane: int = 0
    frames: int = 0
    seconds: float = 0.0

    def add(self, s: metrics.LaneScore, found: list[np.ndarray]) -> None:
        self.position += s.position
        self.missed += s.missed
        if s.angle is not None:
            self.angle.append(s.angle)
        self.theta_env.append(s.theta_env)
        self.theta_band.append(s.theta_band)
        self.no_lane += not found
        self.frames += 1

    def row(self) -> dict[str, Any]:
        pos, ang, env, band = (np.array(v) for v in (self.position, self.angle, self.theta_env, self.theta_band))
        q = lambda a, p: float(np.percentile(a, p)) if len(a) else float("nan")  # noqa: E731
        return {
            "frames": self.frames,
            "matched": f"{len(pos)}/{len(pos) + self.missed}",
            "matched_rate": len(pos) / max(1, len(pos) + self.missed),
            "pos_median": q(pos, 50),
            "pos_p90": q(pos, 90),
            "angle_median": q(ang, 50),
            "angle_p90": q(ang, 90),
            "theta_env_median": q(env, 50),
            "theta_env_p90": q(env, 90),
            "theta_band_median": q(band, 50),
            "theta_band_p90": q(band, 90),
            "no_lane": self.no_lane,
            "ms_per_frame": 1e3 * self.seconds / max(1, self.frames),
        }


@dataclass
class BoxTally:
    """Accumulated detection counts of one detector on one clip."""

    tp: int = 0
    found: int = 0
    truth: int = 0
    near_tp: int = 0
    near_truth: int = 0
    seconds: float = 0.0
    frames: int = 0

    def add(self, boxes: np.ndarray, truth: np.ndarray) -> None:
        tp, nf, nt = metrics.match_boxes(boxes, truth)
        self.tp, self.found, self.truth = self.tp + tp, self.found + nf, self.truth + nt
        truth = np.asarray(truth).reshape(-1, 4)
        near = truth[(truth[:, 3] - truth[:, 1]) >= NEAR_BOX_PX]
        ntp, _, nnt = metrics.match_boxes(boxes, near)
        self.near_tp, self.near_truth = self.near_tp + ntp, self.near_truth + nnt
        self.frames += 1

    def row(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "recall": self.tp / max(1, self.truth),
            "precision": self.tp / max(1, self.found),
            "near_recall": self.near_tp / max(1, self.near_truth),
            "truth": self.truth,
            "near_truth": self.near_truth,
            "detections": self.found,
            "ms_per_frame": 1e3 * self.seconds / max(1, self.frames),
        }


#: Lane variants scored on the synthetic clips only: the Hough backend without the lane grid, to show what it does.
SYNTHETIC_ONLY_LANES: dict[str, Any] = {"hough, no lane grid": {"name": "hough", "grid_fill": False, "grid_symmetric": False}}


def score_synthetic(scenario: str, models: Models, frames: int, cache_dir: Path, progress: Callable[[str], None]) -> dict[str, Any]:
    """Perceive the first ``frames`` frames of a built-in synthetic clip's mp4 with every backend; score them."""
    gt = synth.builtin(scenario, w=W, cache_dir=cache_dir)
    video = gt.video_path
    info = video_io.video_info(video)
    y_agent = float(gt.meta["y_agent"])
    specs = {**models.lane_specs(), **SYNTHETIC_ONLY_LANES}
    lanes = {name: Backends.build({"lanes": spec}, W).lanes for name, spec in specs.items()}
    dets = {name: Backends.build({"objects": {"name": "yolo", "model": str(p)}}, W).objects for name, p in models.detectors.items()}
    for b in [*lanes.values(), *dets.values()]:
        b.prepare(info)
    lane_t = {n: LaneTally() for n in lanes}
    box_t = {n: BoxTally() for n in dets}
    n = min(frames, gt.n_frames)
    for i, frame in enumerate(itertools.islice(video_io.iter_frames(video), n)):
        truth_lanes = gt.lanes(i)
        truth_boxes = gt.boxes(i)[0]
        for name, b in lanes.items():
            t0 = time.perf_counter()
            found = b.track(b.find(frame))
            lane_t[name].seconds += time.perf_counter() - t0
            lane_t[name].add(metrics.score_lanes(found, truth_lanes, y_agent, W), found)
        for name, d in dets.items():
            t0 = time.perf_counter()
            det = d.track(d.detect(frame))
            box_t[name].seconds += time.perf_counter() - t0
            box_t[name].add(det.boxes, truth_boxes)
        if i % 100 == 0:
            progress(f"  {scenario}: frame {i}/{n}")
    return {"frames": n, "lanes": {k: v.row() for k, v in lane_t.items()}, "detectors": {k: v.row() for k, v in box_t.items()}}


# -------------------------------------------------------------- labelled stills
def labelled_clip(image: Path, out: Path, frames: int = LABELLED_CLIP_FRAMES) -> Path:
    """A short mp4 of one still repeated ``frames`` times (made once; the same pixels give the same file)."""
    if not out.is_file():
        bgr = cv2.imread(str(image))
        with video_io.VideoWriter(out, 25, (bgr.shape[1], bgr.shape[0])) as vw:
            for _ in range(frames):
                vw.write(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    return out


def _clip_summary(scores: list[dict[str, Any]], flagged: int) -> dict[str, Any]:
    """One row of a labelled still played as a clip: both lines found on every frame, the worst errors, the mean accuracy."""
    worst = lambda key: None if any(s[key] is None for s in scores) else max(s[key] for s in scores)  # noqa: E731
    return {
        "frames": len(scores),
        "both_found": sum(s["left_found"] and s["right_found"] for s in scores),
        "left_err": worst("left_err"),
        "right_err": worst("right_err"),
        "accuracy": float(np.mean([s["accuracy"] for s in scores])),
        "theta": float(np.mean([s["theta"] for s in scores])),
        "theta_label": scores[0]["theta_label"],
        "extrapolated": flagged,
    }


def score_labelled(folder: Path, lane_specs: Mapping[str, Any], cache_dir: Path, figures: Path) -> dict[str, Any]:
    """Score every lane backend on the labelled stills of ``folder``, alone and as clips; write their contact sheet."""
    frames = lane_labels.load_labels(folder)
    y = mdp.agent_row(W, DEFAULT_AGENT_HEIGHT)
    rows: dict[str, list[dict[str, Any]]] = {}
    drawn: list[tuple[np.ndarray, str, list[np.ndarray], list[np.ndarray], Any]] = []
    for name, spec in lane_specs.items():
        rows[name] = []
        for frame in frames:
            bgr = cv2.imread(str(frame.image))
            size = (bgr.shape[1], bgr.shape[0])
            backend = Backends.build({"lanes": spec}, W).lanes
            backend.prepare({"source_size": list(size), "crop": None})
            alone = backend.track(backend.find(bgr))
            still = lane_labels.score_frame(alone, frame, w=W, y=y, size=size, theta_mode=backend.options["theta"])
            clip = labelled_clip(frame.image, cache_dir / "labelled-clips" / folder.name / f"{frame.image.stem}.mp4")
            cache = build_cache(clip, {"lanes": spec, "depth": "ground-plane"}, w=W, cache_dir=cache_dir)
            per_frame = [
                lane_labels.score_frame(cache.lanes(i), frame, w=W, y=y, size=size, crop=cache.crop, theta_mode=backend.options["theta"])
                for i in range(cache.n_frames)
            ]
            rows[name].append({
                "image": frame.name, "still": still, "clip": _clip_summary(per_frame, len(extrapolated_frames(cache))),
                "crop": cache.crop, "still_extrapolated": extrapolated_ego(alone, y, W),
            })
            last = lane_labels.to_source(cache.lanes(cache.n_frames - 1), W, size, cache.crop)
            drawn.append((bgr, f"{frame.name} · {name}", lane_labels.to_source(alone, W, size), last, frame))
    labelled_sheet(drawn, figures / f"labelled_{folder.name}.png")
    return {"folder": folder.name, "frames": len(frames), "agent_row": y, "w": W, "clip_frames": LABELLED_CLIP_FRAMES,
            "backends": rows, "sheet": f"labelled_{folder.name}.png"}


def labelled_sheet(tiles: list[tuple[np.ndarray, str, list[np.ndarray], list[np.ndarray], Any]], out: Path) -> Path:
    """A PNG, one row per labelled still and backend: the labels (green dots) beside the lines found on the still
    alone (left tile, cyan) and on the last frame of its clip (right tile, magenta); the agent row in white."""
    rows = []
    for bgr, title, alone, clip, frame in tiles:
        h, w = bgr.shape[:2]
        y_agent = mdp.agent_row(W, DEFAULT_AGENT_HEIGHT) * h / W
        pair = []
        for lanes, colour, what in ((alone, (255, 255, 0), "still alone"), (clip, (255, 0, 255), "as a clip")):
            vis = bgr.copy()
            cv2.line(vis, (0, int(y_agent)), (w, int(y_agent)), (255, 255, 255), 1)
            for xs in frame.lanes:
                for x, yy in zip(xs, frame.h_samples):
                    if x >= 0:
                        cv2.circle(vis, (int(x), int(yy)), 5, (0, 220, 0), -1)
            for lane in lanes:
                pts = np.array([[mdp.lane_x_at_row(lane, yy), yy] for yy in np.linspace(float(lane[:, 1].min()), h - 1.0, 24)])
                cv2.polylines(vis, [pts.astype(np.int32)], False, colour, 3)
            cv2.putText(vis, f"{title}: {what}", (10, 40), cv2.FONT_HERSHEY_SIMPLEX, 1.2, (255, 255, 255), 3, cv2.LINE_AA)
            pair.append(cv2.resize(vis, (w // 4, h // 4), interpolation=cv2.INTER_AREA))
        rows.append(np.hstack(pair))
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), np.vstack(rows), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    return out


# ------------------------------------------------------------------ real clips
def scenery_shifts(video: Path, step: int = 1) -> np.ndarray:
    """Per-frame horizontal motion (px of a 320-wide frame) of the distant scenery (turn right < 0)."""
    prev = None
    out = []
    for frame in video_io.iter_frames(video):
        g = cv2.cvtColor(cv2.resize(frame, (320, 180), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2GRAY)
        out.append(0.0 if prev is None else metrics.scenery_shift(prev, g))
        prev = g
    return np.asarray(out)


def clip_lane_stats(cache: PerceptionCache) -> dict[str, Any]:
    """Both-ego-lines rate, no-lane frames, θ_lane summary and the steadiness of the lane edges at the agent row
    (one-frame flips of l_lane and r_lane, lane-width jumps: :mod:`~videodrive.envs.lane_steadiness`) of a real clip's cache."""
    y = float(cache.meta["y_agent"])
    both = [metrics.has_both_sides(cache.lanes(i), y, cache.w) for i in range(cache.n_frames)]
    table = cache.lane_table(y)
    theta = table.theta
    lanes = [cache.lanes(i) for i in range(cache.n_frames)]
    modes = {m: np.array([mdp.theta_lane(ls, y, cache.w, m) for ls in lanes]) for m in mdp.THETA_MODES}
    steady_left, steady_right = lane_steadiness.lane_edges("steady", table.xs, table.left, table.right, cache.w)
    return {
        "frames": cache.n_frames,
        "both": int(np.sum(both)),
        "both_rate": float(np.mean(both)),
        "theta_modes": modes,
        "jump_rate": {m: jump_rate(t) for m, t in modes.items()},
        "straight_rate": {m: float(np.mean((t >= 80.0) & (t <= 100.0))) for m, t in modes.items()},
        "flip_rate": {"left": lane_steadiness.flip_share(table.left, cache.w),
                      "right": lane_steadiness.flip_share(table.right, cache.w)},
        "width_jump_rate": lane_steadiness.width_jump_share(table.left, table.right, cache.w),
        # the same of the edges the env plays with lane_edges="steady"
        "steady_flip_rate": {"left": lane_steadiness.flip_share(steady_left, cache.w),
                             "right": lane_steadiness.flip_share(steady_right, cache.w)},
        "steady_width_jump_rate": lane_steadiness.width_jump_share(steady_left, steady_right, cache.w),
        "crop": cache.meta["video"].get("crop"),
        "no_lane": int(sum(1 for i in range(cache.n_frames) if not cache.lanes(i))),
        "theta": theta,
        "theta_p10": float(np.percentile(theta, 10)),
        "theta_median": float(np.median(theta)),
        "theta_p90": float(np.percentile(theta, 90)),
        "fps": cache.meta["stats"].get("fps"),
    }


def jump_rate(theta: np.ndarray, limit: float = 10.0) -> float:
    """Share of frames whose θ_lane differs by more than ``limit`` degrees from the previous frame's."""
    theta = np.asarray(theta, np.float64)
    return float(np.mean(np.abs(np.diff(theta)) > limit)) if len(theta) > 1 else 0.0


def raw_detections(videos: list[Path], models: Models, workers: int) -> dict[str, list[Any]]:
    """Every detection of the main detector down to score 0.1, every class, untracked, per clip (for the class-policy table)."""

    spec = {"objects": {"name": "yolo", "model": str(models.main_detector), "classes": "all", "score": 0.1, "track": False}}
    return {
        v.stem: [Detections(f.boxes, f.classes, f.scores) for f in perceive_frames(v, spec, W, workers=workers)] for v in videos
    }


def smoothed(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` frames (the ends padded with their own values)."""
    x = np.asarray(x, np.float64)
    padded = np.pad(x, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(padded, np.ones(n) / n, mode="valid")


def bend_agreement(theta: np.ndarray, shift: np.ndarray, *, min_shift: float = 0.4, min_dev: float = 3.0, smooth: int = 15) -> dict[str, Any]:
    """How often θ_lane leaves 90° to the side the road bends, the bend read from the scenery's motion.

    Both series are smoothed over ``smooth`` frames; frames where the car
    turns (|shift| ≥ ``min_shift`` px/frame) are the bends. On a right bend
    the scenery moves left (shift < 0) and θ_lane should be below 90°.
    """
    th = smoothed(theta - 90.0, smooth)
    sh = smoothed(shift, smooth)
    bends = np.abs(sh) >= min_shift
    right, left = bends & (sh < 0), bends & (sh > 0)
    agree = (right & (th < -min_dev)) | (left & (th > min_dev))
    return {
        "bend_frames": int(bends.sum()),
        "right_bend_frames": int(right.sum()),
        "left_bend_frames": int(left.sum()),
        "agree": int(agree.sum()),
        "agree_rate": float(agree.sum() / max(1, bends.sum())),
        "theta_right_bends": float(np.median(theta[right])) if right.any() else float("nan"),
        "theta_left_bends": float(np.median(theta[left])) if left.any() else float("nan"),
        "theta_straight": float(np.median(theta[~bends])) if (~bends).any() else float("nan"),
        "correlation": float(np.corrcoef(th, sh)[0, 1]) if th.std() > 0 and sh.std() > 0 else float("nan"),
    }


def near_car_frames(cache: PerceptionCache, min_height: float = 0.08) -> dict[str, Any]:
    """Frames with at least one / two road users whose box is at least ``min_height``·w tall (near ones)."""
    ones = twos = 0
    for i in range(cache.n_frames):
        boxes = cache.boxes(i)[0]
        tall = int(np.sum((boxes[:, 3] - boxes[:, 1]) >= min_height * cache.w))
        ones += tall >= 1
        twos += tall >= 2
    return {"frames": cache.n_frames, "one": ones, "two": twos, "boxes_per_frame": float(cache.meta["stats"]["boxes"]) / cache.n_frames}


def still_detections(data: Path, models: Models) -> dict[str, list[dict[str, Any]]]:
    """The road users each detector finds on the udacity stills (w×w boxes, scores)."""
    out: dict[str, list[dict[str, Any]]] = {}
    images = sorted((data / "images").glob("*.jpg"))
    for name, path in models.detectors.items():
        det = Backends.build({"objects": {"name": "yolo", "model": str(path), "track": False}}, W).objects  # stills: no time
        rows = []
        for img in images:
            d = nearest_first(det.detect(cv2.imread(str(img))))
            rows.append(
                {
                    "image": img.name,
                    "boxes": [
                        {"class": int(c), "score": round(float(s), 2), "box": [round(float(v), 1) for v in b]}
                        for b, c, s in zip(d.boxes, d.classes, d.scores)
                    ],
                }
            )
        out[name] = rows
    return out


def stills_sheet(data: Path, models: Models, out: Path) -> Path:
    """A PNG of the udacity stills with the main detector's boxes (at a third of the source size)."""
    det = Backends.build({"objects": {"name": "yolo", "model": str(models.main_detector), "track": False}}, W).objects
    tiles = []
    for img in sorted((data / "images").glob("*.jpg")):
        bgr = cv2.imread(str(img))
        h, w = bgr.shape[:2]
        d = det.detect(bgr)
        vis = cv2.resize(bgr, (w // 3, h // 3), interpolation=cv2.INTER_AREA)
        sx, sy = (w / 3) / W, (h / 3) / W
        for (x1, y1, x2, y2), c, s in zip(d.boxes, d.classes, d.scores):
            p1, p2 = (int(x1 * sx), int(y1 * sy)), (int(x2 * sx), int(y2 * sy))
            cv2.rectangle(vis, p1, p2, (0, 230, 255), 2)
            cv2.putText(vis, f"{ROAD_USER_CLASSES.get(int(c), c)} {s:.2f}", (p1[0], max(12, p1[1] - 4)), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 230, 255), 1, cv2.LINE_AA)
        cv2.putText(vis, img.name, (6, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2, cv2.LINE_AA)
        tiles.append(vis)
    if len(tiles) % 2:
        tiles.append(np.zeros_like(tiles[0]))
    sheet = np.vstack([np.hstack(tiles[i : i + 2]) for i in range(0, len(tiles), 2)])
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), sheet)
    return out


def theta_plot(series: Mapping[str, np.ndarray], shift: np.ndarray, out: Path, title: str) -> Path:
    """θ_lane over the frames of a clip per lane backend, with the scenery's motion (the bends) below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    for name, th in series.items():
        a.plot(smoothed(th, 5), label=name, lw=1)
    a.axhline(90, color="k", lw=0.5)
    a.set_ylabel("θ_lane (°), 5-frame mean")
    a.legend(loc="upper right")
    a.set_title(title)
    b.plot(smoothed(shift, 15), color="tab:gray")
    b.axhline(0, color="k", lw=0.5)
    b.set_ylabel("scenery motion\n(px/frame; <0 = right turn)")
    b.set_xlabel("frame")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


# ----------------------------------------------------------------------- speed
def time_build(video: Path, config: Mapping[str, Any], workers: int) -> dict[str, float]:
    """Seconds and frames/s of a fresh build (mp4 → written cache), then the seconds of a cache hit."""
    tmp = Path(tempfile.mkdtemp(prefix="videodrive-speed-"))
    try:
        t0 = time.perf_counter()
        cache = build_cache(video, config, w=W, cache_dir=tmp, workers=workers)
        build = time.perf_counter() - t0
        t0 = time.perf_counter()
        build_cache(video, config, w=W, cache_dir=tmp, workers=workers)
        hit = time.perf_counter() - t0
        return {"frames": cache.n_frames, "seconds": build, "fps": cache.n_frames / build, "hit_s": hit}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


# ------------------------------------------------------------------ env checks
def check_envs(videos: list[Path], config: Mapping[str, Any], cache_dir: Path) -> dict[str, str]:
    """Make VideoDrive-v0 on each clip with ``config`` and run both env checkers; 'ok' or the error."""
    out = {}
    for v in videos:
        try:
            env = gym.make("videodrive/VideoDrive-v0", video=str(v), perception=dict(config), cache_dir=str(cache_dir))
            gym_check(env.unwrapped)
            sb3_check(env.unwrapped)
            env.reset(seed=0)
            for _ in range(20):
                _, _, term, trunc, _ = env.step(env.action_space.sample())
                if term or trunc:
                    env.reset()
            env.close()
            out[v.name] = "ok"
        except Exception as exc:  # reported, not raised: the report says what failed
            out[v.name] = f"{type(exc).__name__}: {exc}"
    return out


# --------------------------------------------------------------------- running
def run_evaluation(
    *,
    data: Found | str | os.PathLike[str] | None = None,
    frames: int = 600,
    report: str | os.PathLike[str] = "reports/perception.md",
    cache_dir: str | os.PathLike[str] | None = None,
    workers: int = 2,
    progress: bool = True,
    scenarios: tuple[str, ...] = ("straight-day", "curved-day", "curved-night"),
    detector: str | os.PathLike[str] | None = None,
) -> Path:
    """Run every measurement and write the report (and its figures beside it, in ``perception/``), one function per
    part of the report, in its order.

    ``detector``: a YOLO-style ONNX file to evaluate as the real stack's detector instead of YOLO-Fastest-320.
    """
    say = (lambda m: print(m, flush=True)) if progress else (lambda m: None)
    found = data if isinstance(data, Found) else find_data_dir(data)
    data = found.path
    models = Models.find(data, detector)
    root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    report = Path(report)
    figures = report.parent / "perception"
    started = time.perf_counter()
    results: dict[str, Any] = {"data": str(data), "data_source": f"from {found.source}", "frames": frames, "models": {k: str(v) for k, v in models.detectors.items()},
                               "main_detector": models.main_name}

    say("synthetic clips ...")
    results["synthetic"] = {sc: score_synthetic(sc, models, frames, root, say) for sc in scenarios}
    say("real clips ...")
    videos = sorted((data / "videos").glob("*.mp4"))
    real, caches = _real_clip_results(videos, models, root, workers, say)
    best = max(models.lane_specs(), key=lambda n: (np.mean([real[v.name][n]["both_rate"] for v in videos]), n == "hough"))
    results["best_lanes"] = best
    results["real"] = {v: {n: {k: x for k, x in s.items() if k not in ("theta", "theta_modes")} for n, s in d.items()} for v, d in real.items()}
    results.update(_desert_bend_results(videos, real, models, best, figures))
    results.update(_detection_results(videos, {v.name: caches[(v.name, best)] for v in videos}, data, models, workers,
                                      figures, say))
    say("labelled stills ...")
    results["labelled"] = [score_labelled(f, models.lane_specs(), root, figures) for f in lane_labels.label_folders(data)]
    say("contact sheets ...")
    _contact_sheets(videos, caches, scenarios, models, best, root, workers, figures)
    say("speed ...")
    results["speed"] = _speed_results(videos, models)
    say("env checks ...")
    results["env_checks"] = check_envs(videos, real_config(models, models.lane_specs()[best]), root)

    results["wall_s"] = round(time.perf_counter() - started, 1)
    figures.mkdir(parents=True, exist_ok=True)
    (figures / "results.json").write_text(json.dumps(results, indent=1, default=float))
    write_report(results, report)
    return report


def _real_clip_results(videos: list[Path], models: Models, root: Path, workers: int, say: Callable[[str], None],
                       ) -> tuple[dict[str, dict[str, Any]], dict[tuple[str, str], PerceptionCache]]:
    """Every real clip perceived with each lane backend: its lane statistics by clip and backend, and the caches."""
    real: dict[str, dict[str, Any]] = {}
    caches: dict[tuple[str, str], PerceptionCache] = {}
    for v in videos:
        real[v.name] = {}
        for name, spec in models.lane_specs().items():
            say(f"  {v.name}: {name}")
            cache = build_cache(v, real_config(models, spec), w=W, cache_dir=root, workers=workers)
            caches[(v.name, name)] = cache
            real[v.name][name] = clip_lane_stats(cache)
    return real, caches


def _desert_bend_results(videos: list[Path], real: dict[str, dict[str, Any]], models: Models, best: str,
                         figures: Path) -> dict[str, Any]:
    """Whether θ_lane follows desert.mp4's bends, read from the scenery's motion, with its figure (none without
    that clip)."""
    desert = next((v for v in videos if v.stem == "desert"), None)
    if desert is None:
        return {}
    shift = scenery_shifts(desert)
    theta_plot({n: real[desert.name][n]["theta"] for n in models.lane_specs()}, shift, figures / "desert_theta.png",
               "desert.mp4: θ_lane per lane backend, and the turn read from the scenery")
    return {"desert_bends": {n: bend_agreement(real[desert.name][n]["theta"], shift) for n in models.lane_specs()},
            "desert_bends_modes": {m: bend_agreement(t, shift) for m, t in real[desert.name][best]["theta_modes"].items()}}


def _detection_results(videos: list[Path], caches: dict[str, PerceptionCache], data: Path, models: Models, workers: int,
                       figures: Path, say: Callable[[str], None]) -> dict[str, Any]:
    """Detections on the real clips (``caches``: each clip's cache with the best lanes): near obstacles, the obstacle
    that is there, the class-policy table, and the stills with their sheet."""
    out: dict[str, Any] = {"near_cars": {v.name: near_car_frames(caches[v.name]) for v in videos}}
    out["obstacles"] = {
        v.name: {"what": CHECKS[v.stem][0], "rate": frames_rate(
            [caches[v.name].boxes(i)[:2] for i in range(caches[v.name].n_frames)], CHECKS[v.stem][1], W
        )}
        for v in videos if v.stem in CHECKS
    }
    if models.main_detector is not None:
        say("class policies ...")
        out["policies"] = policy_table(raw_detections(videos, models, workers), POLICY_SCORES, W)
    out["stills"] = still_detections(data, models)
    if models.main_detector is not None and any((data / "images").glob("*.jpg")):
        stills_sheet(data, models, figures / "udacity_stills.png")
    return out


def _contact_sheets(videos: list[Path], caches: dict[tuple[str, str], PerceptionCache], scenarios: tuple[str, ...],
                    models: Models, best: str, root: Path, workers: int, figures: Path) -> None:
    """A contact sheet of each real clip as the real stack perceives it, and of each synthetic clip perceived
    (not its ground truth)."""
    for v in videos:
        contact_sheet(caches[(v.name, best)], figures / f"{v.stem}.png",
                      title=f"{v.name}: {models.main_name} + {best} lanes + ground-plane depth")
    for sc in scenarios:
        gt = synth.builtin(sc, w=W, cache_dir=root)
        cache = build_cache(gt.video_path, real_config(models, models.lane_specs()[best]), w=W, cache_dir=root, workers=workers)
        contact_sheet(cache, figures / f"synthetic-{sc}.png", frames=8,
                      title=f"synthetic {sc} (perceived, not ground truth): {models.main_name} + {best} + ground-plane")


def _speed_results(videos: list[Path], models: Models) -> dict[str, Any]:
    """Perception's speed end to end on solidWhiteRight.mp4 (else the first clip): the real stack on 1 and 2
    workers, and with TwinLiteNet's lanes when it is there."""
    swr = next((v for v in videos if v.stem == "solidWhiteRight"), videos[0])
    speed = {}
    for n in (1, 2):
        speed[f"{models.main_name} + hough + ground-plane, {n} worker(s)"] = time_build(swr, real_config(models, "hough"), n)
    if models.twinlitenet is not None:
        speed[f"{models.main_name} + twinlitenet + ground-plane, 2 worker(s)"] = time_build(swr, real_config(models, models.lane_specs()["twinlitenet"]), 2)
    return {"video": swr.name, "runs": speed}
