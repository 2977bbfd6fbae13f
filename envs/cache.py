"""The perception cache: what perception found in every frame of one video, on disk.

One artefact per (video content hash, perception config, schema version), a
directory written atomically (built in a temporary sibling, then renamed)::

    <cache dir>/<video stem>-<video hash 12>-<config hash 10>-s<schema>/
        meta.json    schema version, video hash/path/fps/size, perception config,
                     w, y_agent, frame count, checksums, statistics
        maps.u8      raw uint8 array (N, 2, w, w): channel 0 the normalised inverse
                     depth (near = bright), channel 1 the segmentation map
                     (0 = background, instance ids 1..255); memory-mapped, never
                     loaded whole
        tables.npz   the per-frame boxes (x1, y1, x2, y2 at w×w, class id, score),
                     the lane polylines (K×2 points, near to far) and the derived
                     lane quantities θ_lane, l_lane, r_lane at y_agent

:class:`CacheWriter` fills one frame at a time (the synthetic generator and
every perception backend go through it); :class:`PerceptionCache` opens and
validates one. The ``maps`` of an open cache index straight into the file.
"""

from __future__ import annotations

import hashlib
import json
import mmap
import os
import shutil
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.envs import mdp
from videodrive.envs.config import DEFAULT_AGENT_HEIGHT
from videodrive.envs.errors import CacheError
from videodrive.envs.scratch import make_scratch_dir, sweep_stale

#: Bump when the on-disk layout changes; old caches are then rebuilt, not misread.
SCHEMA_VERSION = 1
#: Classes that are obstacles (COCO ids): person, bicycle, car, motorcycle, bus, truck.
ROAD_USER_CLASSES: dict[int, str] = {0: "person", 1: "bicycle", 2: "car", 3: "motorcycle", 5: "bus", 7: "truck"}

_META = "meta.json"
_MAPS = "maps.u8"
_TABLES = "tables.npz"


def default_cache_dir() -> Path:
    """The cache directory: ``$VIDEODRIVE_CACHE_DIR``, else ``~/.cache/videodrive``."""
    env = os.environ.get("VIDEODRIVE_CACHE_DIR")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "videodrive"


def file_sha256(path: str | os.PathLike[str]) -> str:
    """Content hash of a file (hex sha256), read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def config_hash(config: Mapping[str, Any]) -> str:
    """Stable hash of a JSON-serialisable config (key order does not matter)."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def cache_path(cache_dir: Path, video_stem: str, video_sha: str, perception: Mapping[str, Any], w: int) -> Path:
    """Where the cache of (video, perception config, w, schema) lives."""
    key = config_hash({"perception": dict(perception), "w": w})
    return Path(cache_dir) / f"{video_stem}-{video_sha[:12]}-{key[:10]}-s{SCHEMA_VERSION}"


def find_caches(cache_dir: Path, video_sha: str) -> list[Path]:
    """Every cache directory of a video (any perception config) in ``cache_dir``, newest first."""
    if not Path(cache_dir).is_dir():
        return []
    found = [p for p in Path(cache_dir).glob(f"*-{video_sha[:12]}-*-s*") if (p / _META).is_file()]
    return sorted(found, key=lambda p: (p / _META).stat().st_mtime, reverse=True)


@dataclass
class FramePerception:
    """What perception found in one frame, in the w×w working frame.

    ``boxes`` N×4 (x1, y1, x2, y2), ``classes`` N COCO ids, ``scores`` N;
    ``lanes`` polylines of K×2 (x, y) points ordered near to far (y
    descending); ``inv_depth`` w×w uint8 (near = bright); ``seg`` w×w uint8
    (0 = background, instance ids).
    """

    boxes: np.ndarray
    classes: np.ndarray
    scores: np.ndarray
    lanes: list[np.ndarray]
    inv_depth: np.ndarray
    seg: np.ndarray

    @classmethod
    def empty(cls, w: int) -> FramePerception:
        """A frame in which nothing was found (no objects, no lanes, flat maps)."""
        return cls(
            boxes=np.zeros((0, 4), np.float32),
            classes=np.zeros(0, np.int16),
            scores=np.zeros(0, np.float32),
            lanes=[],
            inv_depth=np.zeros((w, w), np.uint8),
            seg=np.zeros((w, w), np.uint8),
        )

    def maps(self) -> np.ndarray:
        """The frame's two maps as the cache stores them and an observation shows them: (2, w, w) uint8,
        channel 0 the inverse depth, channel 1 the segmentation."""
        return np.stack([self.inv_depth, self.seg]).astype(np.uint8, copy=False)


@dataclass
class LaneTable:
    """Per-frame lane quantities at one agent row, precomputed for the env's hot path.

    ``xs[i]`` is the ascending list of lane x positions of frame i at row
    ``y_agent``; ``theta``, ``left`` and ``right`` are θ_lane, l_lane, r_lane.
    """

    y_agent: float
    xs: list[list[float]]
    theta: np.ndarray
    left: np.ndarray
    right: np.ndarray


def theta_mode(perception: Mapping[str, Any]) -> str:
    """How θ_lane is formed for a cache made with ``perception``: its lane backend's ``theta`` option, else "all"."""
    lanes = perception.get("lanes") if isinstance(perception, Mapping) else None
    return str(lanes.get("theta", "all")) if isinstance(lanes, Mapping) else "all"


def lane_table(lanes_per_frame: Sequence[Sequence[np.ndarray]], y_agent: float, w: int, mode: str = "all") -> LaneTable:
    """Derive θ_lane (formed as ``mode`` says, :func:`~videodrive.envs.mdp.theta_lane`), l_lane, r_lane and the sorted lane x's at ``y_agent`` for every frame."""
    n = len(lanes_per_frame)
    xs: list[list[float]] = []
    theta, left, right = np.empty(n), np.empty(n), np.empty(n)
    for i, lanes in enumerate(lanes_per_frame):
        at_row = sorted(mdp.lane_x_at_row(lane, y_agent) for lane in lanes)
        xs.append(at_row)
        theta[i] = mdp.theta_lane(lanes, y_agent, w, mode)
        left[i], right[i] = mdp.lane_extremes(at_row, w)
    return LaneTable(y_agent, xs, theta, left, right)


class PerceptionCache:
    """An opened, validated perception cache (read-only).

    Open with :meth:`open`; ``maps`` is a read-only memory map of shape
    (N, 2, w, w). Per-frame objects come from :meth:`boxes` and lanes from
    :meth:`lanes`.
    """

    def __init__(self, path: Path, meta: dict[str, Any], tables: dict[str, np.ndarray], maps: np.memmap):
        self.path = path
        self.meta = meta
        self.n_frames: int = int(meta["n_frames"])
        self.w: int = int(meta["w"])
        self.maps = maps
        self._t = tables

    # -------------------------------------------------------------- opening
    @classmethod
    def open(
        cls,
        path: str | os.PathLike[str],
        *,
        video_sha: str | None = None,
        perception: Mapping[str, Any] | None = None,
        w: int | None = None,
        video_path: str | os.PathLike[str] | None = None,
    ) -> PerceptionCache:
        """Open and validate a cache; raise :class:`CacheError` naming the file and the fix.

        Checks the schema version, the checksum of the tables, the size of the
        maps file, and, when given, that it belongs to ``video_sha``, was made
        with ``perception`` and has frame size ``w``. ``video_path``: where that
        video is now — a cache is found by the video's content, so the file it
        was built from may have moved or gone; frames are then read from here
        (:attr:`video_path`; ``meta.json`` is not rewritten).
        """
        path = Path(path)
        fix = f"delete {path} and rebuild it (`videodrive perceive VIDEO` or let the env rebuild it)"
        meta_file = path / _META
        if not meta_file.is_file():
            raise CacheError(f"perception cache {path} has no {_META}: it is not a cache or is incomplete; {fix}")
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, ValueError) as exc:
            raise CacheError(f"perception cache {meta_file} is corrupted ({exc}); {fix}") from None
        version = meta.get("schema_version")
        if version != SCHEMA_VERSION:
            raise CacheError(
                f"perception cache {path} has schema version {version}, this videodrive reads version "
                f"{SCHEMA_VERSION}; {fix}"
            )
        if video_sha is not None and meta["video"]["sha256"] != video_sha:
            raise CacheError(f"perception cache {path} was built from another video (content hash differs); {fix}")
        if perception is not None and config_hash(meta["perception"]) != config_hash(perception):
            raise CacheError(
                f"perception cache {path} was built with perception config {meta['perception']}, "
                f"not {dict(perception)}; {fix}"
            )
        if w is not None and int(meta["w"]) != w:
            raise CacheError(f"perception cache {path} has frame size w={meta['w']}, not w={w}; {fix}")
        tables_file = path / _TABLES
        if not tables_file.is_file() or file_sha256(tables_file) != meta.get("tables_sha256"):
            raise CacheError(f"perception cache {tables_file} is missing or corrupted (checksum mismatch); {fix}")
        maps_file = path / _MAPS
        n, cw = int(meta["n_frames"]), int(meta["w"])
        expected = n * 2 * cw * cw
        size = maps_file.stat().st_size if maps_file.is_file() else -1
        if size != expected:
            raise CacheError(
                f"perception cache {maps_file} has {size} bytes, expected {expected} for {n} frames of "
                f"2×{cw}×{cw}; it is truncated or corrupted; {fix}"
            )
        try:
            with np.load(tables_file, allow_pickle=False) as npz:
                tables = {k: npz[k] for k in npz.files}
        except (OSError, ValueError) as exc:
            raise CacheError(f"perception cache {tables_file} cannot be read ({exc}); {fix}") from None
        maps = np.memmap(maps_file, dtype=np.uint8, mode="r", shape=(n, 2, cw, cw))
        if video_path is not None:
            meta["video"]["path"] = str(Path(video_path).resolve())
        return cls(path, meta, tables, maps)

    def verify_maps(self) -> None:
        """Check the maps file against its recorded checksum (reads the whole file)."""
        if file_sha256(self.path / _MAPS) != self.meta["maps_sha256"]:
            raise CacheError(
                f"perception cache {self.path / _MAPS} is corrupted (checksum mismatch); delete {self.path} "
                "and rebuild it"
            )

    # ------------------------------------------------------------- contents
    def boxes(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(boxes N×4, classes N, scores N) of frame ``i``."""
        a, b = self._t["box_offsets"][i], self._t["box_offsets"][i + 1]
        return self._t["boxes"][a:b], self._t["box_classes"][a:b], self._t["box_scores"][a:b]

    def lanes(self, i: int) -> list[np.ndarray]:
        """The lane polylines of frame ``i`` (each K×2, near to far)."""
        pts, p_off, l_off = self._t["lane_points"], self._t["lane_point_offsets"], self._t["lane_offsets"]
        return [pts[p_off[j] : p_off[j + 1]] for j in range(l_off[i], l_off[i + 1])]

    def all_boxes(self) -> list[list[tuple[float, float, float, float]]]:
        """Every frame's boxes as plain tuples (what the env's hot path iterates over)."""
        boxes, off = self._t["boxes"].astype(float), self._t["box_offsets"]
        return [[tuple(b) for b in boxes[off[i] : off[i + 1]].tolist()] for i in range(self.n_frames)]

    def lane_table(self, y_agent: float) -> LaneTable:
        """Lane quantities of every frame at row ``y_agent`` (stored ones when the row matches)."""
        lanes = [self.lanes(i) for i in range(self.n_frames)]
        table = lane_table(lanes, y_agent, self.w, theta_mode(self.meta["perception"]))
        if y_agent == float(self.meta["y_agent"]):
            d = self._t["lane_derived"]
            table.theta, table.left, table.right = d[:, 0].copy(), d[:, 1].copy(), d[:, 2].copy()
        return table

    @property
    def crop(self) -> list[int] | None:
        """The (x0, y0, x1, y1) box of each source frame that was perceived (None: all of it; see ``perception.crop``)."""
        crop = self.meta["video"].get("crop")
        return list(crop) if crop is not None else None

    @property
    def video_path(self) -> Path:
        """The video this cache's frames are read from: the one it was opened for, else the one it was built from."""
        return Path(self.meta["video"]["path"])

    def release(self, start: int, stop: int) -> None:
        """Drop frames [start, stop) of the maps from this process's resident memory.

        The pages stay in the OS page cache (re-reading them is a minor fault);
        the env calls this for the frames of a finished episode so that one env
        keeps only the chunk it plays resident.
        """
        mm = getattr(self.maps, "_mmap", None)
        if mm is None or stop <= start or not hasattr(mm, "madvise"):
            return
        frame = 2 * self.w * self.w
        lo = (start * frame) // mmap.PAGESIZE * mmap.PAGESIZE
        hi = min(stop * frame, self.n_frames * frame)
        if hi > lo:
            mm.madvise(mmap.MADV_DONTNEED, lo, hi - lo)


@dataclass
class CacheWriter:
    """Writes a perception cache one frame at a time, atomically.

    Use as a context manager: frames go to a temporary sibling directory, and
    :meth:`commit` (called on a clean exit) writes the tables and metadata and
    renames it into place. An exception inside the block removes everything,
    so no partial cache is ever left behind::

        with CacheWriter(path, w=224, video=video_meta, perception=config) as out:
            for frame in frames:
                out.add(frame)
    """

    path: Path
    w: int
    video: dict[str, Any]
    perception: dict[str, Any]
    y_agent: float | None = None
    stats: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        if self.y_agent is None:
            self.y_agent = mdp.agent_row(self.w, DEFAULT_AGENT_HEIGHT)
        self._tmp: Path | None = None
        self._maps_fh = None
        self._maps_hash = hashlib.sha256()
        self._n = 0
        self._boxes: list[np.ndarray] = []
        self._classes: list[np.ndarray] = []
        self._scores: list[np.ndarray] = []
        self._lanes: list[list[np.ndarray]] = []

    def __enter__(self) -> CacheWriter:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        sweep_stale(self.path.parent)  # what writers killed before their cleanup left
        self._tmp = make_scratch_dir(self.path.parent, self.path.name)
        self._maps_fh = open(self._tmp / _MAPS, "wb")
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()

    def add(self, frame: FramePerception) -> None:
        """Append one frame's perception (checked against the schema)."""
        w = self.w
        if frame.inv_depth.shape != (w, w) or frame.seg.shape != (w, w):
            raise ValueError(f"frame maps must be {w}×{w}, got {frame.inv_depth.shape} and {frame.seg.shape}")
        boxes = np.asarray(frame.boxes, np.float32).reshape(-1, 4)
        if not (len(boxes) == len(frame.classes) == len(frame.scores)):
            raise ValueError("boxes, classes and scores must have the same length")
        chunk = frame.maps().tobytes()
        self._maps_fh.write(chunk)
        self._maps_hash.update(chunk)
        self._boxes.append(boxes)
        self._classes.append(np.asarray(frame.classes, np.int16))
        self._scores.append(np.asarray(frame.scores, np.float32))
        self._lanes.append([np.asarray(lane, np.float32).reshape(-1, 2) for lane in frame.lanes])
        self._n += 1

    def commit(self) -> PerceptionCache:
        """Finish the cache and move it into place; returns it opened."""
        assert self._tmp is not None, "CacheWriter.commit outside its `with` block"
        try:
            self._maps_fh.close()
            if self._n == 0:
                raise CacheError(f"no frames were written for {self.path}; the video has no decodable frame")
            table = lane_table(self._lanes, self.y_agent, self.w, theta_mode(self.perception))
            flat_lanes = [lane for lanes in self._lanes for lane in lanes]
            np.savez(
                self._tmp / _TABLES,
                boxes=np.concatenate(self._boxes).astype(np.float32),
                box_classes=np.concatenate(self._classes),
                box_scores=np.concatenate(self._scores),
                box_offsets=np.cumsum([0] + [len(b) for b in self._boxes], dtype=np.int64),
                lane_points=(np.concatenate(flat_lanes) if flat_lanes else np.zeros((0, 2))).astype(np.float32),
                lane_point_offsets=np.cumsum([0] + [len(p) for p in flat_lanes], dtype=np.int64),
                lane_offsets=np.cumsum([0] + [len(ls) for ls in self._lanes], dtype=np.int64),
                lane_derived=np.stack([table.theta, table.left, table.right], axis=1),
            )
            frames_without_lanes = sum(1 for ls in self._lanes if not ls)
            meta = {
                "schema_version": SCHEMA_VERSION,
                "video": self.video,
                "perception": self.perception,
                "w": self.w,
                "y_agent": self.y_agent,
                "n_frames": self._n,
                "tables_sha256": file_sha256(self._tmp / _TABLES),
                "maps_sha256": self._maps_hash.hexdigest(),
                "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "stats": {"frames_without_lanes": frames_without_lanes, "boxes": int(sum(map(len, self._boxes))), **self.stats},
            }
            (self._tmp / _META).write_text(json.dumps(meta, indent=1, default=str))
            try:
                os.rename(self._tmp, self.path)
            except OSError:
                if not (self.path / _META).is_file():
                    raise
                shutil.rmtree(self._tmp)  # another process built the same cache first: keep theirs
            self._tmp = None
        except BaseException:
            self.abort()
            raise
        return PerceptionCache.open(self.path)

    def abort(self) -> None:
        """Remove the partial cache."""
        if self._maps_fh is not None and not self._maps_fh.closed:
            self._maps_fh.close()
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None


def iter_frames(cache: PerceptionCache) -> Iterator[FramePerception]:
    """Read a cache back frame by frame (for evaluation, overlays and tests)."""
    for i in range(cache.n_frames):
        boxes, classes, scores = cache.boxes(i)
        yield FramePerception(boxes, classes, scores, cache.lanes(i), np.asarray(cache.maps[i, 0]), np.asarray(cache.maps[i, 1]))
