"""The paper's feature network (§4.2, eq. 1): a CNN on the map plus attention over the six scalars.

:class:`Torso` turns a batch of observations ``{"map": (B, 2, H, W) uint8,
"scalars": (B, 6) float}`` into ``(B, out_features)`` features; the learners put
their heads (logits, values, advantages) on top. Sizes live in the frozen
:class:`NetworkConfig`, so a preset can shrink the network
(docs/design.md#agents):

* map branch: 4 × (conv 5×5, no padding → ReLU → 2×2 max-pool) with 8, 16, 32,
  64 channels; at 224² that flattens to 64·10·10 = 6400; then fully connected
  6400 → 2000 → 500 (ReLU). A uint8 map is scaled to [0, 1] here. A preset may
  stride the convs instead of pooling after them (``conv_stride=2, max_pool=False``:
  each block halves the side as a conv + pool does, at a quarter of the conv's work).
* scalar branch (eq. 1): scalar i gets its own affine embedding
  ``E_i(s) = s·u_i + v_i ∈ R^e`` (e = 10); its score is
  ``c_i = Vᵀ tanh(W E_i + b)`` (W ∈ R^{d×e}, b, V ∈ R^d, d = 10), the weights
  are ``softmax(c)`` over the six, and the six embeddings, each scaled by its
  weight, are concatenated (6·e = 60).
* the two branches are concatenated and mapped to ``out_features`` = 100 (ReLU).

Preparing the map — scaling uint8 to [0, 1] and the ``pool_input`` average-pool — is the same for every
network of an agent, so :func:`prepare_maps` does it once per observation and each network's
``forward_prepared`` starts after it. ``forward`` on a raw map runs the layers of ``cnn`` as listed, the plain
form (the benchmark's reference path); ``forward_prepared`` computes the same numbers, bit for bit, more cheaply:
each conv block as conv → 2×2 max-pool → ReLU (ReLU is monotone and pooling picks one input, so the order does
not change a value or a gradient; ReLU then touches a quarter of the values), pooled by :func:`max_pool_2x2`.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from gymnasium import spaces
from torch import nn

from videodrive.agents.network_config import NetworkConfig, conv_output_size, min_map_size
from videodrive.envs.errors import SpaceError
from videodrive.envs.layout import N_SCALARS


def map_shape(observation_space: spaces.Space, config: NetworkConfig) -> tuple[int, int, int]:
    """``(channels, H, W)`` of the map in ``observation_space``, checked against the network's needs.

    Raises :class:`~videodrive.envs.errors.SpaceError` naming the space and what
    is expected when it is not the videodrive layout or the map is too small.
    """
    expected = f"Dict(map=Box(uint8, (2, H, W)), scalars=Box(float32, ({N_SCALARS},))) with H, W ≥ {min_map_size(config)}"
    if not isinstance(observation_space, spaces.Dict) or set(observation_space.spaces) != {"map", "scalars"}:
        raise SpaceError(f"the observation space {observation_space} does not fit the paper's network; expected {expected}")
    m, s = observation_space["map"], observation_space["scalars"]
    if not isinstance(m, spaces.Box) or len(m.shape) != 3 or not isinstance(s, spaces.Box) or s.shape != (N_SCALARS,):
        raise SpaceError(f"the observation space {observation_space} does not fit the paper's network; expected {expected}")
    c, h, w = (int(n) for n in m.shape)
    if min(conv_output_size(h, config), conv_output_size(w, config)) <= 0:
        raise SpaceError(
            f"the observation map {m.shape} is too small for the network's {len(config.conv_channels)} conv blocks "
            f"(pool_input={config.pool_input}); expected {expected}; use a larger w or a preset with fewer blocks"
        )
    return c, h, w


class ScalarAttention(nn.Module):
    """Eq. 1: embed each scalar, score it, and concatenate the softmax-weighted embeddings."""

    def __init__(self, n_scalars: int = N_SCALARS, embedding: int = 10, attention: int = 10):
        super().__init__()
        self.scale = nn.Parameter(torch.randn(n_scalars, embedding) * 0.5)  # u_i
        self.shift = nn.Parameter(torch.zeros(n_scalars, embedding))  # v_i
        self.W = nn.Linear(embedding, attention)  # W and b
        self.V = nn.Linear(attention, 1, bias=False)  # V
        self.out_features = n_scalars * embedding

    def weights(self, scalars: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(embeddings (B, 6, e), softmax weights ĉ (B, 6))`` of a batch of scalars (B, 6)."""
        emb = scalars.unsqueeze(-1) * self.scale + self.shift
        scores = self.V(torch.tanh(self.W(emb))).squeeze(-1)
        return emb, torch.softmax(scores, dim=-1)

    def forward(self, scalars: torch.Tensor) -> torch.Tensor:
        emb, w = self.weights(scalars)
        return (emb * w.unsqueeze(-1)).flatten(1)


def prepare_maps(maps: torch.Tensor, pool: int) -> torch.Tensor:
    """What a torso's conv stack consumes of a batch of maps: uint8 ones scaled to [0, 1] (float ones, such as
    SB3 hands its extractor, are taken as scaled already), then average-pooled by ``pool``; with ``pool == 1``
    the map itself (a uint8 map's scaling, cheap, stays in the forward pass), so a prepared map never takes more
    memory than the raw one."""
    if pool == 1:
        return maps
    return F.avg_pool2d(maps.float() / 255.0 if maps.dtype == torch.uint8 else maps, pool)


def max_pool_2x2(x: torch.Tensor) -> torch.Tensor:
    """``F.max_pool2d(x, 2)`` (floor mode: an odd last row or column is dropped), the same values bit for bit.

    Where no gradient is wanted (acting, target values) it is the elementwise maximum of the four strided
    corners of the windows, several times faster than ``F.max_pool2d`` on one CPU thread
    (docs/measurements.md#the-fast-paths). With a gradient it is ``F.max_pool2d``, whose backward is the cheap one.
    """
    if torch.is_grad_enabled() and x.requires_grad:
        return F.max_pool2d(x, 2)
    h, w = x.shape[-2] // 2 * 2, x.shape[-1] // 2 * 2
    x = x[..., :h, :w]
    return torch.maximum(torch.maximum(x[..., 0::2, 0::2], x[..., 0::2, 1::2]),
                         torch.maximum(x[..., 1::2, 0::2], x[..., 1::2, 1::2]))


class Torso(nn.Module):
    """The paper's feature network for one map shape; see the module docstring."""

    def __init__(self, map_shape: tuple[int, int, int], config: NetworkConfig = NetworkConfig()):
        super().__init__()
        self.config = config
        self.map_shape = tuple(int(n) for n in map_shape)
        c, h, w = self.map_shape
        layers: list[nn.Module] = [nn.AvgPool2d(config.pool_input)] if config.pool_input > 1 else []
        for out in config.conv_channels:
            layers += [nn.Conv2d(c, out, config.kernel, stride=config.conv_stride), nn.ReLU()]
            layers += [nn.MaxPool2d(2)] if config.max_pool else []
            c = out
        layers.append(nn.Flatten())
        n = c * conv_output_size(h, config) * conv_output_size(w, config)
        if n <= 0:
            raise SpaceError(f"map {self.map_shape} is too small for this network (smallest side {min_map_size(config)})")
        for size in config.fc:
            layers += [nn.Linear(n, size), nn.ReLU()]
            n = size
        self.cnn = nn.Sequential(*layers)
        self.attention = ScalarAttention(N_SCALARS, config.embedding, config.attention)
        self.head = nn.Sequential(nn.Linear(n + self.attention.out_features, config.out_features), nn.ReLU())
        self.out_features = config.out_features

        #: The convolutions and the fully connected layers of ``cnn`` in order, as ``forward_prepared`` walks them
        #: (plain tuples: the parameters stay registered in ``cnn``).
        self.convs: tuple[nn.Conv2d, ...] = tuple(m for m in self.cnn if isinstance(m, nn.Conv2d))
        self.fcs: tuple[nn.Linear, ...] = tuple(m for m in self.cnn if isinstance(m, nn.Linear))

    def forward(self, maps: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """Features of raw maps (uint8, or float already in [0, 1]) and scalars: the layers as listed."""
        if maps.dtype == torch.uint8:
            maps = maps.float() / 255.0
        return self.head(torch.cat([self.cnn(maps), self.attention(scalars.float())], dim=1))

    def forward_prepared(self, prepared: torch.Tensor, scalars: torch.Tensor) -> torch.Tensor:
        """Features of maps already through :func:`prepare_maps` (with this torso's ``pool_input``)."""
        x = prepared.float() / 255.0 if prepared.dtype == torch.uint8 else prepared
        for conv in self.convs:
            x = torch.relu(max_pool_2x2(conv(x)) if self.config.max_pool else conv(x))
        x = x.flatten(1)
        for fc in self.fcs:
            x = torch.relu(fc(x))
        return self.head(torch.cat([x, self.attention(scalars.float())], dim=1))


def obs_to_tensors(obs: dict[str, np.ndarray], device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
    """``(maps (B, C, H, W), scalars (B, 6))`` tensors of one observation or a stacked batch."""
    maps, scalars = np.asarray(obs["map"]), np.asarray(obs["scalars"], dtype=np.float32)
    if maps.ndim == 3:
        maps, scalars = maps[None], scalars[None]
    return torch.as_tensor(maps, device=device), torch.as_tensor(scalars, device=device)


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
