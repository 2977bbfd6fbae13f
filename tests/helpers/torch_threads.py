"""Run torch, and numpy's BLAS, on a fixed number of threads for a while (batch-1 passes on a loaded 2-core machine
want one; the learners act in numpy on one map, agents/numpy_acting.py)."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch
from threadpoolctl import threadpool_limits


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Set ``torch.set_num_threads(n)`` and numpy's BLAS threads to ``n`` inside the block, restoring both after it."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        with threadpool_limits(n, user_api="blas"):
            yield
    finally:
        torch.set_num_threads(before)
