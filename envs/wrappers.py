"""Wrappers shared by every env with the videodrive layout (video and highway adapters)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from videodrive.envs import layout


class FlattenAction(gym.ActionWrapper):
    """Exposes ``MultiDiscrete([n_speeds, n_angles])`` as ``Discrete(n_speeds · n_angles)``.

    For single-agent ("SA") algorithms that pick one joint action. The order is
    speed-major and part of the public API: flat index ``i`` is speed
    ``i // n_angles`` and angle index ``i % n_angles``
    (:func:`videodrive.envs.layout.flatten_action` is its inverse).
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, spaces.MultiDiscrete) or space.shape != (2,):
            raise TypeError(f"FlattenAction needs a MultiDiscrete([speeds, angles]) action space, got {space}")
        self.n_speeds, self.n_angles = (int(n) for n in space.nvec)
        self.action_space = spaces.Discrete(self.n_speeds * self.n_angles)

    def action(self, action) -> np.ndarray:
        i = int(action)
        if not 0 <= i < self.action_space.n:
            from videodrive.envs.errors import ActionError

            raise ActionError(f"flat action {action!r} is out of range 0..{self.action_space.n - 1}")
        return np.array(layout.unflatten_action(i, self.n_angles), dtype=np.int64)

    def reverse_action(self, action) -> int:
        return layout.flatten_action(action[0], action[1], self.n_angles)
