"""Spreading the per-frame perception of one video over worker processes.

The calling process decodes the video (one decode, exact frame numbering
whatever the container), crops each frame and hands it to a
:class:`concurrent.futures.ProcessPoolExecutor` of ``n - 1`` spawned workers
(spawned, not forked: OpenCV and onnxruntime threads may already exist), each
with its own backends, one inference thread and OpenCV on one thread. At
most ``_AHEAD`` frames per worker are in flight (a bounded window: memory
stays flat however long the video); while the workers are all busy the
calling process perceives the next frame itself, so the load balances
itself and the caller works too. Results come back in frame order.

Nothing can hang: a worker's exception, a result that fails to pickle, or a
worker that dies (killed, out of memory) fails its future, and
:meth:`WorkerPool.results` raises one error naming the frame — the worker's
own traceback is its ``__cause__``.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
from collections import deque
from collections.abc import Iterator, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

import numpy as np

from videodrive.envs import video_io
from videodrive.envs.errors import VideoDriveError
from videodrive.envs.orphans import die_with_parent
from videodrive.envs.perception.base import Backends, Detections
from videodrive.envs.perception.crop import apply_crop

#: Frames in flight per worker process (the bounded window).
_AHEAD = 4


class PerceptionWorkerError(VideoDriveError, RuntimeError):
    """A perception worker failed on a frame (its exception, an unpicklable result, or the worker died)."""


@dataclass
class FrameResult:
    """The per-frame (stateless) perception of one frame, before the sequential stage."""

    index: int
    detections: Detections
    lanes: list[np.ndarray]
    depth_estimate: np.ndarray | None


def perceive(backends: Backends, index: int, frame: np.ndarray, crop: Any = None) -> FrameResult:
    """Run the per-frame part of the three backends on one decoded source frame, inside its ``crop`` box (None: all of it)."""
    frame = apply_crop(frame, crop)
    return FrameResult(index, backends.objects.detect(frame), backends.lanes.find(frame), backends.depth.estimate(frame))


#: The backends of a worker process, built once by :func:`_init_worker`.
_WORKER_BACKENDS: Backends | None = None


def _init_worker(config: Mapping[str, Any], w: int, info: Mapping[str, Any], modules: tuple[str, ...], parent: int) -> None:
    """Initializer of a spawned worker: end with the parent, one thread, import the backends' modules, build them."""
    global _WORKER_BACKENDS
    die_with_parent(parent)
    import cv2

    cv2.setNumThreads(1)
    for name in modules:  # a backend registered outside videodrive must be registered here too
        importlib.import_module(name)
    backends = Backends.build(config, w)
    for b in (backends.objects, backends.lanes, backends.depth):
        b.prepare(info)
    _WORKER_BACKENDS = backends


def _perceive_in_worker(index: int, frame: np.ndarray) -> FrameResult:
    """The task a worker runs: one (already cropped) frame."""
    assert _WORKER_BACKENDS is not None, "perception worker used before its initializer ran"
    return perceive(_WORKER_BACKENDS, index, frame)


def backend_modules(backends: Backends) -> tuple[str, ...]:
    """The modules defining the backends' classes (imported by each worker before it builds them)."""
    return tuple(sorted({type(b).__module__ for b in (backends.objects, backends.lanes, backends.depth)}))


class WorkerPool:
    """``n - 1`` spawned workers plus the calling process, sharing one video's frames.

    Iterate :meth:`results` to get every frame's :class:`FrameResult` in frame
    order. Errors in a worker are raised in the caller (see the module text);
    on any exit the workers are stopped.
    """

    def __init__(self, video: str, config: Mapping[str, Any], w: int, backends: Backends, info: Mapping[str, Any], n: int):
        self.video, self.config, self.w, self.backends, self.info = video, dict(config), w, backends, dict(info)
        self.n = max(1, int(n))

    def results(self) -> Iterator[FrameResult]:
        """Every frame's per-frame result, in order."""
        crop = self.info.get("crop")
        if self.n == 1:
            for i, frame in enumerate(video_io.iter_frames(self.video)):
                yield perceive(self.backends, i, frame, crop)
            return
        pool = ProcessPoolExecutor(
            max_workers=self.n - 1, mp_context=mp.get_context("spawn"), initializer=_init_worker,
            initargs=(self.config, self.w, self.info, backend_modules(self.backends), os.getpid()),
        )
        window = (self.n - 1) * _AHEAD
        ahead: deque[tuple[int, Future[FrameResult] | FrameResult]] = deque()  # in frame order
        try:
            for i, frame in enumerate(video_io.iter_frames(self.video)):
                if sum(isinstance(r, Future) and not r.done() for _, r in ahead) >= window:
                    ahead.append((i, perceive(self.backends, i, frame, crop)))  # the workers are busy: do this one here
                else:
                    ahead.append((i, pool.submit(_perceive_in_worker, i, apply_crop(frame, crop))))
                while ahead and (len(ahead) > window or _ready(ahead[0][1])):
                    yield _value(*ahead.popleft())
            while ahead:
                yield _value(*ahead.popleft())
        finally:
            pool.shutdown(wait=True, cancel_futures=True)


def _ready(result: Future[FrameResult] | FrameResult) -> bool:
    return not isinstance(result, Future) or result.done()


def _value(index: int, result: Future[FrameResult] | FrameResult) -> FrameResult:
    """The frame's result, waiting for its worker; a worker's failure as one :class:`PerceptionWorkerError` (a VideoDriveError as it is)."""
    if not isinstance(result, Future):
        return result
    try:
        return result.result()
    except VideoDriveError:
        raise
    except BrokenProcessPool as exc:
        raise PerceptionWorkerError(
            f"a perception worker died on frame {index} ({exc}); rerun with --workers 1 to see the error in this process"
        ) from exc
    except Exception as exc:
        raise PerceptionWorkerError(f"a perception worker failed on frame {index}: {type(exc).__name__}: {exc}") from exc
