"""What every agent offers: an SB3-like ``predict`` over the videodrive layout."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np


class Agent(ABC):
    """A policy for an env with the videodrive observation/action layout.

    ``predict(obs)`` returns one action of ``env.action_space``; learners also
    implement ``learn``. Agents are built by name with
    :func:`videodrive.agents.make_agent`.
    """

    #: Whether the agent trains (``learn``) or is a fixed baseline.
    learns: bool = False

    def __init__(self, env: gym.Env, seed: int | None = None, **kwargs: Any):
        self.action_space = env.action_space
        self.rng = np.random.default_rng(seed)

    @abstractmethod
    def predict(self, obs: dict[str, np.ndarray], deterministic: bool = False) -> np.ndarray:
        """The action to take in ``obs``."""
