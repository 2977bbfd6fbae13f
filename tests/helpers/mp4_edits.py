"""MP4s with edit lists, composition offsets and cut-off data, made from an mp4 that OpenCV writes.

An mp4 written by OpenCV (mp4v, ``moov`` after ``mdat``) is rebuilt with its ``moov`` first, and optionally
a ``ctts``, another edit list, a 64-bit or size-0 ``mdat`` header, or its last bytes cut off: the files whose
frame count and frames by index :mod:`videodrive.envs.video_io` must get right.
"""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np

SIZE = (96, 64)
CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts"}
#: A box as (type, payload bytes) or, for the container types, (type, list of child boxes).
Box = tuple[bytes, "bytes | list[Box]"]


def write_cv_mp4(path: Path, n: int, fourcc: str = "mp4v") -> Path:
    """An mp4 of ``n`` frames written by OpenCV, each a different grey with a moving square."""
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, SIZE)
    assert vw.isOpened()
    for i in range(n):
        frame = np.full((SIZE[1], SIZE[0], 3), (i * 4) % 256, np.uint8)
        frame[10:30, i % 60 : i % 60 + 20] = 255
        vw.write(frame)
    vw.release()
    return path


def decoded_count(path: Path) -> int:
    """Frames OpenCV decodes, reading to the end."""
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


# --- a small MP4 rewriter ---------------------------------------------------------------------


def parse(buf: bytes) -> list[Box]:
    """The boxes in ``buf`` (32-bit sizes only, as OpenCV writes them)."""
    boxes, pos = [], 0
    while pos < len(buf):
        size, kind = struct.unpack_from(">I4s", buf, pos)
        payload = buf[pos + 8 : pos + size]
        boxes.append((kind, parse(payload) if kind in CONTAINERS else payload))
        pos += size
    return boxes


def serialize(boxes: list[Box]) -> bytes:
    out = b""
    for kind, body in boxes:
        payload = serialize(body) if isinstance(body, list) else body
        out += struct.pack(">I4s", 8 + len(payload), kind) + payload
    return out


def child(boxes: list[Box], *path: bytes) -> list[Box]:
    """The children of the first box along ``path`` (e.g. trak, mdia, minf, stbl)."""
    for kind, body in boxes:
        if kind == path[0]:
            return body if len(path) == 1 else child(body, *path[1:])
    raise KeyError(path)


def elst(edits: list[tuple[int, int]], version: int = 0) -> bytes:
    """An ``elst`` payload of (segment_duration in movie ticks, media_time) edits, rate 1."""
    fmt = ">Iihh" if version == 0 else ">Qqhh"
    return struct.pack(">B3xI", version, len(edits)) + b"".join(struct.pack(fmt, d, t, 1, 0) for d, t in edits)


def ctts(offsets: list[int], version: int = 0) -> bytes:
    """A ``ctts`` payload giving every sample its own composition offset."""
    return struct.pack(">B3xI", version, len(offsets)) + b"".join(struct.pack(">Ii", 1, o) for o in offsets)


def timescales(path: Path) -> tuple[int, int, int, int]:
    """(movie timescale, media timescale, sample delta, sample count) of OpenCV's mp4 (one constant stts entry)."""
    moov = child(parse(path.read_bytes()), b"moov")
    mvhd = dict(moov)[b"mvhd"]
    stbl = child(moov, b"trak", b"mdia", b"minf", b"stbl")
    mdhd = dict(child(moov, b"trak", b"mdia"))[b"mdhd"]
    entries, count, delta = struct.unpack_from(">4xIII", dict(stbl)[b"stts"])
    assert entries == 1
    return struct.unpack_from(">12xI", mvhd)[0], struct.unpack_from(">12xI", mdhd)[0], delta, count


def rewrite(
    src: Path,
    dst: Path,
    *,
    edits: bytes | None = None,
    comp: bytes | None = None,
    mdat_header: str = "32",
    keep: int | None = None,
) -> Path:
    """Rebuild OpenCV's mp4 as ftyp, moov, mdat (``moov`` first, chunk offsets fixed).

    :param edits: an ``elst`` payload replacing the track's edit list (b"" removes the ``edts``).
    :param comp: a ``ctts`` payload added to the sample table.
    :param mdat_header: "32" (plain), "64" (size 1 and a 64-bit size) or "0" (size 0: to end of file).
    :param keep: keep only the samples before this one (the file is cut at its first byte).
    """
    top = parse(src.read_bytes())
    ftyp, mdat = dict(top)[b"ftyp"], dict(top)[b"mdat"]
    moov = child(top, b"moov")
    trak = child(moov, b"trak")
    if edits is not None:  # the edts goes right after the tkhd
        rest = [b for b in trak if b[0] != b"edts"]
        trak[:] = rest[:1] + ([(b"edts", [(b"elst", edits)])] if edits else []) + rest[1:]
    stbl = child(trak, b"mdia", b"minf", b"stbl")
    if comp is not None:
        stbl.insert(2, (b"ctts", comp))
    before_mdat = top[: next(i for i, (k, _) in enumerate(top) if k == b"mdat")]
    old_payload = len(serialize(before_mdat)) + 8
    header = {"32": 8, "64": 16, "0": 8}[mdat_header]
    new_payload = 8 + len(ftyp) + len(serialize([(b"moov", moov)])) + header
    i = next(i for i, (k, _) in enumerate(stbl) if k == b"stco")
    (n_chunks,) = struct.unpack_from(">4xI", stbl[i][1])
    offsets = np.frombuffer(stbl[i][1], ">u4", n_chunks, 8).astype(np.int64)
    stbl[i] = (b"stco", stbl[i][1][:8] + (offsets - old_payload + new_payload).astype(">u4").tobytes())
    if mdat_header == "32":
        mdat_box = struct.pack(">I4s", 8 + len(mdat), b"mdat") + mdat
    elif mdat_header == "64":
        mdat_box = struct.pack(">I4sQ", 1, b"mdat", 16 + len(mdat)) + mdat
    else:
        mdat_box = struct.pack(">I4s", 0, b"mdat") + mdat
    data = serialize([(b"ftyp", ftyp), (b"moov", moov)]) + mdat_box
    if keep is not None:  # OpenCV's samples lie back to back from the start of the mdat payload
        sizes = np.frombuffer(dict(stbl)[b"stsz"], ">u4", offset=12).astype(np.int64)
        assert offsets[0] == old_payload and sizes.sum() == len(mdat)
        data = data[: new_payload + int(sizes[:keep].sum())]
    dst.write_bytes(data)
    return dst
