"""Whether the ego lane's lines at the agent row are seen there, or extrapolated from far above it.

l_lane and r_lane (the lane reward, the off-road test) are the ego lane's
two lines at the agent row (:func:`~videodrive.envs.mdp.lane_x_at_row`
continues a line below its near end). A line whose near end is far above
that row — a short far segment, a dash seen past a gap — reaches it only
by extrapolation, and a small error in its angle becomes a large one there.
:func:`extrapolated_ego` flags such a frame; ``build_cache`` stores the
flagged frames in the cache's stats (``lanes_extrapolated_frames``), so the
uncertainty is visible, not silent.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from videodrive.envs.perception import metrics

#: A line reaches the agent row when its near end is at most this share of w above it.
EGO_REACH = 0.2


def near_gap(lane: np.ndarray, y: float) -> float:
    """How far (px) a lane's near end lies above row ``y`` (≤ 0 when the lane reaches it)."""
    return y - float(np.max(np.asarray(lane, np.float64)[:, 1]))


def extrapolated_ego(lanes: Sequence[np.ndarray], y: float, w: int, reach: float = EGO_REACH) -> bool:
    """Whether an ego line at row ``y`` is a far line extrapolated to it (its near end more than ``reach``·w above)."""
    return any(lane is not None and near_gap(lane, y) > reach * w for lane in metrics.ego_pair(lanes, y, w))
