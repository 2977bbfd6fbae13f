"""Perception: video frames → boxes, lanes and depth, written to the perception cache."""

from videodrive.envs.perception.base import NULL_PERCEPTION
from videodrive.envs.perception.pipeline import build_cache

__all__ = ["NULL_PERCEPTION", "build_cache"]
