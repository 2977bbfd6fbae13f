"""Chunks of a video and their train/test split (paper §5.2 B–C), as pure functions."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: How far a training episode runs (``train_episode``): to its chunk's end (the paper's), or on through the
#: training chunks that follow its chunk (:func:`training_run_stop`).
TRAIN_EPISODES = ("chunk", "run")


def make_chunks(n_frames: int, size: int, stride: int, max_chunks: int | None = None) -> list[tuple[int, int]]:
    """Sliding windows ``[start, stop)`` of ``size`` frames every ``stride`` frames.

    When the windows do not reach the last frame, one more window ending at the
    last frame is added, so every frame lies in some chunk. A video shorter than
    ``size`` is one chunk. ``max_chunks`` keeps the first ones (the authors used
    stride = size and at most 20 chunks).
    """
    if n_frames <= size:
        return [(0, n_frames)]
    chunks = [(s, s + size) for s in range(0, n_frames - size + 1, stride)]
    if chunks[-1][1] < n_frames:
        chunks.append((n_frames - size, n_frames))
    return chunks[:max_chunks] if max_chunks else chunks


def split_chunks(n_chunks: int, test_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """Seeded split of chunk indices into (train, test); at least one train chunk.

    ``round(test_fraction · n)`` chunks, drawn by a permutation from ``seed``,
    are test chunks (none when there is only one chunk).
    """
    n_test = min(int(round(test_fraction * n_chunks)), n_chunks - 1)
    order = np.random.default_rng(seed).permutation(n_chunks)
    test = sorted(int(i) for i in order[:n_test])
    train = sorted(int(i) for i in order[n_test:])
    return train, test


def training_run_stop(chunks: Sequence[tuple[int, int]], clip_of: Sequence[int], train: Sequence[int], k: int) -> int:
    """Where a training episode started in chunk ``k`` stops with ``train_episode="run"``: the end of the run of
    training chunks that begins with ``k`` — the chunks after it, of the same clip, each a training chunk that
    starts no later than the one before ends — so the episode plays on to the first test chunk or the clip's end.

    See ``docs/design.md#chunks``.
    """
    training = set(train)
    last = k
    while (last + 1 < len(chunks) and last + 1 in training and clip_of[last + 1] == clip_of[k]
           and chunks[last + 1][0] <= chunks[last][1]):
        last += 1
    return chunks[last][1]
