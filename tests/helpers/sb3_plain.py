"""SB3's references as they were before they took the torso's prepared path: the full uint8 map handed to SB3
(no :class:`~videodrive.agents.sb3.PreparedMap`) and the extractor running the plain ``Torso.forward`` (the
reference that tests and benchmarks compare the prepared path with)."""

from __future__ import annotations

import pytest
import torch


def plain_extractor_forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
    """``TorsoExtractor.forward`` on the plain path: the torso's layers as listed."""
    return self.torso(observations["map"], observations["scalars"])


def use_plain_sb3_path(patch: pytest.MonkeyPatch) -> None:
    """Make the SB3 references built from now on (until ``patch`` is undone) take the plain path."""
    from videodrive.agents import sb3

    patch.setattr(sb3.SB3Agent, "maps_prepared_in_env", False)
    patch.setattr(sb3.TorsoExtractor, "forward", plain_extractor_forward)
