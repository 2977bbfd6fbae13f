"""The sizes of the paper's network (:class:`NetworkConfig`) and the map sizes they accept.

Kept apart from :mod:`videodrive.agents.network` so that presets and the
command line can name and check them without importing torch.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class NetworkConfig:
    """Sizes of the paper's torso (defaults: the paper's)."""

    conv_channels: tuple[int, ...] = (8, 16, 32, 64)  # one 5×5 conv + 2×2 max-pool each
    kernel: int = 5
    conv_stride: int = 1  # each conv's stride (the paper's: 1)
    max_pool: bool = True  # a 2×2 max-pool after each conv (the paper's); False with conv_stride 2 halves the side alike
    pool_input: int = 1  # average-pool the map by this factor first (1: the full map)
    fc: tuple[int, ...] = (2000, 500)  # fully connected layers after the flattened conv features
    embedding: int = 10  # e: embedding size of each scalar
    attention: int = 10  # d: attention size of eq. 1
    out_features: int = 100  # features handed to the heads


def conv_output_size(size: int, config: NetworkConfig) -> int:
    """Side of the last conv block's output for a map side ``size`` (≤ 0: the map is too small)."""
    size //= config.pool_input
    for _ in config.conv_channels:
        size = (size - config.kernel) // config.conv_stride + 1
        if config.max_pool:
            size //= 2
        if size <= 0:
            return 0
    return size


def min_map_size(config: NetworkConfig) -> int:
    """The smallest square map side the conv stack of ``config`` accepts."""
    size = 1
    for _ in config.conv_channels:
        size = ((2 * size if config.max_pool else size) - 1) * config.conv_stride + config.kernel
    return size * config.pool_input
