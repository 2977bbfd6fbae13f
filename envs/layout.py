"""The observation and action layout shared by every videodrive environment.

The video env and the highway-env adapters expose the same spaces, so that the
same agents run unchanged on both worlds (``docs/design.md#action``, ``#state``).
This module is the one place that defines them:

* action: ``MultiDiscrete([f_max + 1, 17])`` — speed ``f`` (frames advanced, or
  the adapter's longitudinal choice) and an angle index ``a`` with
  ``theta = ANGLES_DEG[a]`` (10°, 20°, …, 170°);
* the flat action of single-agent algorithms: ``i = f * n_angles + a``
  (speed-major), see :func:`flatten_action` / :func:`unflatten_action`;
* observation: ``Dict(map=uint8 (2, H, W), scalars=float32 (6,))`` with the six
  scalars of :data:`SCALAR_NAMES`, normalised by :func:`encode_scalars`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from gymnasium import spaces

from videodrive.envs.errors import ActionError

#: The 17 steering angles of the paper, in degrees (90° = straight up the image).
ANGLES_DEG: tuple[int, ...] = tuple(range(10, 171, 10))
N_ANGLES = len(ANGLES_DEG)
#: Index of 90° (straight ahead) in :data:`ANGLES_DEG`.
STRAIGHT_INDEX = ANGLES_DEG.index(90)

#: Order of the six state scalars (paper §4.2, docs/design.md#state).
SCALAR_NAMES: tuple[str, ...] = ("x", "f", "theta", "l_lane", "r_lane", "theta_lane")
N_SCALARS = len(SCALAR_NAMES)


class Scalars(NamedTuple):
    """The six state scalars in their natural units (px, frames, degrees)."""

    x: float
    f: float
    theta: float
    l_lane: float
    r_lane: float
    theta_lane: float


def angle_of(index: int) -> int:
    """Steering angle in degrees of an angle index 0..16."""
    return ANGLES_DEG[index]


def angle_index(theta_deg: float) -> int:
    """Index of the action angle nearest to ``theta_deg`` (clipped to 10°..170°)."""
    return int(np.clip(round((theta_deg - ANGLES_DEG[0]) / 10.0), 0, N_ANGLES - 1))


def action_space(n_speeds: int, n_angles: int = N_ANGLES) -> spaces.MultiDiscrete:
    """The factored action space: ``[speed, angle index]``."""
    return spaces.MultiDiscrete([n_speeds, n_angles])


def observation_space(height: int, width: int) -> spaces.Dict:
    """The observation space: a 2-channel uint8 map and the six normalised scalars."""
    return spaces.Dict(
        {
            "map": spaces.Box(0, 255, shape=(2, height, width), dtype=np.uint8),
            "scalars": spaces.Box(0.0, 1.0, shape=(N_SCALARS,), dtype=np.float32),
        }
    )


def encode_scalars(s: Scalars, w: float, f_max: int) -> np.ndarray:
    """Normalise the six scalars into [0, 1]: x, l, r by ``w``; f by ``f_max``; angles by 180°.

    Values outside [0, 1] (a lane extrapolated outside the frame) are clipped, so
    the observation always lies in its space; ``info`` keeps the raw values.
    """
    v = np.array(
        (s.x / w, s.f / f_max, s.theta / 180.0, s.l_lane / w, s.r_lane / w, s.theta_lane / 180.0),
        dtype=np.float32,
    )
    return np.clip(v, 0.0, 1.0, out=v)


def decode_scalars(v: np.ndarray, w: float, f_max: int) -> Scalars:
    """Inverse of :func:`encode_scalars` (up to its clipping)."""
    return Scalars(
        float(v[0]) * w,
        float(v[1]) * f_max,
        float(v[2]) * 180.0,
        float(v[3]) * w,
        float(v[4]) * w,
        float(v[5]) * 180.0,
    )


def parse_action(action, f_max: int, space: spaces.Space) -> tuple[int, int]:
    """``(speed, angle index)`` of an action of ``MultiDiscrete([f_max + 1, 17])``, or an :class:`ActionError` saying
    what is wrong with it and what ``space`` (the env's action space, for the message) takes."""
    try:
        f, a = action
        fi, ai = int(f), int(a)
    except (TypeError, ValueError):
        raise ActionError(
            f"action {action!r} is not a pair [speed, angle index]; this env's action space is {space}"
        ) from None
    if fi != f or ai != a or not (0 <= fi <= f_max and 0 <= ai < N_ANGLES):
        raise ActionError(
            f"action {action!r} is out of range: speed must be an integer in 0..{f_max} and angle index "
            f"in 0..{N_ANGLES - 1} (θ = 10°·(index + 1)); flat actions need the FlattenAction wrapper"
        )
    return fi, ai


def flatten_action(speed: int, angle: int, n_angles: int = N_ANGLES) -> int:
    """Flat index of a factored action, speed-major: ``speed * n_angles + angle``."""
    return int(speed) * n_angles + int(angle)


def unflatten_action(index: int, n_angles: int = N_ANGLES) -> tuple[int, int]:
    """Factored ``(speed, angle index)`` of a flat action index."""
    return divmod(int(index), n_angles)


def steer_index(theta_deg: float, n_angles: int = N_ANGLES) -> int:
    """Index of the steering choice nearest to ``theta_deg`` in an angle dimension of ``n_angles``.

    With the paper's 17 angles this is :func:`angle_index`. Coarser steering
    dimensions (an adapter's {right, straight, left}) order their choices by
    increasing angle as well — index 0 steers furthest right (smallest θ) — and
    ``theta_deg`` picks right below 90°, left above it, straight at 90°.
    """
    if n_angles == N_ANGLES:
        return angle_index(theta_deg)
    if theta_deg < 90:
        return 0
    if theta_deg > 90:
        return n_angles - 1
    return n_angles // 2
