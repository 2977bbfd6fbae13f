"""Frame counts and frames by index from PyAV, checked against what OpenCV decodes in order.

The count (:func:`presented_frames`) replaced a parser of the MP4 box tree of our own; the counts that parser
gave on the shared clips are kept below as the fixture it must still match. Frames by index
(:class:`FrameReader`) must be exactly the frames :func:`iter_frames` gives, from which caches are built.
"""

from __future__ import annotations

import random
from pathlib import Path

import av
import cv2
import gymnasium as gym
import numpy as np
import pytest

import videodrive.envs  # noqa: F401
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.errors import VideoError
from videodrive.envs.perception import MODEL_FREE_PERCEPTION
from videodrive.envs.video_io import FrameReader, iter_frames, presented_frames, resize_square, scan_packets, video_info
from helpers.mp4_edits import SIZE, ctts, decoded_count, elst, rewrite, timescales, write_cv_mp4
from helpers.perception_clips import road_frame, write_truncated

W = 64


@pytest.fixture
def cv_mp4(tmp_path) -> Path:
    """A 60-frame mp4 written by OpenCV (25 fps: movie timescale 1000, media timescale 12800, 512 ticks a frame)."""
    return write_cv_mp4(tmp_path / "cv.mp4", 60)


def shown(frames, w: int = W, crop=None) -> list[np.ndarray]:
    """What a :class:`FrameReader` must give for BGR frames in order: cropped, resized to w×w, RGB."""
    out = []
    for f in frames:
        if crop is not None:
            x0, y0, x1, y1 = crop
            f = f[y0:y1, x0:x1]
        out.append(cv2.cvtColor(resize_square(f, w), cv2.COLOR_BGR2RGB))
    return out


def wrong_frames(reader: FrameReader, expected: list[np.ndarray], order) -> list[int]:
    """The indices, read in ``order``, where the reader's frame is not the expected one."""
    return [i for i in order if not np.array_equal(reader.read(i), expected[i])]


def write_av_clip(path: Path, n: int, codec: str, options: dict[str, str] | None = None) -> Path:
    """A clip of ``n`` drawn road frames (640×360, 25 fps) encoded by PyAV, in the container of ``path``'s suffix."""
    with av.open(str(path), "w") as out:
        stream = out.add_stream(codec, rate=25, options=options or {})
        stream.width, stream.height, stream.pix_fmt = 640, 360, "yuv420p"
        for i in range(n):
            out.mux(stream.encode(av.VideoFrame.from_ndarray(road_frame(i), format="rgb24")))
        out.mux(stream.encode(None))
    return path


# --- the count, on files as OpenCV and the project write them --------------------------------------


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


# --- edit lists and box layouts, checked against OpenCV ---------------------------------------------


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
    "two separate edits": ({"edits": elst([(frames_of(10), 5 * 512), (frames_of(20), 30 * 512)])}, 30),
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
    video = rewrite(cv_mp4, tmp_path / "edited.mp4", edits=elst([(frames_of(48), 5 * 512)]))
    assert video_info(video)["container_frames"] == 60
    assert len(list(iter_frames(video))) == 48


# --- truncated files --------------------------------------------------------------------------------


def test_truncation_in_the_last_frames_names_the_first_missing_frame(cv_mp4, tmp_path):
    video = rewrite(cv_mp4, tmp_path / "cut.mp4", keep=57)
    assert presented_frames(video) == 60 == video_info(video)["container_frames"]
    assert decoded_count(video) == 57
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


def test_an_avi_cut_before_its_index_counts_the_frames_its_header_states(tmp_path):
    video = write_truncated(tmp_path / "cut.avi", n=60)
    assert presented_frames(video) == 60 > decoded_count(video)
    with pytest.raises(VideoError, match=r"failed to decode at frame \d+ of the 60"):
        list(iter_frames(video))


# --- other containers, and files that are no video ---------------------------------------------------


def test_an_avi_is_counted(tmp_path):
    avi = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(avi), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, SIZE)
    for _ in range(5):
        vw.write(np.zeros((SIZE[1], SIZE[0], 3), np.uint8))
    vw.release()
    assert avi.read_bytes()[:4] == b"RIFF"
    assert presented_frames(avi) == 5 == len(list(iter_frames(avi)))


def test_files_that_are_no_video_are_one_clear_error(tmp_path):
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    (tmp_path / "empty.mp4").write_bytes(b"")
    (tmp_path / "text.mp4").write_text("not a video at all\n" * 10)
    for name in ("garbage.mp4", "empty.mp4", "text.mp4"):
        with pytest.raises(VideoError, match=r"not a readable video .*re-encode"):
            scan_packets(tmp_path / name)


# --- the shared clips ----------------------------------------------------------------------------------

#: clip: (frames the container announces to OpenCV, frames the MP4 box parser counted before PyAV did: None
#: where it could not count). Every shared clip decodes to exactly its presented count in OpenCV.
SHARED_CLIPS = {
    "autobahn_test4": (393, None),
    "cattle_day": (423, 423),
    "desert": (675, 627),
    "night": (1118, 1079),
    "rainy": (968, 959),
    "solidWhiteRight": (221, 221),
    "udacity_test_video": (38, 38),
}


@pytest.mark.shared
def test_every_shared_clip_has_its_old_count(shared_data):
    assert sorted(p.stem for p in (shared_data / "videos").glob("*.mp4")) == sorted(SHARED_CLIPS)


@pytest.mark.shared
@pytest.mark.parametrize("clip", list(SHARED_CLIPS))
def test_shared_clips_present_what_the_parser_counted_and_opencv_decodes(shared_data, clip):
    video = shared_data / "videos" / f"{clip}.mp4"
    announced, parsed = SHARED_CLIPS[clip]
    assert video_info(video)["container_frames"] == announced
    presented = presented_frames(video)
    assert parsed is None or presented == parsed
    assert decoded_count(video) == presented


# --- frames by index --------------------------------------------------------------------------------


@pytest.mark.shared
def test_frames_by_index_are_the_frames_in_order_on_desert(shared_data):
    """desert.mp4 stores 675 frames and presents 627 (an edit list): by index, in any order, each is the one in order."""
    video = shared_data / "videos" / "desert.mp4"
    expected = shown(iter_frames(video))
    assert len(expected) == 627
    reader = FrameReader(video, W)
    try:
        assert reader.n_frames == 627
        assert wrong_frames(reader, expected, range(627)) == []  # sequential, from the first
        order = random.Random(0).sample(range(627), 60) + [626, 0, 1, 313, 312, 626]
        assert wrong_frames(reader, expected, order) == []  # random order: back, far ahead, both ends
    finally:
        reader.close()


@pytest.mark.parametrize("name", ["edit trims 5 + 7", "empty edit, then edit", "negative ctts v1 + edit", "two separate edits"])
def test_frames_by_index_on_edited_mp4s(cv_mp4, tmp_path, name):
    video = rewrite(cv_mp4, tmp_path / "v.mp4", **VARIANTS[name][0])
    expected = shown(iter_frames(video))
    order = random.Random(1).sample(range(len(expected)), len(expected))
    reader = FrameReader(video, W, crop=(8, 4, 88, 60))
    assert wrong_frames(reader, shown(iter_frames(video), crop=(8, 4, 88, 60)), order) == []
    reader.close()
    reader = FrameReader(video, W)
    assert wrong_frames(reader, expected, range(len(expected))) == []
    reader.close()


def test_frames_by_index_outside_the_video_are_one_clear_error(cv_mp4):
    reader = FrameReader(cv_mp4, W)
    with pytest.raises(VideoError, match=r"has no frame 60: it presents 60 \(0 to 59\)"):
        reader.read(60)
    with pytest.raises(VideoError, match=r"has no frame -1"):
        reader.read(-1)
    assert reader.read(59).shape == (W, W, 3)
    reader.close()


# --- Matroska and WebM: counted, read by index, perceived and played ---------------------------------

CLIPS = {  # suffix: (codec, options): H.264 with B-frames and a keyframe every 12; VP9
    ".mkv": ("libx264", {"g": "12", "bf": "2"}),
    ".webm": ("libvpx-vp9", {"g": "12", "deadline": "realtime", "cpu-used": "8"}),
}


@pytest.fixture(params=list(CLIPS))
def other_container(request, tmp_path) -> Path:
    codec, options = CLIPS[request.param]
    return write_av_clip(tmp_path / f"road{request.param}", 40, codec, options)


def test_other_containers_are_counted_and_read_by_index(other_container):
    expected = shown(iter_frames(other_container))
    assert presented_frames(other_container) == len(expected) == 40
    reader = FrameReader(other_container, W)
    assert wrong_frames(reader, expected, random.Random(2).sample(range(40), 40)) == []
    reader.close()


def test_other_containers_are_perceived_and_played(other_container, tmp_cache):
    env = gym.make(VIDEO_DRIVE_ID, video=str(other_container), perception=MODEL_FREE_PERCEPTION,
                   cache_dir=tmp_cache, render_mode="rgb_array")
    u = env.unwrapped
    assert u.n_frames == 40
    obs, info = env.reset(seed=0)
    start, frames, steps = info["frame"], [env.render()], 0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step([1, 8])  # one frame a step, straight ahead
        frames.append(env.render())
        steps += 1
    assert info["frame"] > start and steps > 1 and np.isfinite(reward), info
    assert env.observation_space.contains(obs)
    assert all(f.ndim == 3 and f.std() > 0 for f in frames)  # drawn on frames read from the clip
    assert not np.array_equal(frames[0], frames[-1])
    env.close()
