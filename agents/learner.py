"""What the paper's learners share: networks, optimisers, the torch generator, and the rollout they train on.

A :class:`Learner` trains through the one training loop of :class:`~videodrive.agents.base.Agent`: it plays
whole training episodes with its current policy (``act``) and hands each one to the algorithm
(``end_episode``: the on-policy learners batch K episodes into one update; DQN stores steps in ``on_step``).
The algorithm files (``pg.py``, ``a2c.py``, ``dqn.py``) define only their networks and their update.

Determinism: the networks are initialised from ``seed``; action sampling uses
a torch generator seeded from it; episode ``k`` resets the env with a seed
derived from ``(seed, k)``. All of that (and the optimisers) is in the
checkpoint, so training stopped after an update and resumed from its
checkpoint ends with the same parameters as an uninterrupted run.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from videodrive.agents.base import NetworkAgent
from videodrive.agents.network import NetworkConfig, obs_to_tensors, prepare_maps
from videodrive.envs.episode import Episode


@dataclass(frozen=True)
class LearnerConfig:
    """Hyper-parameters every learner has (defaults: the paper's, §7)."""

    gamma: float = 0.99  # discount factor
    lr: float = 5e-6  # Adam learning rate of every network
    max_episodes: int = 1500  # the training budget when learn() is given none
    minibatch: int = 128  # maps per forward/backward chunk of an update (bounds memory, not the maths)
    network: NetworkConfig = field(default_factory=NetworkConfig)
    device: str = "cpu"  # "cpu", "cuda", or "auto" (CUDA when torch sees it)
    # Prepare each map once (scale, pool_input) for all of the agent's networks and keep it prepared; False: every
    # network prepares it again, as before (the same numbers; the benchmark's reference path).
    prepared_maps: bool = True
    # Keep the conv weights channels-last (NHWC), so that the CPU convolutions take their faster kernels: on one
    # thread an update's forward + backward of the fast actor costs 0.73× and acting on one map 0.82× (docs/design.md
    # "What a training step costs"). The sums run in another order, so the numbers differ (≈ 1e-8 in a logit) and
    # a run differs from one without it; off by default, so that the committed stores are what the code makes. With it
    # the actors act in torch (agents/numpy_acting.py needs the plain layout).
    channels_last: bool = False


def resolve_device(device: str) -> torch.device:
    """``"auto"`` → CUDA when available, else CPU; other names as given."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(device)


def device_description(device: torch.device) -> str:
    """How the result store names where an agent computed: ``"cpu"``, or a CUDA device with its name
    (``"cuda:0 (NVIDIA H100 80GB HBM3)"``)."""
    if device.type != "cuda":
        return device.type
    index = device.index if device.index is not None else torch.cuda.current_device()
    return f"cuda:{index} ({torch.cuda.get_device_name(index)})"


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam, fused: one step of the paper network's 14 M parameters costs ≈ 33 ms on one CPU thread, against ≈ 190 ms unfused."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def minibatches(n: int, size: int) -> Iterator[slice]:
    """Consecutive slices of ``range(n)`` of at most ``size`` items."""
    for start in range(0, n, size):
        yield slice(start, min(start + size, n))


@dataclass
class Rollout:
    """One played episode: per step the observation, env-form action and reward."""

    maps: np.ndarray | torch.Tensor  # (T, C, H, W): the uint8 maps, or (``prepared``) what prepare_maps made of them
    scalars: np.ndarray  # (T, 6) float32
    actions: np.ndarray  # (T, 2) int64: (speed, angle index)
    rewards: np.ndarray  # (T,) float32
    terminated: bool  # ended in a terminal state (no bootstrap past it)
    last_map: np.ndarray  # the observation after the last step
    last_scalars: np.ndarray
    termination: str | None
    frames: int
    prepared: bool = False  # ``maps`` were prepared at play time (and are not prepared again)

    @classmethod
    def from_episode(cls, episode: Episode, prepared_maps: torch.Tensor | None = None) -> Rollout:
        """The rollout of an episode played with ``record=True``; ``prepared_maps``: its maps as the networks
        were given them while playing, kept instead of the raw maps."""
        obs = episode.observations
        maps = prepared_maps if prepared_maps is not None else np.stack([o["map"] for o in obs[:-1]])
        return cls(
            maps, np.stack([o["scalars"] for o in obs[:-1]]).astype(np.float32),
            np.stack(episode.actions).astype(np.int64), np.asarray(episode.rewards, dtype=np.float32),
            episode.terminated, obs[-1]["map"], obs[-1]["scalars"], episode.termination, episode.frames,
            prepared_maps is not None,
        )


def rollout_state(r: Rollout) -> dict[str, Any]:
    """A rollout as checkpoint-safe values (arrays as tensors; prepared maps are a tensor already)."""
    return {k: torch.from_numpy(np.ascontiguousarray(v)) if isinstance(v, np.ndarray) else v for k, v in vars(r).items()}


def rollout_from_state(state: dict[str, Any]) -> Rollout:
    """Inverse of :func:`rollout_state`."""
    return Rollout(**{k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in state.items()})



def stack_rollouts(rollouts: list[Rollout], device: torch.device, prepare_pool: int | None = None) -> dict[str, torch.Tensor]:
    """The steps of several episodes as tensors on ``device``: maps, scalars, actions, rewards; raw maps through
    :func:`~videodrive.agents.network.prepare_maps` when ``prepare_pool`` is given (prepared ones as they are)."""

    def maps_of(r: Rollout) -> torch.Tensor:
        maps = torch.as_tensor(r.maps, device=device)
        return maps if r.prepared or prepare_pool is None else prepare_maps(maps, prepare_pool)

    return {
        "maps": torch.cat([maps_of(r) for r in rollouts]),
        "scalars": torch.as_tensor(np.concatenate([r.scalars for r in rollouts]), device=device),
        "actions": torch.as_tensor(np.concatenate([r.actions for r in rollouts]), device=device),
        "rewards": torch.as_tensor(np.concatenate([r.rewards for r in rollouts]), device=device),
    }


class Learner(NetworkAgent):
    """Base of the paper's learners: networks, optimisers and the torch generator; subclasses set ``Config``,
    build their networks and implement the training-loop hooks of :class:`~videodrive.agents.base.Agent`."""

    learns = True
    paper_learner = True
    Config: ClassVar[type[LearnerConfig]] = LearnerConfig
    records_episodes = True  # the updates train on the episodes' observations

    def __init__(self, env: gym.Env, seed: int | None = None, preset: str = "paper", **overrides: Any):
        super().__init__(env, seed, preset, **overrides)
        self.device = resolve_device(self.config.device)
        with torch.random.fork_rng():
            torch.manual_seed(self.seed)
            self.build()
        layout = torch.channels_last if self.config.channels_last else torch.preserve_format
        for module in self.modules().values():
            module.to(self.device, memory_format=layout)
        self.optimizers = self.make_optimizers()
        self.generator = torch.Generator().manual_seed(self.seed)

    def device_name(self) -> str:
        return device_description(self.device)

    # ----------------------------------------------------------- algorithm hooks
    def build(self) -> None:
        """Create the networks (as attributes listed by :meth:`modules`)."""
        raise NotImplementedError

    def modules(self) -> dict[str, nn.Module]:
        """The networks by name (what a checkpoint stores)."""
        raise NotImplementedError

    def make_optimizers(self) -> dict[str, torch.optim.Optimizer]:
        """One Adam optimiser per network (each network is updated with its own loss)."""
        return {name: adam(m.parameters(), self.config.lr) for name, m in self.modules().items()}

    def extra_state(self) -> dict[str, Any]:
        """Algorithm state beyond networks, optimisers and counters (e.g. a replay buffer)."""
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`extra_state`."""

    def logged_reward(self, episode: Episode) -> float:
        """The sum of the float32 rewards the update trains on."""
        return float(np.asarray(episode.rewards, dtype=np.float32).sum())

    def tensors(self, obs: dict[str, np.ndarray] | list[dict[str, np.ndarray]]) -> tuple[torch.Tensor, torch.Tensor]:
        """One observation, a stacked batch or a list of observations as ``(maps, scalars)`` on the agent's
        device; the maps prepared (:func:`~videodrive.agents.network.prepare_maps`) when ``prepared_maps``."""
        if isinstance(obs, list):
            obs = {"map": np.stack([o["map"] for o in obs]), "scalars": np.stack([o["scalars"] for o in obs])}
        maps, scalars = obs_to_tensors(obs, self.device)
        return (prepare_maps(maps, self.config.network.pool_input) if self.prepared else maps), scalars

    @property
    def prepared(self) -> bool:
        """Whether the maps the networks are given are prepared (see ``LearnerConfig.prepared_maps``)."""
        return self.config.prepared_maps

    def stack(self, rollouts: list[Rollout]) -> dict[str, torch.Tensor]:
        """:func:`stack_rollouts` on the agent's device, maps prepared when ``prepared_maps``."""
        return stack_rollouts(rollouts, self.device, self.config.network.pool_input if self.prepared else None)

    def run(self, net: nn.Module, maps: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """``net`` (a torso with a head) on maps from :meth:`tensors` or :meth:`stack`."""
        return net.forward_prepared(maps, scalars) if self.prepared else net(maps, scalars)

    # ------------------------------------------------------------ checkpoints
    def state(self, resumable: bool = True) -> dict[str, Any]:
        """Networks, optimisers, the torch generator and algorithm state.

        ``resumable=False`` leaves out the algorithm state (DQN's replay memory,
        about 1 GB at w = 224): enough to act, not to resume training exactly.
        """
        return {
            "modules": {k: m.state_dict() for k, m in self.modules().items()},
            "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
            "generator": self.generator.get_state(),
            "extra": self.extra_state() if resumable else {},
        }

    def load_state(self, state: dict[str, Any]) -> None:
        for k, m in self.modules().items():
            m.load_state_dict(state["modules"][k])
        for k, o in self.optimizers.items():
            o.load_state_dict(state["optimizers"][k])
        self.generator.set_state(state["generator"])
        if state["extra"]:
            self.load_extra_state(state["extra"])


