"""The config key ``train_episode`` of VideoDrive-v0: how far a training episode runs.

``chunk`` (the default, the paper's) ends it with its chunk; ``run`` plays on through the training chunks after
its chunk, to the first test chunk or the clip's end (``docs/design.md#chunks``), so that training sees episodes as
long as the test's.
"""

from __future__ import annotations


import gymnasium as gym
from helpers.toy import write_toy_clip

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.bench.compare import ADDED_LATER
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.chunks import TRAIN_EPISODES, make_chunks, training_run_stop
from videodrive.envs.config import DEFAULT_CONFIG, make_config

#: desert.mp4's chunks (627 frames, 100 a chunk) and its split: chunk 2 (frames 200–300) is the test chunk.
DESERT = make_chunks(627, 100, 100)
DESERT_TRAIN = [0, 1, 3, 4, 5, 6]


def test_a_run_ends_at_the_first_test_chunk_or_the_clips_end():
    assert DESERT[-1] == (527, 627)  # the last chunk ends on the last frame, overlapping the one before
    one_clip = [0] * len(DESERT)
    assert [training_run_stop(DESERT, one_clip, DESERT_TRAIN, k) for k in DESERT_TRAIN] == [200, 200, 627, 627, 627, 627]


def test_a_run_stays_in_its_clip_and_a_lone_chunk_is_its_own_run():
    chunks = [(0, 100), (100, 200), (0, 100), (100, 200)]  # two clips of two chunks, end to end
    assert training_run_stop(chunks, [0, 0, 1, 1], [0, 1, 2, 3], 1) == 200  # not on into the next clip's chunks
    assert training_run_stop(chunks, [0, 0, 1, 1], [0, 1, 2, 3], 0) == 200
    assert training_run_stop(chunks, [0, 0, 1, 1], [0, 2, 3], 0) == 100  # chunk 1 is a test chunk


def test_the_default_is_chunk_and_old_records_read_as_it():
    assert DEFAULT_CONFIG["train_episode"] == make_config()["train_episode"] == "chunk" == TRAIN_EPISODES[0]
    assert ADDED_LATER["env_config.train_episode"] == "chunk"


def spans(video, cache, episodes: int, **config) -> tuple[set[tuple[int, int, int | None]], list[tuple[int, int]]]:
    """(first frame, stop, chunk) of the training episodes of seeds 0..episodes−1, and the test chunks."""
    env = gym.make(VIDEO_DRIVE_ID, video=str(video), cache_dir=cache, chunk_size=10, chunk_stride=10,
                   test_fraction=0.3, **config)
    u, out = env.unwrapped, set()
    for seed in range(episodes):
        _, info = env.reset(seed=seed)
        out.add((u._episode_span[0], u._stop, info["chunk"]))
    test = [u.chunks[k] for k in u.test_chunks]
    env.close()
    return out, test


def test_run_plays_on_through_the_training_chunks_and_chunk_stops_with_its_chunk(tmp_path, tmp_cache):
    video = write_toy_clip(tmp_path, tmp_cache, n_frames=60)  # 6 chunks of 10 frames, 2 of them test chunks
    chunked, test = spans(video, tmp_cache, 40)
    run, same_test = spans(video, tmp_cache, 40, train_episode="run")
    assert test == same_test and len(test) == 2
    assert all(stop - start == 10 for start, stop, _ in chunked)  # the paper's: one chunk an episode
    assert {(start, k) for start, _, k in run} == {(start, k) for start, _, k in chunked}  # the same starts
    starts_of_test = sorted(start for start, _ in test)
    for start, stop, _ in run:
        after = [s for s in starts_of_test if s > start]
        assert stop == (after[0] if after else 60)  # on to the next test chunk, else the clip's end
    assert any(stop - start > 10 for start, stop, _ in run)
