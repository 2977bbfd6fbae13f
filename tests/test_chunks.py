"""Chunks and their seeded train/test split (paper §5.2)."""

import pytest

from videodrive.envs.chunks import make_chunks, split_chunks


def test_non_overlapping_chunks_cover_the_video():
    chunks = make_chunks(983, 100, 100)
    assert chunks[:2] == [(0, 100), (100, 200)]
    assert chunks[-2:] == [(800, 900), (883, 983)]  # an end-aligned window reaches the last frame
    assert len(chunks) == 10


def test_sliding_window_with_stride():
    assert make_chunks(300, 100, 50) == [(0, 100), (50, 150), (100, 200), (150, 250), (200, 300)]
    assert make_chunks(1800, 100, 100, max_chunks=20) == [(s, s + 100) for s in range(0, 1800, 100)]
    assert len(make_chunks(5000, 100, 100, max_chunks=20)) == 20


def test_short_video_is_one_chunk():
    assert make_chunks(38, 100, 100) == [(0, 38)]


def test_split_is_seeded_80_20():
    train, test = split_chunks(18, 0.2, seed=0)
    assert len(test) == 4 and len(train) == 14
    assert sorted(train + test) == list(range(18))
    assert split_chunks(18, 0.2, seed=0) == (train, test)
    assert split_chunks(18, 0.2, seed=1) != (train, test)
    assert split_chunks(1, 0.2, seed=0) == ([0], [])


@pytest.mark.parametrize("n", [2, 3, 5])
def test_split_keeps_a_train_chunk(n):
    train, _ = split_chunks(n, 0.9, seed=0)
    assert len(train) >= 1
