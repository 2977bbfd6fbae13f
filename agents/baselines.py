"""The paper's two non-learning baselines (§7.2): the random and the intelligent agent.

Both keep the agent contract (:class:`~videodrive.agents.base.Agent`): their ``learn`` plays and logs
training episodes like a learner's and changes nothing, so the bench treats every agent alike.
"""

from __future__ import annotations

import numpy as np

from videodrive.agents.base import Agent
from videodrive.envs import layout


class RandomAgent(Agent):
    """Picks speed and angle uniformly at random (seeded)."""

    name = "random"
    display_name = "Random"

    def predict(self, obs, deterministic: bool = False) -> np.ndarray:
        return self.rng.integers(self.action_space.nvec).astype(np.int64)


class IntelligentAgent(Agent):
    """The authors' if-else rule (``docs/design.md#intelligent-rule``), with p = l_lane and q = r_lane.

    Speed f = ⌊(f_max + 1)/2⌋. Angle 50° (to the right) if θ_lane < 70°, or if
    the agent is in the left quarter of the road (x < (3p + q)/4) while the lane
    leans right (θ_lane < 90°); 130° (to the left) if θ_lane > 110°, or
    x > (p + 3q)/4 while θ_lane > 90°; otherwise 90°. It reads x, l_lane,
    r_lane and θ_lane from the observation's scalars, so it runs on any env with
    the videodrive layout.
    """

    name = "intelligent"
    display_name = "Intelligent"

    @property
    def speed(self) -> int:
        """⌊(f_max + 1)/2⌋ with f_max = n_speeds − 1."""
        return self.n_speeds // 2

    @staticmethod
    def choose_angle(x: float, p: float, q: float, theta_lane: float) -> float:
        """The rule's angle (degrees) for agent x, lane extremes p ≤ q and lane angle θ_lane."""
        if theta_lane < 70 or (x < (3 * p + q) / 4 and theta_lane < 90):
            return 50.0
        if theta_lane > 110 or (x > (p + 3 * q) / 4 and theta_lane > 90):
            return 130.0
        return 90.0

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        s = obs["scalars"]
        theta = self.choose_angle(float(s[0]), float(s[3]), float(s[4]), float(s[5]) * 180.0)
        return np.array([self.speed, layout.steer_index(theta, self.n_angles)], dtype=np.int64)
