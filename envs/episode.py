"""The one episode player: every episode anybody plays — training, the bench's test, ``videodrive render`` —
is :func:`play_episode`.

It resets an env with the videodrive layout (``info["frame"]`` and ``info["termination"]`` in every ``info``,
:mod:`videodrive.envs.layout`), asks ``policy(obs)`` for each action until the episode ends, and returns its
totals as an :class:`Episode`. Per-step work is a hook (``on_step``, given a :class:`Step`); the step-by-step
record (observations and actions, what a learner's update needs) is kept only when ``record=True``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

Obs = dict[str, np.ndarray]
#: ``policy(obs) -> action`` (the env's ``MultiDiscrete`` action).
Policy = Callable[[Obs], np.ndarray]


@dataclass(frozen=True)
class Step:
    """One transition, as the ``on_step`` hook sees it."""

    obs: Obs
    action: np.ndarray
    reward: float
    next_obs: Obs
    terminated: bool
    truncated: bool
    info: dict[str, Any]


@dataclass
class Episode:
    """What one played episode gave.

    ``rewards`` and ``step_frames`` (``info["frame"]`` after each step) are always kept; ``observations`` (the
    observation before each step, then the last one: ``steps + 1`` of them) and ``actions`` only with
    ``record=True``.
    """

    rewards: list[float]
    step_frames: list[int]
    start_frame: int
    termination: str | None
    terminated: bool  # ended in a terminal state (no bootstrap past it), not cut by a limit
    observations: list[Obs] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)

    @property
    def steps(self) -> int:
        return len(self.rewards)

    @property
    def reward(self) -> float:
        """The undiscounted episode reward (summed in order, in double precision)."""
        total = 0.0
        for r in self.rewards:
            total += r
        return total

    @property
    def frames(self) -> int:
        """Video frames the episode advanced (an adapter's ``info["frame"]`` counts steps)."""
        return (self.step_frames[-1] if self.step_frames else self.start_frame) - self.start_frame


def play_episode(
    env: gym.Env,
    policy: Policy,
    seed: int | None = None,
    *,
    options: dict[str, Any] | None = None,
    on_reset: Callable[[Obs, dict[str, Any]], None] | None = None,
    on_step: Callable[[Step], None] | None = None,
    record: bool = False,
    max_steps: int | None = None,
) -> Episode:
    """Play one episode of ``policy`` on ``env`` from ``env.reset(seed=seed, options=options)``.

    ``on_reset(obs, info)`` runs after the reset, ``on_step(step)`` after every step; ``record`` keeps the
    observations and actions; ``max_steps`` stops early (the episode then counts as cut, not terminated).
    """
    obs, info = env.reset(seed=seed, options=options)
    if on_reset is not None:
        on_reset(obs, info)
    episode = Episode([], [], int(info["frame"]), info["termination"], False)
    while max_steps is None or episode.steps < max_steps:
        action = policy(obs)
        next_obs, reward, terminated, truncated, info = env.step(action)
        reward = float(reward)
        if record:
            episode.observations.append(obs)
            episode.actions.append(action)
        episode.rewards.append(reward)
        episode.step_frames.append(int(info["frame"]))
        if on_step is not None:
            on_step(Step(obs, action, reward, next_obs, bool(terminated), bool(truncated), info))
        obs = next_obs
        if terminated or truncated:
            episode.terminated = bool(terminated)
            break
    if record:
        episode.observations.append(obs)
    episode.termination = info["termination"]
    return episode
