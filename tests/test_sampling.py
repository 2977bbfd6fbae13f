"""An action decided from approximate logits is the one ``torch.multinomial`` draws from torch's (agents/sampling.py).

:func:`~videodrive.agents.sampling.pick_approximate` makes ``torch.multinomial``'s own draws (``Exp(1)`` per entry,
then the argmax of ``p / q``) and decides from logits within rounding of torch's, going back to torch's where a
row is near a tie. Checked: on torch's logits it picks as ``torch.multinomial`` does and leaves the generator as it
does, for batches and action counts of every size the learners use; with the logits moved by rounding-sized noise
it still picks torch's action in every draw; where the approximation is wrong near a tie it takes torch's answer;
and it hands a diverged network's logits to torch, which refuses them.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from videodrive.agents.sampling import TIE_TOLERANCE, near_tie, pick, pick_approximate


def _logits(generator: torch.Generator, batch: int, n: int) -> torch.Tensor:
    return torch.randn(batch, n, generator=generator) * 2


@pytest.mark.parametrize("deterministic", [False, True], ids=["sampled", "deterministic"])
def test_on_torchs_logits_it_is_torch_multinomial(deterministic):
    data = torch.Generator().manual_seed(0)
    ours, torchs, theirs = (torch.Generator().manual_seed(1) for _ in range(3))
    for k in range(3000):
        logits = _logits(data, 1 + k % 5, (3, 5, 15, 1)[k % 4])
        expected = (logits.argmax(dim=1) if deterministic else
                    torch.multinomial(torch.softmax(logits, dim=1), 1, generator=theirs).squeeze(1))
        got = pick_approximate(logits.numpy(), deterministic, ours, lambda: logits)
        assert got == expected.tolist(), k
        assert torch.equal(pick(logits, deterministic, torchs), expected), k  # the torch path, as it always picked
    assert torch.equal(ours.get_state(), theirs.get_state()) and torch.equal(torchs.get_state(), theirs.get_state())


def test_rounding_never_turns_a_pick():
    data = torch.Generator().manual_seed(2)
    noise = np.random.default_rng(0)
    ours, theirs = torch.Generator().manual_seed(4), torch.Generator().manual_seed(4)
    asked = []

    for k in range(20000):
        logits = _logits(data, 1, 3 if k % 2 else 5)
        rounded = (logits.numpy() + noise.normal(0, 1e-7, logits.shape)).astype(np.float32)

        def exact(logits=logits):
            asked.append(k)
            return logits

        expected = torch.multinomial(torch.softmax(logits, dim=1), 1, generator=theirs).squeeze(1)
        assert pick_approximate(rounded, False, ours, exact) == expected.tolist(), k
    assert torch.equal(ours.get_state(), theirs.get_state())
    assert 0 < len(asked) < 200  # torch's logits were asked for near ties, about one pick in a thousand


def test_near_a_tie_torchs_logits_decide():
    exact = torch.tensor([[0.0, 1e-4]])  # torch's: action 1, by a hair
    wrong = np.array([[1e-4, 0.0]], dtype=np.float32)  # an approximation on the other side of the tie
    assert near_tie(wrong[0].tolist()) and not near_tie([0.0, 10 * TIE_TOLERANCE])
    assert pick_approximate(wrong, True, None, lambda: exact) == [1]
    ours, theirs = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    asked = []
    for _ in range(2000):  # off by 2e-4 of a probability, within the tolerance: every draw is still torch's
        expected = torch.multinomial(torch.softmax(exact, dim=1), 1, generator=theirs).squeeze(1)
        assert pick_approximate(wrong, False, ours, lambda: asked.append(1) or exact) == expected.tolist()
    assert asked  # some draws fell near the tie and were decided from torch's logits


def test_a_diverged_network_is_refused_by_torch():
    nan = torch.tensor([[float("nan"), 0.0, 1.0]])
    with pytest.raises(RuntimeError, match="probability tensor contains either `inf`, `nan` or element < 0"):
        pick_approximate(nan.numpy(), False, torch.Generator().manual_seed(0), lambda: nan)
