"""Named hyper-parameter presets of the learners (docs/design.md#agents).

* ``paper``: the paper's settings (§7): γ = 0.99, lr = 5e-6, ≤ 1500 episodes,
  the full network on the w = 224 map — the config dataclasses' defaults.
* ``fast``: the same algorithms with a network small enough for a laptop CPU:
  the map average-pooled 4× first (224² → 56²), two conv blocks (8, 16
  channels; 56² flattens to 16·11·11 = 1936), one fully connected layer of 64
  instead of 2000 → 500, 32 features (the scalar attention unchanged); and a
  learning rate of 1e-3 so that a few hundred episodes show learning. It
  takes maps of w ≥ 64.
* ``lean``: ``fast`` with each conv strided 2 instead of followed by a 2×2
  max-pool (``conv_stride=2, max_pool=False``): the same sides (at w = 224:
  56² → 26² → 11², 1936 features) for a quarter of the convolutions' work, and
  every other setting ``fast``'s. The ``default`` profile runs it;
  ``paper-fast`` and ``generalise`` keep ``fast``, whose stores were made with it.
* ``tuned``: ``paper`` with lr 1e-4 for the paper's learners (the SB3
  references keep their SB3 learning rates).

Why each preset is what it is — the learning checks and speed measurements that
chose ``fast``'s network, ``lean``'s strided convolutions and ``tuned``'s
learning rate — is in docs/measurements.md#the-learners-presets.

Every result records the preset that produced it; ``make_agent(..., preset=...,
**overrides)`` applies keyword overrides on top.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from videodrive.agents.network_config import NetworkConfig
from videodrive.envs.errors import ConfigError

#: The ``fast`` preset's network (see the module docstring).
FAST_NETWORK = NetworkConfig(conv_channels=(8, 16), pool_input=4, fc=(64,), out_features=32)

#: The ``lean`` preset's network: ``fast``'s with each conv strided 2 instead of max-pooled after (see the docstring).
LEAN_NETWORK = NetworkConfig(conv_channels=(8, 16), pool_input=4, conv_stride=2, max_pool=False, fc=(64,), out_features=32)

#: Who a preset's overrides apply to besides an agent's own name: every agent, or the paper's five learners.
ALL_AGENTS = "*"
PAPER_LEARNERS = "paper-learners"

#: preset → agent name (or :data:`ALL_AGENTS`, :data:`PAPER_LEARNERS`) → config overrides.
PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    "paper": {},
    "fast": {
        ALL_AGENTS: {"network": FAST_NETWORK, "lr": 1e-3},
        "dueling-dqn-sa": {"eps_decay_steps": 4000, "learning_starts": 256, "train_freq": 16, "target_update": 10},
        "sb3-ppo": {"lr": 3e-4},
        "sb3-a2c": {"lr": 7e-4},
        "sb3-dqn": {
            "algo": {"buffer_size": 5000, "batch_size": 128, "learning_starts": 256, "train_freq": 16,
                     "target_update_interval": 160, "exploration_steps": 4000},
        },
    },
    "tuned": {PAPER_LEARNERS: {"lr": 1e-4}},
}
PRESETS["lean"] = {**PRESETS["fast"], ALL_AGENTS: {**PRESETS["fast"][ALL_AGENTS], "network": LEAN_NETWORK}}


def preset_config(agent_cls: type, preset: str, **overrides: Any):
    """The config of ``agent_cls`` (its ``Config`` dataclass) under ``preset``, with ``overrides`` on top.

    A preset's entries apply in this order: :data:`ALL_AGENTS`, :data:`PAPER_LEARNERS` (when the agent is one
    of the paper's learners), the agent's own name; keys the agent's config does not have are skipped.
    """
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; choose one of {sorted(PRESETS)}")
    config_cls, agent = agent_cls.Config, agent_cls.name
    valid = {f.name for f in fields(config_cls)}
    unknown = sorted(set(overrides) - valid)
    if unknown:
        raise ConfigError(f"unknown {agent} setting(s) {unknown}; valid settings are {sorted(valid)}")
    table = PRESETS[preset]
    groups = [ALL_AGENTS, *([PAPER_LEARNERS] if agent_cls.paper_learner else []), agent]
    values = {k: v for group in groups for k, v in table.get(group, {}).items()}
    values = {k: v for k, v in values.items() if k in valid}
    values.update(overrides)
    return config_cls(**values)
