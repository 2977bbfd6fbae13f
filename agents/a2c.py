"""Advantage actor-critic (paper §5.1 B): ``a2c-ma`` (dual actor, single critic) and ``a2c-sa``.

Read top to bottom:

1. play K episodes (``episodes_per_update``) with the current actors, no gradients;
2. the critic V_ψ evaluates every visited state and each episode's last next
   state in one batched pass; the TD(0) advantage is
   ``A_t = r_t + γ·V(s_{t+1}) − V(s_t)`` (V = 0 past a terminal state; an
   episode cut at the end of its chunk bootstraps from V of its last state);
3. the critic takes one Adam step on ``mean_t (V(s_t) − (r_t + γ·V(s_{t+1})))²``
   (the target held fixed), and each actor one step on its own
   ``−mean_t log π(·|s_t)·A_t`` (MA: φ1 speed, φ2 angle; SA: the joint actor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from videodrive.agents.learner import Rollout, minibatches
from videodrive.agents.pg import PGConfig, PolicyGradient
from videodrive.agents.policy import Critic
from videodrive.agents.returns import next_values, td_advantages, td_targets


@dataclass(frozen=True)
class A2CConfig(PGConfig):
    """A2C hyper-parameters (defaults: the paper's; one update per episode)."""

    episodes_per_update: int = 1
    value_coef: float = 1.0  # weight of the critic's MSE (the critic has its own network and optimiser)


class ActorCritic(PolicyGradient):
    """A2C: the PG actors with a state-value critic giving TD(0) advantages."""

    Config = A2CConfig
    pair = ("a2c-ma", "a2c-sa")

    def build(self) -> None:
        super().build()
        self.critic = Critic(self.map_shape, self.config.network)

    def modules(self):
        return {**super().modules(), "critic": self.critic}

    def update(self, rollouts: list[Rollout], actors: tuple[str, ...] | None = None) -> None:
        data = self.stack(rollouts)
        n = len(data["rewards"])
        # V(s_t) for every step and V of each episode's last next state, in one pass; when they fit in
        # one minibatch that pass also carries the critic's gradient (no second forward).
        last_maps, last_scalars = self.tensors({"map": np.stack([r.last_map for r in rollouts]),
                                                "scalars": np.stack([r.last_scalars for r in rollouts])})
        all_maps, all_scalars = torch.cat([data["maps"], last_maps]), torch.cat([data["scalars"], last_scalars])
        single_pass = len(all_maps) <= self.config.minibatch
        with torch.set_grad_enabled(single_pass):
            v_all = torch.cat([self.run(self.critic, all_maps[mb], all_scalars[mb])
                               for mb in minibatches(len(all_maps), self.config.minibatch)])
        values, v_last = v_all[:n].detach(), v_all[n:].detach()
        lengths = [len(r.rewards) for r in rollouts]
        v_next = next_values(values, v_last, lengths)
        terminated = torch.zeros(n, device=self.device)  # 1 on the last step of an episode that terminated
        terminated[torch.as_tensor(np.cumsum(lengths) - 1, device=self.device)] = torch.tensor(
            [float(r.terminated) for r in rollouts], device=self.device
        )
        gamma = self.config.gamma
        targets = td_targets(data["rewards"], v_next, terminated, gamma)
        adv = td_advantages(data["rewards"], values, v_next, terminated, gamma)
        if self.config.normalize_advantages and n > 1:
            adv = adv / (adv.std() + 1e-8)

        # Critic: MSE against the fixed Bellman targets.
        opt = self.optimizers["critic"]
        opt.zero_grad()
        if single_pass:
            (self.config.value_coef * ((v_all[:n] - targets) ** 2).sum() / n).backward()
        else:
            for mb in minibatches(n, self.config.minibatch):
                loss = ((self.run(self.critic, data["maps"][mb], data["scalars"][mb]) - targets[mb]) ** 2).sum() / n
                (self.config.value_coef * loss).backward()
        opt.step()

        self.step_actors(data, adv, actors)  # each actor with its own log-probability
        self.updates_done += 1


class A2CMultiAgent(ActorCritic):
    """``a2c-ma``: dual-actor (speed φ1, angle φ2), single-critic A2C."""

    name = "a2c-ma"
    display_name = "A2C-MA"
    factored = True


class A2CSingleAgent(ActorCritic):
    """``a2c-sa``: one joint actor plus a critic."""

    name = "a2c-sa"
    display_name = "A2C-SA"
    factored = False


