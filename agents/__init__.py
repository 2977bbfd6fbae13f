"""Agents (paper §5, §7.2), built by name: ``make_agent("intelligent", env, seed=0)``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from videodrive.agents.base import Agent
from videodrive.agents.baselines import IntelligentAgent, RandomAgent

#: Agent names (the public interface of the bench and the CLI) → classes.
AGENTS: dict[str, type[Agent]] = {
    "random": RandomAgent,
    "intelligent": IntelligentAgent,
}


def make_agent(name: str, env: gym.Env, seed: int | None = None, **kwargs: Any) -> Agent:
    """Build the agent called ``name`` for ``env``."""
    if name not in AGENTS:
        from videodrive.envs.errors import ConfigError

        raise ConfigError(f"unknown agent {name!r}; choose one of {sorted(AGENTS)}")
    return AGENTS[name](env, seed=seed, **kwargs)


__all__ = ["AGENTS", "Agent", "IntelligentAgent", "RandomAgent", "make_agent"]
