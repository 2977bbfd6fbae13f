"""The perception backend interface: one small class per backend, and the config that names them.

A perception config is a JSON-able dict with three entries, one per kind of
backend, and optionally ``"crop"`` (``"auto"``, ``"none"`` or ``"x0,y0,x1,y1"``:
what of the source frame the backends see, :mod:`~videodrive.envs.perception.crop`);
each backend value is a backend name or ``{"name": ..., **options}``::

    {"objects": "none" | {"name": "yolo", "model": "det.onnx", "score": 0.4},
     "lanes":   "none" | "hough" | {"name": "twinlitenet", "model": "tln.onnx"},
     "depth":   "none" | "ground-plane" | {"name": "onnx", "model": "depth.onnx"}}

A backend is one class registered with :func:`register` under its ``kind`` and
``name``. Its work is split in two, so that frames can be spread over worker
processes while state that runs along the video stays in order:

* a per-frame part (``detect`` / ``find`` / ``estimate``), stateless, run in
  the worker processes on the decoded source frame (BGR uint8, source size);
* a sequential part (``track`` for objects and lanes, ``inverse_depth`` for depth), run in
  the main process on the per-frame results in frame order (temporal
  smoothing, the ground-plane horizon, ...).

All coordinates a backend returns are in the w×w working frame
(``docs/design.md#coordinates``). :func:`canonical_perception` fills in every default,
resolves model paths and fingerprints the model files, so that the cache key
(:func:`videodrive.envs.cache.cache_path`) changes whenever the result would.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, TypeVar

import numpy as np

from videodrive.envs.errors import ConfigError, ModelError

#: The three kinds of backend, the keys of a perception config.
KINDS: tuple[str, ...] = ("objects", "lanes", "depth")
#: The crop of the source frames when a config does not give one (:mod:`~videodrive.envs.perception.crop`).
DEFAULT_CROP = "auto"


@dataclass
class Detections:
    """What an object backend found in one frame, in the w×w working frame.

    ``boxes`` N×4 float32 (x1, y1, x2, y2), ``classes`` N COCO ids (int16),
    ``scores`` N float32; ``masks`` optionally N boolean w×w instance masks
    (None: the filled boxes are the masks).
    """

    boxes: np.ndarray
    classes: np.ndarray
    scores: np.ndarray
    masks: np.ndarray | None = None

    @classmethod
    def empty(cls) -> Detections:
        """No object found."""
        return cls(np.zeros((0, 4), np.float32), np.zeros(0, np.int16), np.zeros(0, np.float32))

    def __len__(self) -> int:
        return len(self.boxes)


class Backend:
    """Base of every backend: a name, its options with their defaults, and the model files it reads.

    Subclasses set ``kind``, ``name``, ``defaults`` (every option and its
    default value) and ``model_options`` (the options that are model file
    paths). ``version`` is part of the cache key: bump it when a change to the
    algorithm changes its output.
    """

    kind: ClassVar[str] = ""
    name: ClassVar[str] = "none"
    version: ClassVar[int] = 0
    defaults: ClassVar[dict[str, Any]] = {}
    model_options: ClassVar[tuple[str, ...]] = ()
    #: Options added after a version, each with the value that records made before it (a cache's ``meta.json``, a
    #: run's ``config.json``) had: a record that lacks one was made with that value (the store's provenance check
    #: reads it so). The canonical options always hold every option, so canonical options are canonical again.
    added_options: ClassVar[dict[str, Any]] = {}
    #: Short text for ``--help`` and the docs.
    summary: ClassVar[str] = "nothing: every frame takes the paper's fallbacks"

    def __init__(self, w: int, **options: Any):
        self.w = w
        self.options = {**self.defaults, **options}

    def prepare(self, video_info: Mapping[str, Any]) -> None:
        """Called once before a video's frames, with its :func:`~videodrive.envs.video_io.video_info`."""

    @classmethod
    def canonical_options(cls, options: Mapping[str, Any]) -> dict[str, Any]:
        """Every option with its default filled in, model paths absolute and fingerprinted.

        Raises :class:`ConfigError` for an unknown option or a missing
        required one (default ``None`` in ``model_options``), and
        :class:`ModelError` for a model file that does not exist.
        """
        derived = {f"{k}_sha256" for k in cls.model_options} | {"version"}
        unknown = sorted(set(options) - set(cls.defaults) - derived)
        if unknown:
            raise ConfigError(
                f"unknown option(s) {unknown} for the {cls.kind} backend {cls.name!r}; "
                f"valid options are {sorted(cls.defaults)}"
            )
        out = {**cls.defaults, **{k: v for k, v in options.items() if k not in derived}}
        for key in cls.model_options:
            if out.get(key) is None:
                raise ConfigError(
                    f"the {cls.kind} backend {cls.name!r} needs a model file: give it as option {key!r} "
                    f"(e.g. {{'name': {cls.name!r}, {key!r}: 'path/to/model.onnx'}})"
                )
            path = Path(os.path.expanduser(str(out[key]))).resolve()
            if not path.is_file():
                raise ModelError(f"{cls.kind} model file {path} does not exist; give the path of an .onnx file")
            out[key] = str(path)
            out[f"{key}_sha256"] = _file_sha256(path)
        if cls.version:
            out["version"] = cls.version
        return out


class ObjectBackend(Backend):
    """Finds obstacles in a frame (per frame, in the workers) and follows them over time (in frame order)."""

    kind = "objects"

    def detect(self, frame: np.ndarray) -> Detections:
        """The road users in ``frame`` (BGR uint8 at the source size), boxes at w×w."""
        return Detections.empty()

    def track(self, detections: Detections) -> Detections:
        """The detections of the next frame in order, after association over time (main process; default: as found)."""
        return detections


class LaneBackend(Backend):
    """Finds lane lines: polylines of K×2 (x, y) points at w×w, ordered near to far (y descending)."""

    kind = "lanes"

    def find(self, frame: np.ndarray) -> list[np.ndarray]:
        """The lane polylines of one frame (per frame, in the workers)."""
        return []

    def track(self, lanes: list[np.ndarray]) -> list[np.ndarray]:
        """The lanes of the next frame in order, after temporal filtering (main process; default: as found)."""
        return lanes


class DepthBackend(Backend):
    """Estimates depth; the cache stores the normalised inverse depth, w×w uint8 (near = bright)."""

    kind = "depth"

    def estimate(self, frame: np.ndarray) -> np.ndarray | None:
        """Per-frame part (workers): whatever :meth:`inverse_depth` needs from the pixels, or None."""
        return None

    def inverse_depth(self, estimate: np.ndarray | None, lanes: list[np.ndarray], detections: Detections) -> np.ndarray:
        """Sequential part (main process, frame order): the w×w uint8 normalised inverse depth."""
        return np.zeros((self.w, self.w), np.uint8)


B = TypeVar("B", bound=type[Backend])

OBJECT_BACKENDS: dict[str, type[ObjectBackend]] = {"none": ObjectBackend}
LANE_BACKENDS: dict[str, type[LaneBackend]] = {"none": LaneBackend}
DEPTH_BACKENDS: dict[str, type[DepthBackend]] = {"none": DepthBackend}
REGISTRIES: dict[str, dict[str, type[Backend]]] = {
    "objects": OBJECT_BACKENDS,  # type: ignore[dict-item]
    "lanes": LANE_BACKENDS,  # type: ignore[dict-item]
    "depth": DEPTH_BACKENDS,  # type: ignore[dict-item]
}

#: Nothing perceived: every frame takes the paper's fallbacks.
NULL_PERCEPTION: dict[str, Any] = {"objects": "none", "lanes": "none", "depth": "none"}

#: What the env builds for a video that has no cache yet: the backends that need no model file
#: (Canny + Hough lanes, the ground-plane depth prior); no objects, since a detector is a file the user gives.
MODEL_FREE_PERCEPTION: dict[str, Any] = {"objects": "none", "lanes": "hough", "depth": "ground-plane"}


def register(cls: B) -> B:
    """Class decorator: make a backend available under its ``kind`` and ``name``."""
    REGISTRIES[cls.kind][cls.name] = cls  # type: ignore[assignment]
    return cls


def split_spec(kind: str, spec: Any) -> tuple[type[Backend], dict[str, Any]]:
    """(backend class, options) of one entry of a perception config; ConfigError if unknown."""
    registry = REGISTRIES[kind]
    if isinstance(spec, str):
        name, options = spec, {}
    elif isinstance(spec, Mapping) and isinstance(spec.get("name"), str):
        name, options = spec["name"], {k: v for k, v in spec.items() if k != "name"}
    else:
        raise ConfigError(
            f"perception {kind!r} must be a backend name or a dict with a 'name' key, got {spec!r}; "
            f"backends: {sorted(registry)}"
        )
    if name not in registry:
        raise ConfigError(f"unknown {kind} backend {name!r}; choose one of {sorted(registry)}")
    return registry[name], options


def canonical_perception(perception: Mapping[str, Any]) -> dict[str, Any]:
    """The canonical form of a perception config: the cache key of what it computes.

    Missing kinds are ``"none"``; a backend with no options stays a bare name
    (so :data:`NULL_PERCEPTION` is its own canonical form); otherwise
    ``{"name": ..., **every option}`` with model paths absolute and their
    sha256 added. Raises :class:`ConfigError` for unknown keys or backends.
    """
    if not isinstance(perception, Mapping):
        raise ConfigError(f"a perception config must be a dict with keys {list(KINDS)}, got {perception!r}")
    unknown = sorted(set(perception) - set(KINDS) - {"crop"})
    if unknown:
        raise ConfigError(f"unknown perception keys {unknown}; valid keys are {sorted([*KINDS, 'crop'])}")
    out: dict[str, Any] = {}
    for kind in KINDS:
        cls, options = split_spec(kind, perception.get(kind, "none"))
        full = cls.canonical_options(options)
        out[kind] = {"name": cls.name, **full} if full else cls.name
    if any(out[kind] != "none" for kind in KINDS):  # nothing perceived: no crop to speak of
        from videodrive.envs.perception.crop import parse_crop

        crop = parse_crop(perception.get("crop", DEFAULT_CROP))
        out["crop"] = crop if isinstance(crop, str) else list(crop)
    return out


def make_backend(kind: str, spec: Any, w: int) -> Backend:
    """Instantiate the backend of one (canonical or not) config entry at frame size ``w``."""
    cls, options = split_spec(kind, spec)
    full = cls.canonical_options(options)
    derived = {f"{k}_sha256" for k in cls.model_options} | {"version"}
    return cls(w, **{k: v for k, v in full.items() if k not in derived})


@dataclass
class Backends:
    """The three backends of one perception config, built at one frame size."""

    objects: ObjectBackend
    lanes: LaneBackend
    depth: DepthBackend
    config: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def build(cls, perception: Mapping[str, Any], w: int) -> Backends:
        """Validate ``perception`` and build its backends (model files are loaded and checked here)."""
        config = canonical_perception(perception)
        return cls(
            make_backend("objects", config["objects"], w),  # type: ignore[arg-type]
            make_backend("lanes", config["lanes"], w),  # type: ignore[arg-type]
            make_backend("depth", config["depth"], w),  # type: ignore[arg-type]
            config,
        )


_SHA_MEMO: dict[tuple[str, int, int], str] = {}


def _file_sha256(path: Path) -> str:
    """sha256 of a model file, memoised on (path, size, mtime) for repeated config checks."""
    from videodrive.envs.cache import file_sha256

    st = path.stat()
    key = (str(path), st.st_size, st.st_mtime_ns)
    if key not in _SHA_MEMO:
        _SHA_MEMO[key] = file_sha256(path)
    return _SHA_MEMO[key]
