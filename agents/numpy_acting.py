"""The networks' outputs for acting on one map, computed with numpy: the same network, without torch's cost per call.

A2C and Dueling DQN act on one map at a time, with no gradient (and PG where it plays an episode alone), and there
torch spends more on each call than on its arithmetic:
a ``lean`` actor's forward is ≈ 25 torch calls, and a batch-1 convolution costs ≈ 95 µs of which the sums are a
fraction (docs/design.md, "What a training step costs"). The same forward in numpy is a handful of matrix products
on views of the torch parameters, so it follows every Adam step and every loaded checkpoint without a copy:

* each conv is an im2col gather of its input by a precomputed index (``C·k² × OH·OW``) and one matrix product,
  then the 2×2 max-pool where the network has one (the maximum of the windows' four strided corners) and ReLU,
  after the pool as in :meth:`~videodrive.agents.network.Torso.forward_prepared`;
* an agent's networks see the same map, so the first conv's gather is made once for all of them;
* the fully connected layers, eq. 1's scalar attention, the torso's head and the linear heads on it (an actor's
  logits; a Q network's value and advantage streams, whose features are computed once) as in
  :mod:`videodrive.agents.network`.

The sums run in another order than torch's kernels, so a logit differs from torch's by float rounding (≈ 1e-8;
``tests/test_numpy_acting.py`` holds it within 1e-5 for the fast, lean and paper networks, trained or not).
:func:`videodrive.agents.sampling.pick_approximate` picks from these outputs and decides again from torch's any pick
that rounding could turn, so the actions are torch's. Nothing here is trained on: the updates are torch's.

:class:`NumpyActing` says where it is used: one map, on the CPU, parameters contiguous (not ``channels_last``),
and a first conv whose column matrix has at most :data:`MAX_COLUMNS` entries. Beyond that the gather costs more
than torch's convolution (docs/measurements.md#the-fast-paths).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
from torch import nn

from videodrive.agents.network import Torso

#: The most entries of the first conv's column matrix (``C·k² · OH·OW``) for which numpy acts: the size where
#: torch's convolution overtakes the gather (docs/measurements.md#the-fast-paths).
MAX_COLUMNS = 250_000


def im2col_index(channels: int, height: int, width: int, kernel: int, stride: int) -> tuple[np.ndarray, int, int]:
    """``(index (C·k², OH·OW), OH, OW)``: ``x.reshape(-1)[index]`` of a contiguous ``(C, H, W)`` map is the
    column matrix of a ``kernel``² convolution with ``stride`` and no padding (rows in torch's weight order
    ``(c, i, j)``, columns in the output's row-major order)."""
    out_h, out_w = (height - kernel) // stride + 1, (width - kernel) // stride + 1
    c, i, j = np.meshgrid(np.arange(channels), np.arange(kernel), np.arange(kernel), indexing="ij")
    rows = (c * height * width + i * width + j).reshape(-1)
    oi, oj = np.meshgrid(np.arange(out_h), np.arange(out_w), indexing="ij")
    cols = (oi * stride * width + oj * stride).reshape(-1)
    return (rows[:, None] + cols[None, :]).astype(np.intp), out_h, out_w


def max_pool_2x2(x: np.ndarray) -> np.ndarray:
    """2×2 max-pool of ``(..., H, W)`` in floor mode (an odd last row or column dropped), as ``F.max_pool2d``."""
    h, w = x.shape[-2] // 2 * 2, x.shape[-1] // 2 * 2
    x = x[..., :h, :w]
    return np.maximum(np.maximum(x[..., 0::2, 0::2], x[..., 0::2, 1::2]), np.maximum(x[..., 1::2, 0::2], x[..., 1::2, 1::2]))


def view(param: torch.Tensor, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """A numpy view of a contiguous CPU parameter, optionally reshaped: it shares the parameter's memory, so it
    sees every in-place update (ValueError where it would be a copy)."""
    if param.device.type != "cpu" or not param.is_contiguous():
        raise ValueError(f"a {param.device} parameter with strides {param.stride()} has no numpy view")
    return param.detach().numpy().reshape(shape if shape is not None else param.shape)


def first_columns_size(torso: Torso, prepared_shape: tuple[int, int, int]) -> int:
    """Entries of the first conv's column matrix for one prepared map of ``prepared_shape``."""
    conv = torso.convs[0]
    c, h, w = prepared_shape
    k, s = conv.kernel_size[0], conv.stride[0]
    return c * k * k * ((h - k) // s + 1) * ((w - k) // s + 1)


class NumpyTorso:
    """:meth:`~videodrive.agents.network.Torso.forward_prepared` in numpy, for maps of one prepared shape."""

    def __init__(self, torso: Torso, prepared_shape: tuple[int, int, int]):
        self.scale_uint8 = torso.config.pool_input == 1  # a prepared map is then the raw uint8 map
        self.max_pool = torso.config.max_pool
        self.convs = []  # (index, weight (O, C·k²), bias (O, 1), OH, OW) per conv
        c, h, w = prepared_shape
        for conv in torso.convs:
            index, oh, ow = im2col_index(c, h, w, conv.kernel_size[0], conv.stride[0])
            weight = view(conv.weight, (conv.out_channels, -1))
            self.convs.append((index, weight, view(conv.bias, (conv.out_channels, 1)), oh, ow))
            c, h, w = conv.out_channels, (oh // 2 if self.max_pool else oh), (ow // 2 if self.max_pool else ow)
        self.fcs = [(view(fc.weight).T, view(fc.bias)) for fc in torso.fcs]
        att = torso.attention
        self.attention = (view(att.scale), view(att.shift), view(att.W.weight).T, view(att.W.bias), view(att.V.weight).T)
        head = torso.head[0]
        self.head = (view(head.weight).T, view(head.bias))

    def first_columns(self, prepared: np.ndarray) -> np.ndarray:
        """The first conv's column matrices ``(B, C·k², OH·OW)`` of a batch of prepared maps (the same for every
        torso of an agent: they share the map and the conv sizes)."""
        x = prepared.reshape(len(prepared), -1)
        if self.scale_uint8:
            x = x.astype(np.float32) / np.float32(255.0)
        return np.take(x, self.convs[0][0], axis=1)

    def features(self, columns: np.ndarray, scalars: np.ndarray) -> np.ndarray:
        """``(B, out_features)`` features from :meth:`first_columns` and the scalars ``(B, 6)``."""
        batch = len(columns)
        x = columns
        for k, (index, weight, bias, oh, ow) in enumerate(self.convs):
            cols = x if k == 0 else np.take(x.reshape(batch, -1), index, axis=1)
            x = np.matmul(weight, cols)
            x += bias
            x = x.reshape(batch, -1, oh, ow)
            if self.max_pool:
                x = max_pool_2x2(x)
            np.maximum(x, 0, out=x)  # x is this layer's own array
        x = x.reshape(batch, -1)
        for weight, bias in self.fcs:
            x = x @ weight
            x += bias
            np.maximum(x, 0, out=x)
        scale, shift, w_att, b_att, v_att = self.attention
        emb = scalars[:, :, None] * scale + shift  # (B, 6, e): E_i(s) = s·u_i + v_i
        scores = (np.tanh(emb @ w_att + b_att) @ v_att)[..., 0]  # c_i = Vᵀ tanh(W E_i + b)
        weights = np.exp(scores - scores.max(axis=1, keepdims=True))
        weights /= weights.sum(axis=1, keepdims=True)  # softmax over the six
        attended = (emb * weights[:, :, None]).reshape(batch, -1)
        weight, bias = self.head
        return np.maximum(np.concatenate([x, attended], axis=1) @ weight + bias, 0)


#: What acting reads of an agent's networks, by name: a torso and the linear head on its features (the heads of one
#: network share its torso, whose features are then computed once).
Heads = Mapping[str, tuple[Torso, nn.Linear]]


class NumpyActors:
    """Named linear heads on torsos (an actor's logits, a Q network's value and advantage streams) in numpy."""

    def __init__(self, heads: Heads, prepared_shape: tuple[int, int, int]):
        torsos = {id(torso): torso for torso, _ in heads.values()}
        self.torsos = {key: NumpyTorso(torso, prepared_shape) for key, torso in torsos.items()}
        self.heads = {name: (id(torso), view(head.weight).T, view(head.bias)) for name, (torso, head) in heads.items()}

    def logits(self, prepared: np.ndarray, scalars: np.ndarray) -> dict[str, np.ndarray]:
        """Each head's outputs ``(B, n)`` for a batch of prepared maps and their scalars ``(B, 6)``."""
        columns = next(iter(self.torsos.values())).first_columns(prepared)  # the torsos share the map and conv sizes
        features = {key: torso.features(columns, scalars) for key, torso in self.torsos.items()}
        return {name: features[key] @ weight + bias for name, (key, weight, bias) in self.heads.items()}


class NumpyActing:
    """Whether numpy acts for an agent's heads on a batch of maps, and the :class:`NumpyActors` it acts with, kept
    while the maps' shape and the parameters' storage stay the same (Adam and ``load_state_dict`` update them in
    place; ``.to()`` gives a parameter new storage, and new views are made)."""

    def __init__(self, heads: Heads):
        self.heads = dict(heads)
        found = {id(p): p for torso, head in self.heads.values() for p in (*torso.parameters(), *head.parameters())}
        self.parameters = list(found.values())  # listing them anew each step would cost ≈ 0.2 ms
        self.key: tuple | None = None  # (map shape, the parameters' data pointers) the kept views were made for
        self.kept: NumpyActors | None = None

    def for_maps(self, prepared: torch.Tensor) -> NumpyActors | None:
        """The :class:`NumpyActors` for the batch of prepared maps ``prepared``, or None where torch is to act:
        more than one map, a map or a parameter off the CPU, a parameter without a numpy view (``channels_last``),
        or a first conv beyond :data:`MAX_COLUMNS`."""
        if len(prepared) != 1 or prepared.device.type != "cpu" or prepared.dim() != 4:
            return None
        key = (tuple(prepared.shape[1:]), [p.data_ptr() for p in self.parameters])
        if key != self.key:
            self.key, self.kept = key, self.make(key[0])
        return self.kept

    def make(self, shape: tuple[int, int, int]) -> NumpyActors | None:
        if any(first_columns_size(torso, shape) > MAX_COLUMNS for torso, _ in self.heads.values()):
            return None
        try:
            return NumpyActors(self.heads, shape)
        except ValueError:  # a parameter off the CPU or not contiguous
            return None
