"""Picking an actor's action from its logits, from torch's or from an approximation of them.

``torch.multinomial(p, 1, generator=g)`` on a ``(B, n)`` batch of probabilities draws ``q ~ Exp(1)`` for every
entry from ``g`` (one ``exponential_`` call over the batch, row-major) and picks ``argmax_i p_i / q_i`` in each
row, the Gumbel-max trick (torch's ``aten/src/ATen/native/Distributions.cpp``). :func:`pick` calls it on torch's
logits. :func:`pick_approximate` makes the same draws from the same generator and decides from logits computed
another way (:mod:`videodrive.agents.numpy_acting`: numpy, within float rounding of torch's): where a row's best
two scores ``p_i / q_i`` lie within :data:`TIE_TOLERANCE` of each other it decides again from torch's logits
(``exact``), with the same draws, as ``torch.multinomial`` would. Rounding moves a score by ≈ 1e-7 of itself, four
orders of magnitude less than the tolerance, so every pick and the generator's state afterwards are what
:func:`pick` on torch's logits gives (``tests/test_sampling.py``); about one pick in a thousand computes torch's
logits to get there.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch

#: Best two scores of a row closer than this (relative to the best, or absolute below 1) are decided from exact logits.
TIE_TOLERANCE = 1e-3


def pick(logits: torch.Tensor, deterministic: bool, generator: torch.Generator | None) -> torch.Tensor:
    """Action indices ``(B,)`` of CPU ``logits (B, n)``: the most likely (``deterministic``), or one drawn from
    ``softmax(logits)`` with ``generator`` by ``torch.multinomial``."""
    if deterministic:
        return logits.argmax(dim=1)
    return torch.multinomial(torch.softmax(logits, dim=1), 1, generator=generator).squeeze(1)


def near_tie(scores: list[float]) -> bool:
    """Whether the best two of a row of ``scores`` lie within :data:`TIE_TOLERANCE` of each other."""
    if len(scores) < 2:
        return False
    second, best = sorted(scores)[-2:]
    return best - second <= TIE_TOLERANCE * max(abs(best), 1.0)


def argmax(scores: list[float]) -> int:
    """The index of the largest of ``scores``."""
    return max(range(len(scores)), key=scores.__getitem__)


def softmax(logits: list[float]) -> list[float]:
    """The softmax of a row of ``logits``."""
    top = max(logits)
    e = [math.exp(x - top) for x in logits]
    total = sum(e)
    return [x / total for x in e]


def pick_approximate(logits: np.ndarray, deterministic: bool, generator: torch.Generator | None,
                     exact: Callable[[], torch.Tensor]) -> list[int]:
    """What :func:`pick` gives on ``exact()`` (torch's logits), as a list, decided from ``logits (B, n)``, an
    approximation of them within rounding, and from ``exact()`` only where a row is within :data:`TIE_TOLERANCE`
    of a tie.

    The rows are a few numbers each (B = 1 where it is used), so they are worked on as Python floats: a numpy or
    torch call on so few costs more than the sums."""
    rows = logits.tolist()
    if not all(math.isfinite(x) for row in rows for x in row):
        return pick(exact(), deterministic, generator).tolist()  # torch's answer (and its error on a diverged network)
    if deterministic:
        if any(near_tie(row) for row in rows):
            return pick(exact(), True, None).tolist()
        return [argmax(row) for row in rows]
    draws = torch.empty(logits.shape).exponential_(1, generator=generator)  # what torch.multinomial draws
    draw_rows = draws.tolist()
    if all(q > 0.0 for qs in draw_rows for q in qs):  # (a draw of exactly 0 is possible, if rare: torch's way then)
        scores = [[p / q for p, q in zip(softmax(row), qs)] for row, qs in zip(rows, draw_rows)]
        if not any(near_tie(row) for row in scores):
            return [argmax(row) for row in scores]
    return (torch.softmax(exact(), dim=1) / draws).argmax(dim=1).tolist()  # torch.multinomial's pick, these draws
