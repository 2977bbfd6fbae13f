"""Actors over the factored action: two networks ("MA", paper §5.1) or one over the joint action ("SA").

An :class:`ActorSet` holds named :class:`Actor` networks, each the paper's
torso with a logits head:

* ``factored`` ("MA"): ``speed`` (φ1, ``n_speeds`` logits) and ``angle``
  (φ2, ``n_angles`` logits); π(f, a | s) = π_φ1(f | s)·π_φ2(a | s), so the
  joint log-probability is the sum of the two heads' (appendix);
* ``joint`` ("SA"): one actor over ``n_speeds · n_angles`` flat actions
  (speed-major, :func:`videodrive.envs.layout.flatten_action`).

Actions are always stored in the env's form ``(speed, angle index)``.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical

from videodrive.agents.network import NetworkConfig, Torso
from videodrive.agents.numpy_acting import NumpyActing
from videodrive.agents.sampling import pick, pick_approximate
from videodrive.envs.layout import unflatten_action


class Actor(nn.Module):
    """The torso plus a linear head giving ``n`` action logits."""

    def __init__(self, map_shape: tuple[int, int, int], n: int, config: NetworkConfig):
        super().__init__()
        self.torso = Torso(map_shape, config)
        self.logits = nn.Linear(self.torso.out_features, n)

    def forward(self, maps: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        return self.logits(self.torso(maps, scalars))

    def forward_prepared(self, prepared: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """Logits of maps already through :func:`~videodrive.agents.network.prepare_maps`."""
        return self.logits(self.torso.forward_prepared(prepared, scalars))


class Critic(nn.Module):
    """The torso plus a linear head giving the state value V(s)."""

    def __init__(self, map_shape: tuple[int, int, int], config: NetworkConfig):
        super().__init__()
        self.torso = Torso(map_shape, config)
        self.value = nn.Linear(self.torso.out_features, 1)

    def forward(self, maps: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        return self.value(self.torso(maps, scalars)).squeeze(-1)

    def forward_prepared(self, prepared: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """V(s) of maps already through :func:`~videodrive.agents.network.prepare_maps`."""
        return self.value(self.torso.forward_prepared(prepared, scalars)).squeeze(-1)


class ActorSet(nn.Module):
    """The actors of a factored ("MA") or joint ("SA") policy; see the module docstring."""

    def __init__(self, map_shape: tuple[int, int, int], n_speeds: int, n_angles: int, factored: bool, config: NetworkConfig):
        super().__init__()
        self.factored = factored
        self.n_angles = n_angles
        sizes = {"speed": n_speeds, "angle": n_angles} if factored else {"joint": n_speeds * n_angles}
        self.actors = nn.ModuleDict({name: Actor(map_shape, n, config) for name, n in sizes.items()})
        self.numpy_acting = NumpyActing({name: (actor.torso, actor.logits) for name, actor in self.actors.items()})

    @torch.no_grad()
    def scale_heads(self, scale: float) -> None:
        """Scale every actor's logits layer by ``scale`` and zero its bias (an initialisation: see ``PGConfig``)."""
        for actor in self.actors.values():
            actor.logits.weight.mul_(scale)
            actor.logits.bias.zero_()

    def targets(self, actions: torch.Tensor) -> dict[str, torch.Tensor]:
        """Each actor's action index of env-form actions ``(B, 2)``."""
        if self.factored:
            return {"speed": actions[:, 0], "angle": actions[:, 1]}
        return {"joint": actions[:, 0] * self.n_angles + actions[:, 1]}

    def logits(self, name: str, maps: torch.Tensor, scalars: torch.Tensor, prepared: bool = False) -> torch.Tensor:
        """Actor ``name``'s logits for a batch of raw maps, or of prepared ones (``prepared=True``)."""
        actor = self.actors[name]
        return actor.forward_prepared(maps, scalars) if prepared else actor(maps, scalars)

    def distribution(self, name: str, maps: torch.Tensor, scalars: torch.Tensor, prepared: bool = False) -> Categorical:
        """π_name(· | s) of actor ``name`` for a batch of states; its ``log_prob`` of :meth:`targets` is log π_name(a | s).

        For MA the joint log-probability is the sum over the two actors' (the appendix's decomposition).
        """
        return Categorical(logits=self.logits(name, maps, scalars, prepared))

    @torch.no_grad()
    def act(self, maps: torch.Tensor, scalars: torch.Tensor, deterministic: bool, generator: torch.Generator | None,
            prepared: bool = False) -> torch.Tensor:
        """Env-form actions ``(B, 2)``: sampled with ``generator`` (on CPU, as ``torch.multinomial`` draws), or the
        most likely. On one prepared map numpy computes the logits where it is faster
        (:mod:`~videodrive.agents.numpy_acting`); :func:`~videodrive.agents.sampling.pick_approximate` then decides
        from torch's logits any pick that rounding could turn, so the actions and the generator's state are torch's."""
        fast = self.numpy_acting.for_maps(maps) if prepared else None
        approximate = fast.logits(maps.numpy(), scalars.numpy()) if fast is not None else None
        picks: dict[str, list[int]] = {}
        for name in self.actors:
            def exact(name=name) -> torch.Tensor:
                return self.logits(name, maps, scalars, prepared).cpu()

            if approximate is None:
                picks[name] = pick(exact(), deterministic, generator).tolist()
            else:
                picks[name] = pick_approximate(approximate[name], deterministic, generator, exact)
        if self.factored:
            rows = list(zip(picks["speed"], picks["angle"]))
        else:
            rows = [unflatten_action(flat, self.n_angles) for flat in picks["joint"]]
        return torch.from_numpy(np.array(rows, dtype=np.int64).reshape(-1, 2))
