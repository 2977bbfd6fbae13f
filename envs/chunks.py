"""Chunks of a video and their train/test split (paper §5.2 B–C), as pure functions."""

from __future__ import annotations

import numpy as np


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
