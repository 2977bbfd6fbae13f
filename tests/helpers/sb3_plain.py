"""SB3's extractor as it was before it took the torso's prepared path: the plain ``Torso.forward`` (the
reference that tests and benchmarks compare the prepared path with)."""

from __future__ import annotations

import torch


def plain_extractor_forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
    """``TorsoExtractor.forward`` on the plain path: the torso's layers as listed."""
    return self.torso(observations["map"], observations["scalars"])
