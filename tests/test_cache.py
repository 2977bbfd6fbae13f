"""The perception cache: round trip, atomic writes, validation errors."""

import json

import numpy as np
import pytest

from videodrive.envs import cache as cache_mod
from videodrive.envs.cache import SCHEMA_VERSION, CacheWriter, FramePerception, PerceptionCache, iter_frames
from videodrive.envs.errors import CacheError

W = 64
VIDEO = {"path": "/nowhere/clip.mp4", "sha256": "ab" * 32, "fps": 25.0, "source_size": [W, W], "container_frames": 3}
PERCEPTION = {"objects": "none", "lanes": "test"}


def frame(i: int) -> FramePerception:
    return FramePerception(
        boxes=np.array([[1, 2, 10, 20]] * i, np.float32),
        classes=np.full(i, 2, np.int16),
        scores=np.full(i, 0.9, np.float32),
        lanes=[np.array([[10.0 + i, 63.0], [20.0, 30.0]]), np.array([[50.0, 63.0], [40.0, 30.0]])][: i % 3],
        inv_depth=np.full((W, W), i, np.uint8),
        seg=np.full((W, W), 10 + i, np.uint8),
    )


def write(path, n=3):
    with CacheWriter(path, w=W, video=VIDEO, perception=PERCEPTION) as out:
        for i in range(n):
            out.add(frame(i))
    return PerceptionCache.open(path)


def test_round_trip(tmp_path):
    c = write(tmp_path / "c")
    assert c.n_frames == 3 and c.w == W
    assert isinstance(c.maps, np.memmap) and c.maps.shape == (3, 2, W, W)
    assert c.maps[2, 0, 0, 0] == 2 and c.maps[2, 1, 5, 5] == 12
    boxes, classes, scores = c.boxes(2)
    assert boxes.shape == (2, 4) and list(classes) == [2, 2] and scores[0] == pytest.approx(0.9)
    assert c.boxes(0)[0].shape == (0, 4)
    assert len(c.lanes(0)) == 0 and len(c.lanes(1)) == 1 and len(c.lanes(2)) == 2
    np.testing.assert_allclose(c.lanes(1)[0], [[11, 63], [20, 30]])
    assert c.meta["stats"]["frames_without_lanes"] == 1
    back = list(iter_frames(c))
    assert len(back) == 3 and back[1].seg[0, 0] == 11
    c.verify_maps()


def test_derived_lane_quantities_are_stored_and_recomputed_for_another_row(tmp_path):
    c = write(tmp_path / "c")
    stored = c.lane_table(float(c.meta["y_agent"]))
    assert stored.theta[0] == 90.0 and stored.left[0] == pytest.approx(0.2 * W)  # no lanes: fallbacks
    other = c.lane_table(40.0)
    assert other.xs[1] == [pytest.approx(11 + (20 - 11) * (63 - 40) / 33)]


def test_failure_inside_the_writer_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError):
        with CacheWriter(tmp_path / "c", w=W, video=VIDEO, perception=PERCEPTION) as out:
            out.add(frame(1))
            raise RuntimeError("decoder died")
    assert list(tmp_path.iterdir()) == []


def test_zero_frames_is_an_error_and_leaves_nothing(tmp_path):
    with pytest.raises(CacheError, match="no frames"):
        with CacheWriter(tmp_path / "c", w=W, video=VIDEO, perception=PERCEPTION):
            pass
    assert list(tmp_path.iterdir()) == []


def test_wrong_map_shape_is_rejected(tmp_path):
    bad = frame(1)
    bad.seg = np.zeros((W, W + 1), np.uint8)
    with pytest.raises(ValueError, match="64×64"):
        with CacheWriter(tmp_path / "c", w=W, video=VIDEO, perception=PERCEPTION) as out:
            out.add(bad)
    assert list(tmp_path.iterdir()) == []


class TestValidation:
    @pytest.fixture
    def path(self, tmp_path):
        write(tmp_path / "c")
        return tmp_path / "c"

    def test_other_schema_version(self, path):
        meta = json.loads((path / "meta.json").read_text())
        meta["schema_version"] = SCHEMA_VERSION + 1
        (path / "meta.json").write_text(json.dumps(meta))
        with pytest.raises(CacheError, match=rf"schema version {SCHEMA_VERSION + 1}.*delete .* and rebuild"):
            PerceptionCache.open(path)

    def test_other_config(self, path):
        with pytest.raises(CacheError, match="built with perception config"):
            PerceptionCache.open(path, perception={"objects": "yolo"})
        with pytest.raises(CacheError, match="another video"):
            PerceptionCache.open(path, video_sha="cd" * 32)
        with pytest.raises(CacheError, match="w=64, not w=224"):
            PerceptionCache.open(path, w=224)

    def test_truncated_maps(self, path):
        with open(path / "maps.u8", "r+b") as fh:
            fh.truncate(100)
        with pytest.raises(CacheError, match=r"maps.u8 has 100 bytes.*truncated or corrupted"):
            PerceptionCache.open(path)

    def test_corrupted_tables(self, path):
        data = bytearray((path / "tables.npz").read_bytes())
        data[200] ^= 0xFF
        (path / "tables.npz").write_bytes(bytes(data))
        with pytest.raises(CacheError, match="tables.npz is missing or corrupted"):
            PerceptionCache.open(path)

    def test_corrupted_meta(self, path):
        (path / "meta.json").write_text("{not json")
        with pytest.raises(CacheError, match="meta.json is corrupted"):
            PerceptionCache.open(path)

    def test_flipped_map_byte_found_by_verify(self, path):
        with open(path / "maps.u8", "r+b") as fh:
            fh.seek(10)
            fh.write(b"\xff")
        with pytest.raises(CacheError, match="maps.u8 is corrupted"):
            PerceptionCache.open(path).verify_maps()

    def test_not_a_cache(self, tmp_path):
        with pytest.raises(CacheError, match="has no meta.json"):
            PerceptionCache.open(tmp_path)


def test_cache_path_keys_on_video_config_and_w(tmp_path):
    a = cache_mod.cache_path(tmp_path, "clip", "ab" * 32, {"lanes": "hough"}, 224)
    assert a == cache_mod.cache_path(tmp_path, "clip", "ab" * 32, {"lanes": "hough"}, 224)
    assert a != cache_mod.cache_path(tmp_path, "clip", "ab" * 32, {"lanes": "twinlitenet"}, 224)
    assert a != cache_mod.cache_path(tmp_path, "clip", "ab" * 32, {"lanes": "hough"}, 112)
    assert a != cache_mod.cache_path(tmp_path, "clip", "cd" * 32, {"lanes": "hough"}, 224)
    assert a.name.endswith(f"-s{SCHEMA_VERSION}")
