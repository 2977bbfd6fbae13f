"""Frame counts read from the MP4 box tree, checked against what OpenCV decodes.

The edited MP4s are made here: an mp4 written by OpenCV (mp4v, ``moov`` after
``mdat``) is rebuilt with its ``moov`` first, and optionally a ``ctts``, another
edit list, a 64-bit or size-0 ``mdat`` header, or its last bytes cut off.
"""

from __future__ import annotations

import struct
from pathlib import Path

import cv2
import numpy as np
import pytest

from videodrive.envs.errors import VideoError
from videodrive.envs.mp4_boxes import presented_frames
from videodrive.envs.video_io import iter_frames, video_info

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


@pytest.fixture
def cv_mp4(tmp_path) -> Path:
    """A 60-frame mp4 written by OpenCV (25 fps: movie timescale 1000, media timescale 12800, 512 ticks a frame)."""
    return write_cv_mp4(tmp_path / "cv.mp4", 60)


# --- (a) files as OpenCV and the project write them ---------------------------------------------


@pytest.mark.parametrize("suffix", [".mp4", ".mov", ".m4v"])
@pytest.mark.parametrize("n", [1, 37])
def test_counts_the_frames_opencv_wrote(tmp_path, suffix, n):
    video = write_cv_mp4(tmp_path / f"clip{suffix}", n)
    assert presented_frames(video) == n
    assert decoded_count(video) == n


def test_counts_the_frames_of_the_project_video_writer(tmp_path):
    from videodrive.envs.video_io import VideoWriter

    with VideoWriter(tmp_path / "toy.mp4", 25.0, (64, 48)) as vw:
        for i in range(23):
            vw.write(np.full((48, 64, 3), i * 10, np.uint8))
    assert presented_frames(tmp_path / "toy.mp4") == 23
    assert len(list(iter_frames(tmp_path / "toy.mp4"))) == 23


# --- box layouts and edit lists, checked against OpenCV -------------------------------------------


def frames_of(n: int, delta: int = 512) -> int:
    """Duration of ``n`` frames in movie ticks (1000 a second) for OpenCV's 25 fps mp4."""
    return n * delta * 1000 // 12800


VARIANTS = {
    # name: (rewrite arguments, frames presented)
    "moov first": ({}, 60),
    "no edit list": ({"edits": b""}, 60),
    "64-bit mdat size": ({"mdat_header": "64"}, 60),
    "mdat size 0": ({"mdat_header": "0"}, 60),
    "edit trims 5 + 7": ({"edits": elst([(frames_of(48), 5 * 512)])}, 48),
    "edit v1 trims 5 + 7": ({"edits": elst([(frames_of(48), 5 * 512)], version=1)}, 48),
    "edit starts mid-frame": ({"edits": elst([(frames_of(48), 5 * 512 - 256)])}, 48),
    "empty edit, then edit": ({"edits": elst([(frames_of(3), -1), (frames_of(48), 5 * 512)])}, 48),
    "two contiguous edits": ({"edits": elst([(frames_of(10), 5 * 512), (frames_of(20), 15 * 512)])}, 30),
    "ctts v0 + edit": ({"comp": ctts([2 * 512] * 60), "edits": elst([(frames_of(50), 6 * 512)])}, 50),
    "negative ctts v1 + edit": ({"comp": ctts([-512] * 60, version=1), "edits": elst([(frames_of(50), 3 * 512)])}, 50),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_presented_frames_match_what_opencv_decodes(cv_mp4, tmp_path, name):
    assert timescales(cv_mp4) == (1000, 12800, 512, 60)
    kwargs, expected = VARIANTS[name]
    video = rewrite(cv_mp4, tmp_path / "v.mp4", **kwargs)
    assert presented_frames(video) == expected
    assert decoded_count(video) == expected
    assert len(list(iter_frames(video))) == expected


def test_an_edited_mp4_decodes_without_error_though_it_announces_many_more_frames(cv_mp4, tmp_path):
    # 48 of 60 frames presented: beyond the 10 % the fallback rule tolerates, yet the file is whole.
    video = rewrite(cv_mp4, tmp_path / "edited.mp4", edits=elst([(frames_of(48), 5 * 512)]))
    assert video_info(video)["container_frames"] == 60
    assert len(list(iter_frames(video))) == 48


# --- (b) truncated files -------------------------------------------------------------------------


def test_truncation_in_the_last_10_percent_names_the_first_missing_frame(cv_mp4, tmp_path):
    video = rewrite(cv_mp4, tmp_path / "cut.mp4", keep=57)
    assert presented_frames(video) == 60 == video_info(video)["container_frames"]
    assert decoded_count(video) == 57  # 3 short: within the 10 % (6 frames) the fallback rule forgives
    with pytest.raises(VideoError, match=r"failed to decode at frame 57 of the 60 it presents .*truncated"):
        list(iter_frames(video))


def test_truncation_of_an_edited_mp4_counts_against_the_presented_frames(cv_mp4, tmp_path):
    # The edit presents samples 5..52; the file keeps samples 0..51, so 47 of the 48 decode.
    video = rewrite(cv_mp4, tmp_path / "cut.mp4", edits=elst([(frames_of(48), 5 * 512)]), keep=52)
    assert presented_frames(video) == 48
    assert decoded_count(video) == 47
    with pytest.raises(VideoError, match=r"failed to decode at frame 47 of the 48 it presents"):
        list(iter_frames(video))


def test_one_missing_frame_is_caught(cv_mp4, tmp_path):
    video = rewrite(cv_mp4, tmp_path / "cut.mp4", keep=59)
    frames = []
    with pytest.raises(VideoError, match=r"failed to decode at frame 59 of the 60"):
        for f in iter_frames(video):
            frames.append(f)
    assert len(frames) == 59


# --- (c) the shared clips --------------------------------------------------------------------------

#: clip: (frames the container announces, frames presented and decoded)
SHARED_CLIPS = {
    "desert": (675, 627),
    "night": (1118, 1079),
    "solidWhiteRight": (221, 221),
    "udacity_test_video": (38, 38),
}


@pytest.mark.shared
@pytest.mark.parametrize("clip", list(SHARED_CLIPS))
def test_shared_clips_present_exactly_what_opencv_decodes(shared_data, clip):
    video = shared_data / "videos" / f"{clip}.mp4"
    announced, presented = SHARED_CLIPS[clip]
    assert video_info(video)["container_frames"] == announced
    assert presented_frames(video) == presented
    assert decoded_count(video) == presented


# --- (d) files it does not understand ---------------------------------------------------------------


def test_non_mp4_files_give_none(tmp_path):
    avi = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(avi), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, SIZE)
    for _ in range(5):
        vw.write(np.zeros((SIZE[1], SIZE[0], 3), np.uint8))
    vw.release()
    assert avi.read_bytes()[:4] == b"RIFF"
    assert presented_frames(avi) is None
    assert len(list(iter_frames(avi))) == 5  # the fallback rule still reads it

    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    assert presented_frames(garbage) is None
    (tmp_path / "empty.mp4").write_bytes(b"")
    assert presented_frames(tmp_path / "empty.mp4") is None
    (tmp_path / "text.mp4").write_text("not a video at all\n" * 10)
    assert presented_frames(tmp_path / "text.mp4") is None


def test_broken_box_sizes_give_none(cv_mp4, tmp_path):
    data = cv_mp4.read_bytes()
    moov_at = data.index(b"moov") - 4
    cases = {
        "ftyp of size 4": struct.pack(">I", 4) + data[4:],
        "64-bit size below its header": data[:moov_at] + struct.pack(">I4sQ", 1, b"moov", 12) + data[moov_at + 8 :],
        "moov cut short": data[: moov_at + 100],
        "child overruns moov": data[: moov_at + 8] + struct.pack(">I", 2**31) + data[moov_at + 12 :],
    }
    for name, bad in cases.items():
        (tmp_path / "bad.mp4").write_bytes(bad)
        assert presented_frames(tmp_path / "bad.mp4") is None, name


def tweak(cv_mp4: Path, dst: Path, change) -> Path:
    """``cv_mp4`` with ``change(moov children)`` applied (moov kept at the end, mdat unmoved)."""
    top = parse(cv_mp4.read_bytes())
    change(child(top, b"moov"))
    dst.write_bytes(serialize(top))
    return dst


def test_mp4s_it_cannot_count_give_none(cv_mp4, tmp_path):
    separate = rewrite(cv_mp4, tmp_path / "sep.mp4", edits=elst([(frames_of(10), 5 * 512), (frames_of(20), 30 * 512)]))
    assert presented_frames(separate) is None

    def no_video(moov):
        mdia = child(moov, b"trak", b"mdia")
        i = next(i for i, (k, _) in enumerate(mdia) if k == b"hdlr")
        mdia[i] = (b"hdlr", mdia[i][1][:8] + b"soun" + mdia[i][1][12:])

    assert presented_frames(tweak(cv_mp4, tmp_path / "audio.mp4", no_video)) is None
    assert presented_frames(tweak(cv_mp4, tmp_path / "frag.mp4", lambda moov: moov.append((b"mvex", b"")))) is None
    fragmented = tmp_path / "moof.mp4"
    fragmented.write_bytes(cv_mp4.read_bytes() + struct.pack(">I4s", 8, b"moof"))
    assert presented_frames(fragmented) is None
    assert presented_frames(cv_mp4) == 60  # the untouched file, for contrast
