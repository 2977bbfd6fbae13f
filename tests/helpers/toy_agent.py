"""A toy agent a user might add: random speed, but it steers by the rule's lane angle only (random with a twist).

It keeps the agent contract by inheriting :class:`~videodrive.agents.base.Agent` and setting its metadata;
nothing else in videodrive names it (``tests/test_agent_contract.py`` registers it and runs it through
``videodrive bench`` and ``videodrive report``).
"""

from __future__ import annotations

import numpy as np

from videodrive.agents.base import Agent
from videodrive.envs import layout


class LaneAngleRandomAgent(Agent):
    """A random speed each step; the angle that points along θ_lane (the observation's last scalar)."""

    name = "toy-lane-random"
    display_name = "Toy-LaneRandom"

    def predict(self, obs, deterministic: bool = False) -> np.ndarray:
        theta_lane = float(obs["scalars"][5]) * 180.0
        return np.array([self.rng.integers(self.n_speeds), layout.steer_index(theta_lane, self.n_angles)], dtype=np.int64)
