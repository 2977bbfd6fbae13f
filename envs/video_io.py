"""Reading and writing video files, with clear errors for bad input.

Frames in order come from OpenCV (:func:`iter_frames`, what perception caches are built from); frames by
index, and the number of frames a file presents, from PyAV (:func:`scan_packets`, :class:`FrameReader`),
which demuxes any container FFmpeg reads (MP4/MOV, MKV, WebM, AVI, …) and decodes to an exact timestamp.
"""

from __future__ import annotations

import bisect
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np

from videodrive.envs.errors import VideoError, VideoNotFoundError


def _video_file(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path; raise a clear error if it is missing or not a file."""
    p = Path(path)
    if not p.exists():
        raise VideoNotFoundError(f"video {p} does not exist; check the path (or use 'synthetic:<scenario>')")
    if not p.is_file():
        raise VideoError(f"video {p} is not a file; give the path of a video file such as an .mp4")
    return p


def open_video(path: str | os.PathLike[str]) -> cv2.VideoCapture:
    """Open a video for reading; raise a clear error if it is missing or not a video."""
    p = _video_file(path)
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        cap.release()
        raise VideoError(
            f"{p} is not a readable video (OpenCV could not open it); check that it is a video file, "
            "or re-encode it, e.g. `ffmpeg -i IN -c:v libx264 OUT.mp4`"
        )
    return cap


def video_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Container facts of a video: fps, source width/height, frame count as the container states it."""
    cap = open_video(path)
    try:
        return {
            "fps": float(cap.get(cv2.CAP_PROP_FPS)) or 25.0,
            "source_size": [int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))],
            "container_frames": int(cap.get(cv2.CAP_PROP_FRAME_COUNT)),
        }
    finally:
        cap.release()


@dataclass(frozen=True)
class Packets:
    """The frames of a video's first video stream as its container lists them, read without decoding.

    ``pts[i]`` is the presentation timestamp (in the stream's time base) of frame ``i``: the packets not
    flagged as discard, in presentation order. An MP4 edit list flags the samples it trims (the shared
    desert.mp4 stores 675 frames and presents 627), and FFmpeg, so OpenCV, decodes only the others.
    """

    pts: tuple[int, ...]
    #: Packets without a timestamp (some AVI and raw streams): frames all the same, but not found by time.
    untimed: int
    #: pts of the keyframe packets (trimmed ones too), ascending: where a seek can start decoding.
    keyframes: tuple[int, ...]
    #: Presented frames the container's index lists whose data lies past the end of the file: a truncated
    #: file. MP4/MOV index every frame in their sample table; Matroska/WebM cues list keyframes only.
    missing: int
    #: The frame count the container states (stored frames: MP4's samples, AVI's header), 0 where it states none.
    stated: int
    #: Packets and index entries flagged as discard (an edit list's trimmed frames).
    discarded: int

    @property
    def presented(self) -> int:
        """The number of frames the file presents, which decoding it must reach.

        The frames there and those its index says are cut off; a container that states a frame count and trims
        none (no edit list: an AVI, most MP4s) presents all it states, which catches a file cut before its index.
        """
        counted = len(self.pts) + self.untimed + self.missing
        return counted if self.discarded else max(counted, self.stated)


def scan_packets(path: str | os.PathLike[str]) -> Packets:
    """Demux the first video stream of ``path`` without decoding (a few tens of ms for a minute of video).

    Raises :class:`VideoError` when the file is missing, PyAV cannot open it, or it has no video stream.
    """
    path = _video_file(path)
    try:
        container = av.open(str(path))
    except (av.FFmpegError, OSError) as exc:
        raise VideoError(f"{path} is not a readable video (PyAV: {exc}); check that it is a video file, "
                         "or re-encode it, e.g. `ffmpeg -i IN -c:v libx264 OUT.mp4`") from None
    with container:
        if not container.streams.video:
            raise VideoError(f"{path} has no video stream; give a video file")
        stream = container.streams.video[0]
        pts, keyframes, untimed, discarded = [], [], 0, 0
        for packet in container.demux(stream):
            if packet.size == 0:  # the end-of-stream packet carries no frame
                continue
            if packet.is_keyframe and packet.pts is not None:
                keyframes.append(packet.pts)
            if packet.is_discard:
                discarded += 1
            elif packet.pts is None:
                untimed += 1
            else:
                pts.append(packet.pts)
        size = os.path.getsize(path)
        index = stream.index_entries
        missing = sum(1 for e in index if not e.is_discard and e.pos + e.size > size)
        discarded = max(discarded, sum(1 for e in index if e.is_discard))
        stated = int(stream.frames or 0)
    return Packets(tuple(sorted(pts)), untimed, tuple(sorted(keyframes)), missing, stated, discarded)


def presented_frames(path: str | os.PathLike[str]) -> int:
    """The number of frames ``path`` presents (:attr:`Packets.presented`): what decoding it must reach."""
    return scan_packets(path).presented


def iter_frames(path: str | os.PathLike[str]) -> Iterator[np.ndarray]:
    """Yield every frame of a video (BGR uint8 at the source size), in order.

    Raises :class:`VideoError` when the video has no decodable frame at all, and
    when decoding stops before the end (a video that fails part-way, or a file
    cut short), naming the frame. The end is the number of frames the file
    presents (:func:`presented_frames`), so any shortfall counts.
    """
    cap = open_video(path)
    n = 0
    try:
        presented = presented_frames(path)
        while True:
            ok, frame = cap.read()
            if not ok or frame is None:
                break
            n += 1
            yield frame
    finally:
        cap.release()
    if n == 0:
        raise VideoError(f"video {path} has no decodable frames (zero-frame or empty video); give a video with frames")
    if n < presented:
        raise VideoError(
            f"video {path} failed to decode at frame {n} of the {presented} it presents (by its container's "
            "packets and index); the file is truncated or corrupted: re-encode or re-download it"
        )


def resize_square(frame: np.ndarray, w: int) -> np.ndarray:
    """Resize a frame to the w×w working frame (the paper squashes the aspect ratio)."""
    return cv2.resize(frame, (w, w), interpolation=cv2.INTER_AREA)


class FrameReader:
    """Random access to the frames of a video, resized to w×w (for rendering), decoded by PyAV.

    ``read(i)`` is exactly frame ``i`` of :func:`iter_frames` (cropped, resized, RGB): it decodes to the
    timestamp of the ``i``-th presented packet (:class:`Packets`), rather than asking OpenCV for a frame
    number (``CAP_PROP_POS_FRAMES``: a time it estimates from the frame rate, which a variable rate or an edit
    list's trimmed frames can put off). Reading forward keeps decoding; it seeks (to the keyframe at or before the frame)
    only when asked for an earlier frame, or for one past the next keyframe.
    """

    def __init__(self, path: str | os.PathLike[str], w: int, crop: Sequence[int] | None = None):
        """``crop``: the (x0, y0, x1, y1) box of each source frame to show (a cache's ``crop``), None for all of it."""
        self.path, self.w, self.crop = Path(path), w, crop
        self._packets: Packets | None = None
        self._index: dict[int, int] = {}  # pts -> frame index
        self._container: Any = None
        self._frames: Iterator[Any] | None = None  # the decoder's frames from the last seek on
        self._pos = -1  # index of the frame the decoder gave last, -1 before any
        self._last: tuple[int, np.ndarray] | None = None

    @property
    def n_frames(self) -> int:
        """The number of frames the video presents (those that can be read)."""
        return len(self._open().pts)

    def read(self, index: int) -> np.ndarray:
        """The frame ``index`` as RGB uint8 (w, w, 3)."""
        if self._last is not None and self._last[0] == index:
            return self._last[1]
        packets = self._open()
        if not 0 <= index < len(packets.pts):
            raise VideoError(f"video {self.path} has no frame {index}: it presents {len(packets.pts)} (0 to {len(packets.pts) - 1})")
        try:
            frame = self._decode_to(index, seek=self._must_seek(index))
            if frame is None:  # the seek landed past it (a keyframe index that disagrees): decode from the start
                frame = self._decode_to(index, seek=True, start=True)
        except av.FFmpegError as exc:
            self.close()
            raise VideoError(f"video {self.path} could not be decoded at frame {index} (PyAV: {exc})") from None
        if frame is None:
            raise VideoError(f"video {self.path} could not be decoded at frame {index}")
        bgr = frame.to_ndarray(format="bgr24")
        if self.crop is not None:
            x0, y0, x1, y1 = self.crop
            bgr = bgr[y0:y1, x0:x1]
        rgb = cv2.cvtColor(resize_square(bgr, self.w), cv2.COLOR_BGR2RGB)
        self._last = (index, rgb)
        return rgb

    def close(self) -> None:
        if self._container is not None:
            self._container.close()
            self._container, self._frames, self._pos = None, None, -1

    # ------------------------------------------------------------- helpers
    def _open(self) -> Packets:
        if self._packets is None:
            self._packets = scan_packets(self.path)
            if self._packets.untimed or len(set(self._packets.pts)) != len(self._packets.pts):
                raise VideoError(f"video {self.path} has frames without distinct timestamps, so they cannot be "
                                 "read by index; re-encode it, e.g. `ffmpeg -i IN -c:v libx264 OUT.mp4`")
            self._index = {t: i for i, t in enumerate(self._packets.pts)}
        if self._container is None:
            self._container = av.open(str(self.path))
            self._container.streams.video[0].thread_type = "AUTO"
        return self._packets

    def _must_seek(self, index: int) -> bool:
        """Whether seeking beats decoding on: nothing decoded yet, the frame is behind, or a keyframe lies between."""
        if self._frames is None or index <= self._pos:
            return True
        pts, keys = self._packets.pts, self._packets.keyframes
        return bisect.bisect_right(keys, pts[index]) > bisect.bisect_right(keys, pts[self._pos])

    def _decode_to(self, index: int, *, seek: bool, start: bool = False) -> Any:
        """Decode on to frame ``index`` (after a seek to its keyframe, or to the first, when asked).

        Returns the decoded frame, or None when the decoder passed it without giving it.
        """
        stream = self._container.streams.video[0]
        if seek:
            keys, pts = self._packets.keyframes, self._packets.pts
            target = (keys[0] if keys else pts[0]) if start else pts[index]
            self._container.seek(target, stream=stream, backward=True, any_frame=False)
            self._frames, self._pos = self._container.decode(stream), -1
        for frame in self._frames:
            i = self._index.get(frame.pts)
            if i is None:  # a frame an edit list trims
                continue
            self._pos = i
            if i == index:
                return frame
            if i > index:
                return None
        self._frames = None
        return None


class VideoWriter:
    """Writes RGB frames to an mp4 (OpenCV's mp4v codec); removes the file if writing fails."""

    def __init__(self, path: str | os.PathLike[str], fps: float, size: tuple[int, int]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix or '.mp4'}")
        self._vw = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not self._vw.isOpened():
            raise VideoError(f"cannot write video {self.path}; check that its folder is writable")
        self.size = size

    def write(self, rgb: np.ndarray) -> None:
        if rgb.shape[1::-1] != self.size:
            rgb = cv2.resize(rgb, self.size, interpolation=cv2.INTER_NEAREST)
        self._vw.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._vw.release()
        if exc_type is None:
            os.replace(self._tmp, self.path)
        else:
            self._tmp.unlink(missing_ok=True)
