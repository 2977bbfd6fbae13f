"""Vanilla policy gradient (paper §5.1 A): ``pg-ma`` (dual actor) and ``pg-sa`` (joint actor).

Read top to bottom:

1. play K episodes with the current policy (``episodes_per_update``; paper K = 5), side by side on K copies
   of the env (``batched_play``): one forward pass per actor per step for all K, no gradients;
2. per step, the discounted return ``G_t`` (:func:`~videodrive.agents.returns.discounted_returns`)
   minus a constant baseline ``b`` (the batch mean of ``G_t`` unless the config fixes it);
3. each actor is updated with its own log-probability: for MA, φ1 (speed) with
   ``−mean_t log π_φ1(f_t|s_t)·(G_t − b)`` and φ2 (angle) with the same for
   ``log π_φ2(θ_t|s_t)`` (the appendix's decomposition: φ2's term has no
   gradient in φ1); for SA, one actor over the joint action. The batch is fed
   in minibatches whose gradients are accumulated, then one Adam step per actor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from videodrive.agents.learner import (
    Learner, LearnerConfig, Rollout, minibatches, rollout_from_state, rollout_state,
)
from videodrive.envs.episode import Episode
from videodrive.agents.policy import ActorSet
from videodrive.agents.returns import discounted_returns
from videodrive.envs.errors import ConfigError


@dataclass(frozen=True)
class PGConfig(LearnerConfig):
    """Vanilla PG hyper-parameters (defaults: the paper's)."""

    episodes_per_update: int = 5  # K: episodes per batch update (paper: 5)
    baseline: float | None = None  # the constant baseline b; None: the batch mean of G_t
    normalize_advantages: bool = False  # divide G_t − b by its batch std
    entropy_coef: float = 0.0  # entropy bonus (not in the paper)
    # The actors' last layer (the logits) scaled by this at initialisation, its bias zeroed: 0.01 starts every
    # policy near uniform and alike in all states (Andrychowicz et al. 2021, "What Matters in On-Policy RL"); 1.0
    # (the default): torch's initialisation as it is, the committed stores' (docs/design.md#the-learned-policies-hold-one-action).
    actor_head_scale: float = 1.0
    # Play a batch's K episodes side by side on K copies of the env, one forward pass a step for all (the
    # policy is fixed within a batch, so the update is the same); False: one after the other.
    batched_play: bool = True


class PolicyGradient(Learner):
    """Vanilla PG with a constant baseline, batched over K episodes."""

    Config = PGConfig
    pair = ("pg-ma", "pg-sa")
    factored: bool = True

    def build(self) -> None:
        self.policy = ActorSet(self.map_shape, self.n_speeds, self.n_angles, self.factored, self.config.network)
        scale = self.config.actor_head_scale
        if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
            raise ConfigError(f"actor_head_scale={scale!r}: give a positive number (0.01 starts the policy near uniform, "
                              "1.0 keeps torch's initialisation)")
        if scale != 1.0:
            self.policy.scale_heads(scale)
        self.batch: list[Rollout] = []
        self._played_maps: dict[int, torch.Tensor] = {}  # id(obs["map"]) → that map as the actors were given it

    def modules(self):
        return dict(self.policy.actors.items())

    def predict(self, obs, deterministic: bool = False) -> np.ndarray:
        maps, scalars = self.tensors(obs)
        return self.policy.act(maps, scalars, deterministic, self.generator, self.prepared)[0].numpy()

    def act_batch(self, observations) -> list[np.ndarray]:
        maps, scalars = self.tensors(observations)
        if self.prepared:  # kept for the update, which then prepares nothing again
            self._played_maps.update((id(obs["map"]), m) for obs, m in zip(observations, maps))
        return list(self.policy.act(maps, scalars, False, self.generator, self.prepared).numpy())

    def round_size(self, budget) -> int:
        """The episodes left to fill the batch, played side by side (``batched_play`` and an episode budget)."""
        if not self.config.batched_play or budget.episodes is None:
            return 1
        return max(1, min(self.config.episodes_per_update - len(self.batch), budget.episodes - self.episodes_done))

    def end_episode(self, episode: Episode) -> None:
        played = [self._played_maps.pop(id(obs["map"]), None) for obs in episode.observations[:-1]]
        prepared = torch.stack(played) if self.prepared and played and all(m is not None for m in played) else None
        self.batch.append(Rollout.from_episode(episode, prepared))
        if len(self.batch) >= self.config.episodes_per_update:
            self.flush()

    def flush(self) -> None:
        self._played_maps.clear()  # maps of episodes a stopped round played and nobody keeps
        if self.batch:
            self.update(self.batch)
            self.batch = []

    def advantages(self, rollouts: list[Rollout]) -> torch.Tensor:
        """``G_t − b`` for every step of the batch (optionally normalised)."""
        g = np.concatenate([discounted_returns(r.rewards, self.config.gamma) for r in rollouts])
        b = g.mean() if self.config.baseline is None else self.config.baseline
        adv = g - b
        if self.config.normalize_advantages and len(adv) > 1:
            adv = adv / (adv.std() + 1e-8)
        return torch.as_tensor(adv, dtype=torch.float32, device=self.device)

    def update(self, rollouts: list[Rollout], actors: tuple[str, ...] | None = None) -> None:
        """One gradient step for each actor in ``actors`` (default: all) on a batch of episodes."""
        data = self.stack(rollouts)
        self.step_actors(data, self.advantages(rollouts), actors)
        self.updates_done += 1

    def step_actors(self, data: dict[str, torch.Tensor], adv: torch.Tensor, actors: tuple[str, ...] | None = None) -> None:
        """One Adam step per actor on ``−mean_t log π_actor(a_t|s_t)·adv_t`` (minus an entropy bonus)."""
        n = len(adv)
        for name in actors or tuple(self.policy.actors):
            opt = self.optimizers[name]
            opt.zero_grad()
            for mb in minibatches(n, self.config.minibatch):
                dist = self.policy.distribution(name, data["maps"][mb], data["scalars"][mb], self.prepared)
                logp = dist.log_prob(self.policy.targets(data["actions"][mb])[name])
                loss = -(logp * adv[mb]).sum() / n - self.config.entropy_coef * dist.entropy().sum() / n
                loss.backward()
            opt.step()

    def extra_state(self):
        """The episodes of an unfinished batch (a checkpoint written mid-batch resumes exactly too)."""
        return {"batch": [rollout_state(r) for r in self.batch]}

    def load_extra_state(self, state) -> None:
        self.batch = [rollout_from_state(r) for r in state["batch"]]


class PGMultiAgent(PolicyGradient):
    """``pg-ma``: dual-actor PG, φ1 for speed and φ2 for angle."""

    name = "pg-ma"
    display_name = "PG-MA"
    factored = True


class PGSingleAgent(PolicyGradient):
    """``pg-sa``: one actor over the flattened joint action."""

    name = "pg-sa"
    display_name = "PG-SA"
    factored = False
