"""Dueling DQN over the joint action (paper §5.1 C): ``dueling-dqn-sa``.

Read top to bottom:

1. act ε-greedily on ``Q(s, ·) = V(s) + A(s, ·) − mean A(s, ·)``
   (:func:`~videodrive.agents.returns.dueling_q`) over the ``n_speeds · n_angles``
   flat actions; ε falls linearly from ``eps_start`` to ``eps_end`` over
   ``eps_decay_steps`` env steps;
2. store every transition in a replay memory of ``buffer_size`` (paper: 5000);
3. every ``train_freq`` env steps (after ``learning_starts``), one Adam step on
   the MSE between ``Q(s_t, a_t)`` and ``r_t + γ·(1 − terminated)·max_a Q_target(s_{t+1}, a)``
   for a sampled batch of ``batch_size`` (paper: 128) — never one step per frame,
   since one optimiser step of the 13.9 M-parameter network costs far more than a step;
4. copy the online network into the target network every ``target_update`` gradient steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from videodrive.agents.learner import Learner, LearnerConfig, adam, minibatches
from videodrive.agents.network import NetworkConfig, Torso
from videodrive.agents.numpy_acting import NumpyActing
from videodrive.agents.returns import dueling_q
from videodrive.agents.sampling import pick, pick_approximate
from videodrive.envs import layout
from videodrive.envs.episode import Step


@dataclass(frozen=True)
class DQNConfig(LearnerConfig):
    """Dueling DQN hyper-parameters (defaults: the paper's where it gives them)."""

    buffer_size: int = 5000  # replay memory (paper: 5000)
    batch_size: int = 128  # sampled transitions per gradient step (paper: 128)
    train_freq: int = 32  # env steps between gradient steps
    learning_starts: int = 256  # env steps before the first gradient step
    target_update: int = 25  # gradient steps between target-network copies
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_steps: int = 20_000  # env steps over which ε falls from eps_start to eps_end


class DuelingQNetwork(nn.Module):
    """The torso with a value head V(s) and an advantage head A(s, ·), combined by :func:`dueling_q`."""

    def __init__(self, map_shape: tuple[int, int, int], n_actions: int, config: NetworkConfig):
        super().__init__()
        self.torso = Torso(map_shape, config)
        self.value = nn.Linear(self.torso.out_features, 1)
        self.advantage = nn.Linear(self.torso.out_features, n_actions)

    def streams(self, maps: torch.Tensor, scalars: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(V (B, 1), A (B, n))`` before they are combined."""
        h = self.torso(maps, scalars)
        return self.value(h), self.advantage(h)

    def forward(self, maps: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        return dueling_q(*self.streams(maps, scalars))

    def forward_prepared(self, prepared: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """Q(s, ·) of maps already through :func:`~videodrive.agents.network.prepare_maps`."""
        h = self.torso.forward_prepared(prepared, scalars)
        return dueling_q(self.value(h), self.advantage(h))


class ReplayMemory:
    """A ring buffer of transitions; maps stored as the networks consume them (uint8, or pooled float32)."""

    def __init__(self, size: int, map_shape: tuple[int, ...], map_dtype: np.dtype = np.uint8):
        self.size = size
        self.maps = np.zeros((size, *map_shape), map_dtype)
        self.next_maps = np.zeros((size, *map_shape), map_dtype)
        self.scalars = np.zeros((size, layout.N_SCALARS), np.float32)
        self.next_scalars = np.zeros((size, layout.N_SCALARS), np.float32)
        self.actions = np.zeros(size, np.int64)
        self.rewards = np.zeros(size, np.float32)
        self.terminated = np.zeros(size, np.float32)
        self.pos = 0
        self.full = False

    def __len__(self) -> int:
        return self.size if self.full else self.pos

    def add(self, obs, action: int, reward: float, next_obs, terminated: bool) -> None:
        """Store a transition; ``obs["map"]`` and ``next_obs["map"]`` in the memory's map shape."""
        i = self.pos
        self.maps[i], self.scalars[i] = obs["map"], obs["scalars"]
        self.next_maps[i], self.next_scalars[i] = next_obs["map"], next_obs["scalars"]
        self.actions[i], self.rewards[i], self.terminated[i] = action, reward, float(terminated)
        self.pos = (i + 1) % self.size
        self.full = self.full or self.pos == 0

    FIELDS = ("maps", "next_maps", "scalars", "next_scalars", "actions", "rewards", "terminated")

    def sample(self, idx: np.ndarray, device: torch.device) -> dict[str, torch.Tensor]:
        return {k: torch.as_tensor(getattr(self, k)[idx], device=device) for k in self.FIELDS}

    def state(self) -> dict:
        n = len(self)
        return {"pos": self.pos, "full": self.full, **{k: torch.from_numpy(getattr(self, k)[:n].copy()) for k in self.FIELDS}}

    def load_state(self, state: dict) -> None:
        n = len(state["actions"])
        for k in self.FIELDS:
            getattr(self, k)[:n] = state[k].numpy()
        self.pos, self.full = int(state["pos"]), bool(state["full"])


class DuelingDQN(Learner):
    """``dueling-dqn-sa``: Dueling DQN over the flattened joint action."""

    name = "dueling-dqn-sa"
    display_name = "DuelingDQN-SA"
    Config = DQNConfig
    records_episodes = False  # it learns from its replay memory, filled in on_step
    checkpoint_every = 25  # a checkpoint holds the replay memory (≈ 1 GB at w = 224)

    def build(self) -> None:
        n = self.n_speeds * self.n_angles
        self.q = DuelingQNetwork(self.map_shape, n, self.config.network)
        self.q_target = DuelingQNetwork(self.map_shape, n, self.config.network)
        self.q_target.load_state_dict(self.q.state_dict())
        self.numpy_acting = NumpyActing({"value": (self.q.torso, self.q.value), "advantage": (self.q.torso, self.q.advantage)})
        stored = self.tensors({"map": np.zeros(self.map_shape, np.uint8), "scalars": np.zeros(layout.N_SCALARS, np.float32)})[0]
        self.memory = ReplayMemory(self.config.buffer_size, tuple(stored.shape[1:]), stored.cpu().numpy().dtype)
        self._episode_steps = 0  # steps of the episode being played (not yet in steps_done)
        self._last_prepared: tuple[np.ndarray | None, np.ndarray | None] = (None, None)  # (raw map, its prepared form)

    def modules(self):
        return {"q": self.q, "q_target": self.q_target}

    def make_optimizers(self):
        return {"q": adam(self.q.parameters(), self.config.lr)}

    def epsilon(self) -> float:
        c = self.config
        frac = min(1.0, self.steps_in_training / max(1, c.eps_decay_steps))
        return c.eps_start + frac * (c.eps_end - c.eps_start)

    @property
    def steps_in_training(self) -> int:
        return self.steps_done + self._episode_steps

    def predict(self, obs, deterministic: bool = True) -> np.ndarray:
        """The greedy action argmax_a Q(s, a) (DQN acts greedily whatever ``deterministic`` says).

        Where numpy is faster (:mod:`~videodrive.agents.numpy_acting`) it computes Q; a pick that rounding could
        turn is made from torch's Q (:func:`~videodrive.agents.sampling.pick_approximate`), so it is torch's."""
        prepared = self.prepared_map(obs)[None]
        scalars_row = np.asarray(obs["scalars"], np.float32)[None]
        maps = torch.as_tensor(prepared, device=self.device)
        scalars = torch.as_tensor(scalars_row, device=self.device)

        def exact() -> torch.Tensor:
            with torch.no_grad():
                return self.run(self.q, maps, scalars).cpu()

        fast = self.numpy_acting.for_maps(maps) if self.prepared else None
        if fast is None:
            flat = pick(exact(), True, None).tolist()[0]
        else:
            streams = fast.logits(prepared, scalars_row)
            q = dueling_q(torch.from_numpy(streams["value"]), torch.from_numpy(streams["advantage"])).numpy()
            flat = pick_approximate(q, True, None, exact)[0]
        return np.array(layout.unflatten_action(flat, self.n_angles), dtype=np.int64)

    def prepared_map(self, obs) -> np.ndarray:
        """``obs["map"]`` as the memory stores it; the observation last asked about is remembered, so a map acted
        on and then stored is prepared once."""
        raw, prepared = self._last_prepared
        if raw is not obs["map"]:
            maps, _ = self.tensors({"map": obs["map"], "scalars": obs["scalars"]})
            raw, prepared = obs["map"], maps[0].cpu().numpy()
            self._last_prepared = (raw, prepared)
        return prepared

    def act(self, obs) -> np.ndarray:
        if self.rng.random() < self.epsilon():
            return np.array([self.rng.integers(self.n_speeds), self.rng.integers(self.n_angles)], dtype=np.int64)
        return self.predict(obs)

    def begin_episode(self) -> None:
        self._episode_steps = 0

    def on_step(self, step: Step) -> None:
        c = self.config
        action = layout.flatten_action(step.action[0], step.action[1], self.n_angles)
        obs = {"map": self.prepared_map(step.obs), "scalars": step.obs["scalars"]}
        next_obs = {"map": self.prepared_map(step.next_obs), "scalars": step.next_obs["scalars"]}
        self.memory.add(obs, action, step.reward, next_obs, step.terminated)
        self._episode_steps += 1
        step = self.steps_in_training
        if step >= c.learning_starts and step % c.train_freq == 0 and len(self.memory) >= c.batch_size:
            self.train_step()

    def train_step(self) -> None:
        """One gradient step on a sampled batch (fed in minibatches), then maybe a target copy."""
        c = self.config
        idx = self.rng.integers(len(self.memory), size=c.batch_size)
        batch = self.memory.sample(idx, self.device)
        with torch.no_grad():
            next_q = torch.cat([self.run(self.q_target, batch["next_maps"][mb], batch["next_scalars"][mb])
                                for mb in minibatches(c.batch_size, c.minibatch)])
            targets = batch["rewards"] + c.gamma * (1.0 - batch["terminated"]) * next_q.max(dim=1).values
        opt = self.optimizers["q"]
        opt.zero_grad()
        for mb in minibatches(c.batch_size, c.minibatch):
            q = self.run(self.q, batch["maps"][mb], batch["scalars"][mb]).gather(1, batch["actions"][mb, None]).squeeze(1)
            (((q - targets[mb]) ** 2).sum() / c.batch_size).backward()
        opt.step()
        self.updates_done += 1
        if self.updates_done % c.target_update == 0:
            self.q_target.load_state_dict(self.q.state_dict())

    def extra_state(self):
        return {"memory": self.memory.state()}

    def load_extra_state(self, state) -> None:
        self.memory.load_state(state["memory"])
