"""How many frames an MP4 presents, read from its box tree (ISO-BMFF: .mp4, .mov, .m4v).

OpenCV's ``CAP_PROP_FRAME_COUNT`` is the number of *stored* samples of a video
track. A track with an edit list (``elst``) presents only part of them: the shared
``desert.mp4`` stores 675 frames and presents 627. :func:`presented_frames` reads
the sample table and the edit list of the first video track and counts the frames
a player (FFmpeg, hence OpenCV) actually outputs, so that a decoder that stops
short of that number can be told apart from a clip that is merely edited.

Standard library and numpy only; reads the ``moov`` box, never the media data.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from typing import BinaryIO

import numpy as np

#: Box types that may open a non-fragmented ISO-BMFF / QuickTime file.
_FIRST_BOXES = {b"ftyp", b"moov", b"mdat", b"free", b"skip", b"wide", b"pnot", b"uuid"}
#: The largest ``moov`` read into memory (sample tables of hours of video are a few MB).
_MAX_MOOV_BYTES = 256 * 2**20
#: The most samples counted (days of video); beyond it a file is taken for a malformed one.
_MAX_SAMPLES = 2**24


class _Unsupported(Exception):
    """The file is not an MP4 this reader understands (caught by :func:`presented_frames`)."""


@dataclass(frozen=True)
class _Edit:
    """One non-empty edit, in media (``mdhd``) ticks: presents samples with pts in [start, end)."""

    start: int
    end: int


def presented_frames(path: str | os.PathLike[str]) -> int | None:
    """Number of frames a player presents for the first video track of an MP4/MOV file.

    That is the number of samples whose presentation time (decode time from
    ``stts`` plus the ``ctts`` offset) falls inside the track's edit list
    (``elst``; empty edits skipped; all samples when there is no edit list).
    Use it as the exact frame count a decoder must reach; a shortfall means the
    file is truncated or corrupted.

    Returns ``None`` for anything it does not understand — not an MP4, a
    fragmented MP4 (``moof``/``mvex``), no video track, edits it cannot reduce to
    one range, a malformed box — so the caller can fall back to a heuristic.
    Raises only ``OSError`` when the file cannot be read.
    """
    with open(path, "rb") as fh:
        try:
            moov = _read_moov(fh, os.fstat(fh.fileno()).st_size)
            return _count_presented(moov)
        except (_Unsupported, struct.error, ValueError, IndexError, OverflowError):
            return None


# --- box walking -----------------------------------------------------------------------------


def _box_header(head: bytes, pos: int, end: int) -> tuple[bytes, int, int]:
    """(type, payload start, box end) of the box whose 16-byte-or-less header is ``head`` at ``pos``."""
    if len(head) < 8:
        raise _Unsupported("short box header")
    size, kind = struct.unpack(">I4s", head[:8])
    header = 8
    if size == 1:  # 64-bit size follows the type
        if len(head) < 16:
            raise _Unsupported("short 64-bit box header")
        size = struct.unpack(">Q", head[8:16])[0]
        header = 16
    elif size == 0:  # the box runs to the end of its parent (the file, at top level)
        size = end - pos
    if size < header:
        raise _Unsupported(f"box {kind!r} of size {size}")
    return kind, pos + header, pos + size


def _children(buf: bytes, start: int, end: int) -> Iterator[tuple[bytes, int, int]]:
    """Yield (type, payload start, payload end) of the boxes in ``buf[start:end]``."""
    pos = start
    while pos + 8 <= end:
        kind, payload, box_end = _box_header(buf[pos : pos + 16], pos, end)
        if box_end > end:
            raise _Unsupported(f"box {kind!r} overruns its parent")
        yield kind, payload, box_end
        pos = box_end


def _child(buf: bytes, start: int, end: int, kind: bytes) -> tuple[int, int] | None:
    """(payload start, end) of the first child box of type ``kind``, or None."""
    for k, payload, box_end in _children(buf, start, end):
        if k == kind:
            return payload, box_end
    return None


def _read_moov(fh: BinaryIO, file_size: int) -> bytes:
    """The whole ``moov`` box (header included) of a non-fragmented file, read from ``fh``.

    Walks the top-level boxes by their headers only. A box that runs past the end
    of the file (a truncated ``mdat``) ends the walk: a truncated file still has
    its sample table when ``moov`` comes first.
    """
    pos, moov = 0, None
    while pos + 8 <= file_size:
        fh.seek(pos)
        kind, _, box_end = _box_header(fh.read(16), pos, file_size)
        if pos == 0 and kind not in _FIRST_BOXES:
            raise _Unsupported("not an ISO-BMFF file")
        if kind == b"moof":
            raise _Unsupported("fragmented MP4")
        if kind == b"moov":
            if moov is not None:
                raise _Unsupported("two moov boxes")
            if box_end > file_size or box_end - pos > _MAX_MOOV_BYTES:
                raise _Unsupported("moov truncated or too large")
            fh.seek(pos)
            moov = fh.read(box_end - pos)
        pos = box_end
    if moov is None:
        raise _Unsupported("no moov box")
    return moov


# --- the video track ---------------------------------------------------------------------------


def _full_box(buf: bytes, start: int) -> tuple[int, int]:
    """(version, payload start after version and flags) of a full box."""
    return buf[start], start + 4


def _timescale(buf: bytes, start: int) -> int:
    """The timescale of an ``mvhd`` or ``mdhd`` payload (versions 0 and 1)."""
    version, p = _full_box(buf, start)
    offset = {0: 8, 1: 16}.get(version)
    if offset is None:
        raise _Unsupported(f"header version {version}")
    (scale,) = struct.unpack_from(">I", buf, p + offset)
    if scale == 0:
        raise _Unsupported("zero timescale")
    return scale


def _is_video(buf: bytes, mdia: tuple[int, int]) -> bool:
    """Whether the ``mdia`` box's handler (``hdlr``) is ``vide``."""
    hdlr = _child(buf, *mdia, b"hdlr")
    return hdlr is not None and buf[hdlr[0] + 8 : hdlr[0] + 12] == b"vide"


def _count_presented(moov: bytes) -> int:
    """Presented frames of the first video track in a complete ``moov`` box."""
    _, start, end = _box_header(moov[:16], 0, len(moov))
    if _child(moov, start, end, b"mvex") is not None:
        raise _Unsupported("fragmented MP4 (mvex)")
    mvhd = _child(moov, start, end, b"mvhd")
    if mvhd is None:
        raise _Unsupported("no mvhd")
    movie_scale = _timescale(moov, mvhd[0])
    for kind, t_start, t_end in _children(moov, start, end):
        if kind != b"trak":
            continue
        mdia = _child(moov, t_start, t_end, b"mdia")
        if mdia is None or not _is_video(moov, mdia):
            continue
        return _count_track(moov, (t_start, t_end), mdia, movie_scale)
    raise _Unsupported("no video track")


def _count_track(buf: bytes, trak: tuple[int, int], mdia: tuple[int, int], movie_scale: int) -> int:
    """Presented frames of one video track (``trak`` and its ``mdia`` payload ranges)."""
    mdhd = _child(buf, *mdia, b"mdhd")
    minf = _child(buf, *mdia, b"minf")
    stbl = _child(buf, *minf, b"stbl") if minf else None
    if mdhd is None or stbl is None:
        raise _Unsupported("incomplete video track")
    media_scale = _timescale(buf, mdhd[0])
    pts = _presentation_times(buf, stbl)
    edts = _child(buf, *trak, b"edts")
    elst = _child(buf, *edts, b"elst") if edts else None
    if elst is None:
        return int(len(pts))
    edit = _single_edit(buf, elst[0], movie_scale, media_scale)
    return int(np.count_nonzero((pts >= edit.start) & (pts < edit.end)))


# --- sample tables ------------------------------------------------------------------------------


def _table(buf: bytes, start: int, fmt: str) -> tuple[int, np.ndarray]:
    """(version, entries) of a full box holding ``entry_count`` then entries of struct ``fmt``."""
    version, p = _full_box(buf, start)
    (count,) = struct.unpack_from(">I", buf, p)
    dtype = np.dtype([(f"f{i}", f">{c}") for i, c in enumerate(fmt)])
    if p + 4 + count * dtype.itemsize > len(buf):
        raise _Unsupported("sample table overruns its box")
    return version, np.frombuffer(buf, dtype, count, p + 4)


def _sample_count(buf: bytes, stbl: tuple[int, int]) -> int:
    """Number of samples, from ``stsz`` (or the compact ``stz2``)."""
    for kind in (b"stsz", b"stz2"):
        box = _child(buf, *stbl, kind)
        if box is not None:
            _, p = _full_box(buf, box[0])
            return struct.unpack_from(">I", buf, p + 4)[0]
    raise _Unsupported("no sample size table")


def _presentation_times(buf: bytes, stbl: tuple[int, int]) -> np.ndarray:
    """Presentation time (media ticks) of every sample: decode time (``stts``) + ``ctts`` offset."""
    stts = _child(buf, *stbl, b"stts")
    if stts is None:
        raise _Unsupported("no stts")
    _, entries = _table(buf, stts[0], "II")
    counts, deltas = entries["f0"].astype(np.int64), entries["f1"].astype(np.int64)
    n = _sample_count(buf, stbl)
    if n > _MAX_SAMPLES:
        raise _Unsupported(f"{n} samples")
    if int(counts.sum()) != n:
        raise _Unsupported("stts and stsz disagree on the sample count")
    durations = np.repeat(deltas, counts)
    dts = np.concatenate(([0], np.cumsum(durations)[:-1])) if n else np.zeros(0, np.int64)
    ctts = _child(buf, *stbl, b"ctts")
    if ctts is None:
        return dts
    # Version 0 offsets are unsigned in the standard but signed in practice (FFmpeg reads both as signed).
    version, entries = _table(buf, ctts[0], "Ii")
    if version not in (0, 1):
        raise _Unsupported(f"ctts version {version}")
    counts, offsets = entries["f0"].astype(np.int64), entries["f1"].astype(np.int64)
    if int(counts.sum()) != n:
        raise _Unsupported("ctts and stsz disagree on the sample count")
    return dts + np.repeat(offsets, counts)


# --- edit list ------------------------------------------------------------------------------------


def _rescale(value: int, to_scale: int, from_scale: int) -> int:
    """``value · to_scale / from_scale`` rounded to nearest, halves away from zero (FFmpeg's av_rescale)."""
    return (value * to_scale + from_scale // 2) // from_scale


def _single_edit(buf: bytes, start: int, movie_scale: int, media_scale: int) -> _Edit:
    """The media range an edit list presents, when its non-empty edits reduce to one contiguous range."""
    version, p = _full_box(buf, start)
    fmt = {0: ">Iihh", 1: ">Qqhh"}.get(version)
    if fmt is None:
        raise _Unsupported(f"elst version {version}")
    (count,) = struct.unpack_from(">I", buf, p)
    edits: list[_Edit] = []
    for i in range(count):
        duration, media_time, rate, rate_fraction = struct.unpack_from(fmt, buf, p + 4 + i * struct.calcsize(fmt))
        if media_time == -1:  # an empty edit: a pause before (or between) presented media, no frames
            continue
        if media_time < 0 or duration == 0 or (rate, rate_fraction) != (1, 0):
            raise _Unsupported("edit with a negative media time, zero duration or a rate other than 1")
        edit = _Edit(media_time, media_time + _rescale(duration, media_scale, movie_scale))
        if edits and edits[-1].end == edit.start:  # contiguous with the previous edit: one range
            edits[-1] = _Edit(edits[-1].start, edit.end)
        else:
            edits.append(edit)
    if len(edits) != 1:
        raise _Unsupported(f"{len(edits)} separate edits")
    return edits[0]
