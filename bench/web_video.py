"""Writing videos that a browser plays, byte for byte the same on every run (for the HTML report).

:class:`~videodrive.envs.video_io.VideoWriter` writes OpenCV's ``mp4v`` (MPEG-4 Part 2), which no browser
decodes. :class:`WebVideoWriter` encodes through PyAV instead: H.264 (libx264, yuv420p) in MP4 where PyAV's
FFmpeg has the encoder, else VP9 (libvpx) in WebM — both play in Chromium, Firefox and Safari. The encoder
runs on one thread with fixed options (on a CPU with AVX-512, libx264's SIMD held to AVX2: :func:`x264_params`)
and the container gets no creation time, so the same frames give the same bytes on one machine (the committed
report regenerates byte-identically there).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from videodrive.envs.errors import VideoError


@dataclass(frozen=True)
class WebCodec:
    """An encoder a browser can play, with its container."""

    encoder: str  # PyAV/FFmpeg encoder name
    suffix: str  # file suffix, which names the container
    mime: str  # the <source type=...> a browser checks with canPlayType
    options: dict[str, str]  # encoder options: quality, speed, one thread (deterministic output)


#: The browser codecs, first choice first.
WEB_CODECS: tuple[WebCodec, ...] = (
    WebCodec("libx264", ".mp4", 'video/mp4; codecs="avc1.640028"',
             {"crf": "30", "preset": "medium", "threads": "1", "x264-params": "threads=1:lookahead-threads=1"}),
    WebCodec("libvpx-vp9", ".webm", 'video/webm; codecs="vp9"',
             {"crf": "36", "b": "0", "deadline": "good", "cpu-used": "4", "threads": "1", "row-mt": "0"}),
)


#: libx264's CPU flags up to AVX2, for a CPU with AVX-512 (see :func:`x264_params`). Every x86 CPU with AVX-512
#: has all of them.
X264_FLAGS_BELOW_AVX512 = "MMX2,SSE,SSE2,SSE2Fast,SSE3,SSSE3,SSE4.1,SSE4.2,LZCNT,AVX,FMA3,BMI1,BMI2,AVX2,Cache64"


def cpu_has_avx512(cpuinfo: str | os.PathLike[str] = "/proc/cpuinfo") -> bool:
    """Whether the CPU reports AVX-512 (``avx512f`` among ``/proc/cpuinfo``'s flags); False where there is no such file."""
    try:
        text = Path(cpuinfo).read_text()
    except OSError:
        return False
    return any(line.startswith("flags") and "avx512f" in line.split() for line in text.splitlines())


def x264_params(params: str, avx512: bool) -> str:
    """``params`` (libx264's ``x264-params``), on a CPU with AVX-512 with x264's SIMD held to AVX2.

    With its AVX-512 code, libx264 (PyAV 18.1.1's wheel) encoded the same frames into other bytes from call to call
    in one process on a real clip's replay, with one thread and every other option fixed: three replays, three
    hashes, while ``asm`` without AVX-512 gave one hash in four encodes (and so did ``asm=0``, 4× slower;
    docs/measurements.md#the-fast-paths). Elsewhere x264 picks its own code.
    """
    return f"{params}:asm={X264_FLAGS_BELOW_AVX512}" if avx512 else params


def web_codec() -> WebCodec:
    """The first of :data:`WEB_CODECS` that this PyAV can encode; :class:`VideoError` when none can."""
    import av  # deferred here and below (with cv2): start-up, paid only when a replay is written

    for codec in WEB_CODECS:
        try:
            av.codec.Codec(codec.encoder, "w")
        except (av.error.FFmpegError, ValueError):  # an unknown codec name is one of these, by PyAV version
            continue
        return codec
    raise VideoError(f"PyAV {av.__version__} has none of the encoders {[c.encoder for c in WEB_CODECS]}; install a "
                     "PyAV wheel built with libx264 or libvpx (`pip install --force-reinstall av`)")


class WebVideoWriter:
    """Writes RGB frames to ``<stem>.mp4`` (H.264) or ``<stem>.webm`` (VP9): see :func:`web_codec`.

    Use as a context manager; the file appears (renamed into place) only when the block ends without an error.
    ``size`` is (width, height), both even (yuv420p halves the chroma planes); frames of another size are resized.
    """

    def __init__(self, stem: str | os.PathLike[str], fps: int, size: tuple[int, int]):
        import av

        if size[0] % 2 or size[1] % 2:
            raise VideoError(f"a browser video needs an even width and height, not {size[0]}×{size[1]}")
        self.codec = web_codec()
        self.path = Path(stem).with_suffix(self.codec.suffix)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.stem}.tmp{self.codec.suffix}")
        self.size = size
        self.frames = 0
        # No creation_time is written unless set; +bitexact keeps the muxer from stamping anything variable.
        self._container = av.open(str(self._tmp), "w", format=self.codec.suffix[1:],
                                  container_options={"fflags": "+bitexact"})
        options = dict(self.codec.options)
        if "x264-params" in options:
            options["x264-params"] = x264_params(options["x264-params"], cpu_has_avx512())
        self._stream = self._container.add_stream(self.codec.encoder, rate=Fraction(int(fps), 1), options=options)
        self._stream.width, self._stream.height = size
        self._stream.pix_fmt = "yuv420p"
        self._stream.codec_context.thread_count = 1
        self._stream.codec_context.flags |= av.codec.context.Flags.bitexact

    @property
    def mime(self) -> str:
        return self.codec.mime

    def write(self, rgb: np.ndarray) -> None:
        """Append one RGB uint8 frame."""
        import av
        import cv2

        if rgb.shape[1::-1] != self.size:
            rgb = cv2.resize(rgb, self.size, interpolation=cv2.INTER_AREA)
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb, dtype=np.uint8), format="rgb24")
        frame.pts = self.frames
        self.frames += 1
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def __enter__(self) -> WebVideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                for packet in self._stream.encode(None):
                    self._container.mux(packet)
        finally:
            self._container.close()
        if exc_type is None and self.frames:
            os.replace(self._tmp, self.path)
        else:
            self._tmp.unlink(missing_ok=True)
            if exc_type is None:
                raise VideoError(f"no frame was written to {self.path}; a video needs at least one")
