"""stable-baselines3 references on the same envs with the same network: ``sb3-ppo``, ``sb3-a2c``, ``sb3-dqn``.

:class:`TorsoExtractor` wraps the paper's torso as an SB3 features extractor,
so SB3 puts its own heads on the same features (``net_arch=[]``). PPO and A2C
act on the env's ``MultiDiscrete([n_speeds, n_angles])``: SB3 makes that a
product of independent categoricals on one shared torso — the paper's
factorisation with shared features. DQN acts on the flat joint action
(:class:`~videodrive.envs.wrappers.FlattenAction`). These are what a user would
pick instead of the paper's learners.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import A2C, DQN, PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from videodrive.agents.base import Budget, Callback, NetworkAgent
from videodrive.agents.learner import device_description, resolve_device
from videodrive.agents.network import NetworkConfig, Torso, prepare_maps
from videodrive.agents.network import map_shape as map_shape_of
from videodrive.agents.training_log import EpisodeRecord, TrainingLog
from videodrive.envs import layout
from videodrive.envs.driving import INFO_KEY as DRIVING_KEY
from videodrive.envs.wrappers import FlattenAction


class PreparedMap(gym.ObservationWrapper):
    """The env's observations with the map as the torso's conv stack consumes it: float32, scaled to [0, 1] and
    average-pooled by ``pool`` (:func:`~videodrive.agents.network.prepare_maps`), once per observation.

    What SB3 would otherwise do to every map it acts on and again to every map of every update batch (scale the
    uint8 image box, then the extractor pools it): most of an SB3 DQN run on a real clip
    (docs/measurements.md#the-fast-paths). Its buffers then hold the pooled map, a quarter of the uint8 map's
    bytes at ``pool`` 4. The numbers are SB3's own scaling followed by the pooling, bit for bit
    (tests/test_fast_path.py).
    """

    def __init__(self, env: gym.Env, pool: int):
        super().__init__(env)
        self.pool = pool
        c, h, w = env.observation_space["map"].shape
        self.observation_space = spaces.Dict({
            "map": spaces.Box(0.0, 1.0, (c, h // pool, w // pool), np.float32),
            "scalars": env.observation_space["scalars"],
        })

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        maps = torch.from_numpy(np.ascontiguousarray(observation["map"]))[None]
        return {"map": prepare_maps(maps, self.pool)[0].numpy(), "scalars": observation["scalars"]}


class TorsoExtractor(BaseFeaturesExtractor):
    """The paper's torso (:class:`~videodrive.agents.network.Torso`) as an SB3 features extractor.

    SB3 hands the map already scaled to [0, 1] (it normalises uint8 image boxes), or prepared by
    :class:`PreparedMap` (``maps_prepared``; then ``map_shape`` is the env's map before preparation, which sizes
    the torso). The torso runs its ``forward_prepared`` on it, the same numbers as its plain ``forward``, bit for
    bit, for less (the learners' path; docs/design.md "What a training step costs").
    """

    def __init__(self, observation_space: spaces.Dict, network: NetworkConfig = NetworkConfig(),
                 map_shape: tuple[int, int, int] | None = None, maps_prepared: bool = False):
        torso = Torso(tuple(map_shape) if map_shape is not None else map_shape_of(observation_space, network), network)
        super().__init__(observation_space, torso.out_features)
        self.torso = torso
        self.maps_prepared = maps_prepared

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        maps = observations["map"] if self.maps_prepared else prepare_maps(observations["map"], self.torso.config.pool_input)
        return self.torso.forward_prepared(maps, observations["scalars"])


@dataclass(frozen=True)
class SB3Config:
    """An SB3 reference's settings: the shared ones, plus keyword arguments of the SB3 algorithm."""

    lr: float = 3e-4  # the SB3 algorithm's default learning rate
    gamma: float = 0.99
    max_episodes: int = 1500
    network: NetworkConfig = field(default_factory=NetworkConfig)
    device: str = "cpu"
    algo: dict[str, Any] = field(default_factory=dict)  # further keyword arguments of the SB3 class


@dataclass(frozen=True)
class SB3PPOConfig(SB3Config):
    """PPO: rollouts of 512 steps, minibatches of 128, 4 epochs (smaller than SB3's 2048/64/10, for a CPU)."""

    algo: dict[str, Any] = field(default_factory=lambda: {"n_steps": 512, "batch_size": 128, "n_epochs": 4})


@dataclass(frozen=True)
class SB3A2CConfig(SB3Config):
    """A2C: SB3's defaults (n_steps 5, RMSprop at 7e-4)."""

    lr: float = 7e-4


@dataclass(frozen=True)
class SB3DQNConfig(SB3Config):
    """DQN on the flat action with the paper's replay memory 5000 and batch 128 (as ``dueling-dqn-sa``)."""

    lr: float = 1e-4
    algo: dict[str, Any] = field(
        default_factory=lambda: {
            "buffer_size": 5000, "batch_size": 128, "learning_starts": 256, "train_freq": 32,
            "target_update_interval": 800, "exploration_steps": 20_000,
        }
    )


class StepEpsilonDQN(DQN):
    """SB3 DQN whose ε falls linearly over ``exploration_steps`` env steps.

    SB3's own schedule is a fraction of ``total_timesteps``, which an episode
    budget does not know; this keeps exploration the same however training is budgeted.
    """

    def __init__(self, *args: Any, exploration_steps: int = 20_000, **kwargs: Any):
        self.exploration_steps = exploration_steps
        super().__init__(*args, **kwargs)

    def _on_step(self) -> None:
        super()._on_step()
        frac = min(1.0, self.num_timesteps / max(1, self.exploration_steps))
        self.exploration_rate = self.exploration_initial_eps + frac * (self.exploration_final_eps - self.exploration_initial_eps)


class _EpisodeCallback(BaseCallback):
    """Logs each finished episode (Monitor's info["episode"]), stops at the episode budget or on the user's callback."""

    def __init__(self, agent: SB3Agent, log: TrainingLog, total_episodes: int | None, user: Callback | None):
        super().__init__()
        self.agent, self.log, self.total, self.user = agent, log, total_episodes, user

    def _on_step(self) -> bool:
        keep = True
        for info, done in zip(self.locals["infos"], self.locals["dones"]):
            if not done or "episode" not in info:
                continue
            a = self.agent
            a.episodes_done += 1
            a.steps_done = int(self.num_timesteps)
            ep = info["episode"]
            record = EpisodeRecord(a.episodes_done, float(ep["r"]), int(ep["l"]), info.get("termination"),
                                   self.log.elapsed(), int(self.num_timesteps),
                                   **EpisodeRecord.driving_fields(info.get(DRIVING_KEY)))
            self.log.add(record)
            if self.user is not None and self.user(a, record) is False:
                keep = False
            if self.total is not None and a.episodes_done >= self.total:
                keep = False
        return keep


class SB3Agent(NetworkAgent):
    """An SB3 algorithm with the paper's torso behind the agent contract: SB3's own training loop and model
    zip; the rest (counters, checkpoint envelope, spaces) is :class:`~videodrive.agents.base.Agent`'s.

    SB3 sees the env through :class:`PreparedMap` when the network pools its input (``pool_input > 1``), so
    its buffers hold the pooled map and neither acting nor an update converts and pools the full map again.
    """

    Config: ClassVar[type[SB3Config]] = SB3Config
    algorithm: ClassVar[type[BaseAlgorithm]]
    flat: ClassVar[bool] = False  # acts on the flattened joint action (DQN)
    #: Whether SB3 gets the maps prepared by :class:`PreparedMap` (False: the full uint8 map as SB3 takes it, which
    #: tests and benchmarks compare with; the same numbers).
    maps_prepared_in_env: ClassVar[bool] = True

    def __init__(self, env: gym.Env, seed: int | None = None, preset: str = "paper", **overrides: Any):
        super().__init__(env, seed, preset, **overrides)
        c = self.config
        self._see_env(env, prepared=self.maps_prepared_in_env and c.network.pool_input > 1)
        extractor = {"network": c.network, "map_shape": self.map_shape, "maps_prepared": self.map_preparation is not None}
        self.model = self.algorithm(
            "MultiInputPolicy", self.train_env, learning_rate=c.lr, gamma=c.gamma, seed=self.seed,
            device=resolve_device(c.device),
            policy_kwargs={"features_extractor_class": TorsoExtractor, "features_extractor_kwargs": extractor, "net_arch": []},
            **c.algo,
        )

    def _see_env(self, env: gym.Env, prepared: bool) -> None:
        """Set the env SB3 trains on: ``env`` through :class:`PreparedMap` (``prepared``) or as it is, flattened for DQN."""
        self.map_preparation = PreparedMap(env, self.config.network.pool_input) if prepared else None
        seen = self.map_preparation or env
        self.train_env = Monitor(FlattenAction(seen) if self.flat else seen)

    def device_name(self) -> str:
        return device_description(self.model.device)

    def predict(self, obs, deterministic: bool = False) -> np.ndarray:
        if self.map_preparation is not None:
            obs = self.map_preparation.observation(obs)
        action, _ = self.model.predict(obs, deterministic=deterministic)
        if self.flat:
            return np.array(layout.unflatten_action(int(action), self.n_angles), dtype=np.int64)
        return np.asarray(action, dtype=np.int64)

    def train(self, budget: Budget, log: TrainingLog, callback: Callback | None,
              checkpoint_path: str | os.PathLike[str] | None, checkpoint_every: int) -> None:
        """SB3's own training loop until the budget is spent; the checkpoint is written at the end only."""
        steps = int(self.model.num_timesteps)
        if budget.spent(self.episodes_done, steps):
            return
        n_steps = 10**12 if budget.episodes is not None else budget.steps - steps
        self.model.learn(n_steps, callback=_EpisodeCallback(self, log, budget.episodes, callback), reset_num_timesteps=False)
        self.steps_done = int(self.model.num_timesteps)

    def state(self, resumable: bool = True) -> dict[str, Any]:
        """The SB3 model's own zip (no replay buffer)."""
        buf = io.BytesIO()
        self.model.save(buf)
        return {"sb3_zip": torch.frombuffer(bytearray(buf.getvalue()), dtype=torch.uint8)}

    def load_state(self, state: dict[str, Any]) -> None:
        """Load the SB3 zip. A zip saved before :class:`PreparedMap` (its observation space the env's own full map)
        loads against the env as it is, with the extractor pooling as it did then."""
        raw = state["sb3_zip"].numpy().tobytes()
        saved, _, _ = load_from_zip_file(io.BytesIO(raw), device="cpu")
        if saved["observation_space"] != self.train_env.observation_space:
            self._see_env(self.env, prepared=self.map_preparation is None)
        self.model = self.algorithm.load(io.BytesIO(raw), env=self.train_env, device=self.model.device)
        self.steps_done = int(self.model.num_timesteps)


class SB3PPO(SB3Agent):
    """``sb3-ppo``: SB3 PPO on the MultiDiscrete action."""

    name = "sb3-ppo"
    display_name = "SB3-PPO"
    Config = SB3PPOConfig
    algorithm = PPO


class SB3A2C(SB3Agent):
    """``sb3-a2c``: SB3 A2C on the MultiDiscrete action."""

    name = "sb3-a2c"
    display_name = "SB3-A2C"
    Config = SB3A2CConfig
    algorithm = A2C


class SB3DQN(SB3Agent):
    """``sb3-dqn``: SB3 DQN (not dueling) on the flattened joint action."""

    name = "sb3-dqn"
    display_name = "SB3-DQN"
    Config = SB3DQNConfig
    algorithm = StepEpsilonDQN
    flat = True
