"""The agent's pose in the closed loop, as pure functions: pixels of the motion formula to metres across the road,
and the lanes the ego car occupies at a lateral offset.

Coordinates: the w×w working frame of :mod:`videodrive.envs.mdp` (x to the right, in pixels) and the road's
lateral offset from the ego lane's centre line (metres, + to the right, :mod:`videodrive.envs.synth.scenarios`).

See ``docs/design.md#closed-loop``.
"""

from __future__ import annotations

import math

from videodrive.envs.camera import Camera
from videodrive.envs.synth.scenarios import EGO_LANE, LANE_WIDTH_M, N_LANES, lane_centre_offset


def metres_per_pixel(camera: Camera, w: int, y: float) -> float:
    """Metres across the road per pixel of the w×w frame at row ``y``, for ``camera`` over a flat road.

    Row y of the w×w frame is source row v = y·H/w; the road there lies at depth Z = f·h/(v − v0), where one source
    pixel spans Z/f = h/(v − v0) metres, and one w×w pixel W/w source pixels (the ground-plane model the synthetic
    renderer draws with, :mod:`videodrive.envs.camera`). The focal length cancels.

    :raises ValueError: ``y`` at or above the horizon (no road there).
    """
    dv = y * camera.height / w - camera.v0
    if dv <= 0:
        raise ValueError(f"row {y} of the {w}×{w} frame is at or above the horizon: no road to move across there")
    return camera.mount_height_m / dv * camera.width / w


def lane_of(offset_m: float) -> int:
    """The lane (0 = left-most) at lateral ``offset_m`` from the ego lane's centre, the outer lanes extended beyond
    the road's edges."""
    lane = EGO_LANE + math.floor(offset_m / LANE_WIDTH_M + 0.5)
    return min(max(lane, 0), N_LANES - 1)


def occupied_lanes(offset_m: float, width_m: float) -> tuple[int, int]:
    """(left lane, right lane) a car ``width_m`` wide centred at ``offset_m`` covers: one lane twice, or the two
    lanes of the line it sits astride."""
    return lane_of(offset_m - width_m / 2), lane_of(offset_m + width_m / 2)


def lane_lines(lane: int) -> tuple[float, float]:
    """The lateral offsets (m from the ego lane's centre) of the two painted lines that bound ``lane``: (left, right)."""
    centre = lane_centre_offset(lane)
    return centre - LANE_WIDTH_M / 2, centre + LANE_WIDTH_M / 2
