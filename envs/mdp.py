"""The MDP maths of the paper as pure functions (paper §4.3, §6.1; ``docs/design.md``).

Everything here works on plain numbers in the w×w working frame: image x to the
right, y downwards; angles in degrees anticlockwise from +x (90° = straight up
the image), converted to radians only inside trigonometric calls. The env
(:mod:`videodrive.envs.video_env`) is a thin stateful shell around these
functions, and the tests check each one against the paper's equations.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Fallback lane quantities when no lane is detected (paper §4.3), as fractions of w.
FALLBACK_LEFT = 0.2
FALLBACK_RIGHT = 0.8
FALLBACK_ANGLE = 90.0

#: Termination reasons reported in ``info["termination"]``.
COLLISION = "collision"
OFF_ROAD = "off_road"
REST = "rest"
END_OF_CHUNK = "end_of_chunk"

#: The endings that are infractions: what the ``progress`` reward charges a penalty on and the driving score counts.
INFRACTION_ENDINGS = (COLLISION, OFF_ROAD, REST)


# --------------------------------------------------------------------------- lanes


def lane_angle(lane: np.ndarray) -> float:
    """Angle (degrees) of the straight line from a lane's near end to its far end.

    ``lane`` is a K×2 polyline of (x, y) points ordered near to far (y
    descending). With near end (p1, q1) and far end (p2, q2) the angle is
    ``atan2(q1 - q2, p2 - p1)``: image y is flipped so that up is positive, and a
    vertical lane is 90°.

    See ``docs/design.md#lane-quantities``.
    """
    p1, q1 = float(lane[0][0]), float(lane[0][1])
    p2, q2 = float(lane[-1][0]), float(lane[-1][1])
    return math.degrees(math.atan2(q1 - q2, p2 - p1))


def frame_lane_angle(lanes: Sequence[np.ndarray]) -> float:
    """θ_lane of a frame: the arithmetic mean of its lanes' angles, 90° without lanes.

    See ``docs/design.md#lane-quantities``.
    """
    if len(lanes) == 0:
        return FALLBACK_ANGLE
    return float(np.mean([lane_angle(lane) for lane in lanes]))


#: How θ_lane is formed from a frame's lanes: "all" (every lane, the paper's definition) or "ego".
THETA_MODES: tuple[str, ...] = ("all", "ego")


def ego_lanes(lanes: Sequence[np.ndarray], y: float, w: float) -> list[np.ndarray]:
    """The ego lane's lines: the lane nearest the centre on each side at row ``y`` (one or none where a side has none).

    See ``docs/design.md#lane-quantities``.
    """
    best: dict[bool, tuple[float, np.ndarray]] = {}
    for lane in lanes:
        x = lane_x_at_row(lane, y)
        side = x < w / 2
        if side not in best or abs(x - w / 2) < best[side][0]:
            best[side] = (abs(x - w / 2), lane)
    return [best[s][1] for s in (True, False) if s in best]


def theta_lane(lanes: Sequence[np.ndarray], y: float, w: float, mode: str = "all") -> float:
    """θ_lane of a frame under ``mode`` (:data:`THETA_MODES`): the mean angle of all its lanes, or of the ego lane's lines.

    See ``docs/design.md#lane-quantities``.
    """
    return frame_lane_angle(ego_lanes(lanes, y, w) if mode == "ego" else lanes)


def lane_x_at_row(lane: np.ndarray, y: float) -> float:
    """x of a lane polyline at image row ``y``, interpolated inside it, extrapolated outside.

    Extrapolation continues the polyline's end segment on that side (the near
    segment below the lane, the far segment above it). A lane of one point, or
    one that is horizontal where it is needed, gives the x of its nearest point.

    See ``docs/design.md#lane-quantities``.
    """
    pts = np.asarray(lane, dtype=np.float64)
    xs, ys = pts[:, 0], pts[:, 1]
    if len(pts) == 1:
        return float(xs[0])
    order = np.argsort(ys, kind="stable")
    xs, ys = xs[order], ys[order]
    if ys[0] <= y <= ys[-1]:
        if ys[-1] == ys[0]:
            return float(xs[np.argmin(np.abs(ys - y))])
        return float(np.interp(y, ys, xs))
    if y > ys[-1]:  # below the near end: continue the near segment
        (xa, ya), (xb, yb) = (xs[-2], ys[-2]), (xs[-1], ys[-1])
    else:  # above the far end: continue the far segment
        (xa, ya), (xb, yb) = (xs[0], ys[0]), (xs[1], ys[1])
    if yb == ya:
        return float(xb if y > ys[-1] else xa)
    return float(xa + (xb - xa) * (y - ya) / (yb - ya))


def lane_extremes(xs_at_row: Sequence[float], w: float) -> tuple[float, float]:
    """(l_lane, r_lane): left-most and right-most lane x at the agent row, with fallbacks.

    Lanes left of the image centre (x < w/2) form the left side, the others the
    right side. A side with no lane takes its fallback (0.2w left, 0.8w right);
    no lane at all gives (0.2w, 0.8w) (paper §4.3).

    See ``docs/design.md#lane-quantities``.
    """
    left = [x for x in xs_at_row if x < w / 2]
    right = [x for x in xs_at_row if x >= w / 2]
    l_lane = min(left) if left else FALLBACK_LEFT * w
    r_lane = max(right) if right else FALLBACK_RIGHT * w
    return l_lane, r_lane


def road_extremes(xs_at_row: Sequence[float], w: float) -> tuple[float, float]:
    """(l_lane, r_lane) for a camera that moves with the agent: the left-most and right-most lane x at the agent row
    of all the frame's lanes, whichever side of the image centre they lie on; no lane at all gives (0.2w, 0.8w).

    With lanes on both sides of the centre this is :func:`lane_extremes`. They differ where every lane lies on one
    side: :func:`lane_extremes` gives the other side its fallback (a lane perception missed, seen from a camera in
    the lane), this keeps the outermost lane there (the camera has left the road, and the agent with it, so the
    off-road ending can see it).

    See ``docs/design.md#closed-loop``.
    """
    if len(xs_at_row) == 0:
        return FALLBACK_LEFT * w, FALLBACK_RIGHT * w
    return min(xs_at_row), max(xs_at_row)


def lane_centre(sorted_xs: Sequence[float], x: float, w: float) -> float:
    """l′ of the lane reward: the centre of the nearest lanes left and right of ``x``.

    ``sorted_xs`` are the frame's lane x positions at the agent row, ascending.
    A missing neighbour on a side takes that side's fallback (0.2w, 0.8w).

    See ``docs/design.md#lane-quantities``.
    """
    i = bisect.bisect_right(sorted_xs, x)
    left = sorted_xs[i - 1] if i > 0 else FALLBACK_LEFT * w
    right = sorted_xs[i] if i < len(sorted_xs) else FALLBACK_RIGHT * w
    return 0.5 * (left + right)


def ego_lane_centre(l_lane: float, r_lane: float) -> float:
    """l′ of the lane reward with ``lane_centre="ego"``: the middle of the lane edges, (l_lane + r_lane)/2.

    The edges are those the off-road rule keeps the agent between, so the centring term pulls an agent that has
    left the ego lane back into it, where :func:`lane_centre` would centre it in the space between the outermost
    line and the fallback beyond it.

    See ``docs/design.md#lane-centre``.
    """
    return 0.5 * (l_lane + r_lane)


#: The ways of forming l′ (``lane_centre``): the paper's nearest lines around the agent, or the ego lane's middle.
LANE_CENTRES = ("nearest", "ego")


# ---------------------------------------------------------------------- collision


def agent_box(x: float, y_agent: float, width: float, height: float) -> tuple[float, float, float, float]:
    """The agent's box (x1, y1, x2, y2), centred at (x, y_agent).

    See ``docs/design.md#intersection``.
    """
    return (x - width / 2, y_agent - height / 2, x + width / 2, y_agent + height / 2)


def max_intersection(
    box: tuple[float, float, float, float],
    objects: Sequence[tuple[float, float, float, float]],
    theta: float,
) -> float:
    """M: the largest agent–object intersection, normalised by the agent box's area.

    Each intersection is area(agent box ∩ object box) · cos(θ − 90°) (the
    paper's projection of the tilted agent onto the objects' plane, §4.3),
    divided by the agent box's area, so M ∈ [0, 1]. No objects gives 0.

    See ``docs/design.md#intersection``.
    """
    ax1, ay1, ax2, ay2 = box
    area = (ax2 - ax1) * (ay2 - ay1)
    best = 0.0
    for bx1, by1, bx2, by2 in objects:
        iw = min(ax2, bx2) - max(ax1, bx1)
        if iw <= 0.0:
            continue
        ih = min(ay2, by2) - max(ay1, by1)
        if ih <= 0.0:
            continue
        if iw * ih > best:
            best = iw * ih
    return best * math.cos(math.radians(theta - 90.0)) / area


# ------------------------------------------------------------------------- motion


def move_consistent(x: float, f: int, theta: float, theta_lane: float, k: float = 1.0) -> float:
    """New agent x in the new frame: x″ = x + k·f′·sin(θ_lane − θ′)/sin(θ′).

    The paper's eqs. 11–12 solved with the frame shifting by f′ towards the agent
    along θ_lane: an agent heading along the lane keeps its x.

    See ``docs/design.md#motion``.
    """
    return x + k * f * math.sin(math.radians(theta_lane - theta)) / math.sin(math.radians(theta))


def move_paper(x: float, f: int, theta: float, theta_lane: float, k: float = 1.0) -> float:
    """New agent x as printed in the paper (§6.1): x″ = ⌊x + k·f′·sin(θ′ + θ_lane)/sin(θ′)⌋.

    See ``docs/design.md#motion``.
    """
    return float(
        math.floor(x + k * f * math.sin(math.radians(theta + theta_lane)) / math.sin(math.radians(theta)))
    )


MOTIONS = {"consistent": move_consistent, "paper": move_paper}


# ------------------------------------------------------------------------- steering


def heading_in_image(angle: float, theta_lane: float, low: float, high: float) -> float:
    """θ′ of a steering action read in the image (the paper's, ``steering = "image"``): the action's angle itself.

    See ``docs/design.md#action``.
    """
    return float(angle)


def heading_from_lane(angle: float, theta_lane: float, low: float, high: float) -> float:
    """θ′ of a steering action read from the lane (``steering = "lane"``): θ_lane + (angle − 90°), so 90° holds the
    lane's direction and 80° turns 10° right of it, kept within the action's range [``low``, ``high``].

    See ``docs/design.md#action``.
    """
    return float(min(max(theta_lane + angle - 90.0, low), high))


STEERINGS = {"image": heading_in_image, "lane": heading_from_lane}


# ------------------------------------------------------------------------- reward


@dataclass(frozen=True)
class RewardWeights:
    """Weights and threshold of the reward (paper §7: α = β = μ = ν = 1, δ = 0.1, threshold 0.2).

    See ``docs/design.md#reward``.
    """

    alpha: float = 1.0
    beta: float = 1.0
    mu: float = 1.0
    nu: float = 1.0
    delta: float = 0.1
    threshold: float = 0.2


def lane_reward(theta: float, theta_lane: float, lane_centre_x: float, x: float, w: float, rw: RewardWeights) -> float:
    """reward_lane = μ|cos(θ′ − θ′_lane)| − μ|sin(θ′ − θ′_lane)| − ν|l′ − x′|/w.

    See ``docs/design.md#reward``.
    """
    d = math.radians(theta - theta_lane)
    return rw.mu * abs(math.cos(d)) - rw.mu * abs(math.sin(d)) - rw.nu * abs(lane_centre_x - x) / w


def step_reward(
    m: float, m_next: float, f: int, f_next: int, f_max: int, reward_lane: float, rw: RewardWeights
) -> float:
    """The paper's reward (§4.3) for a transition with intersections M (before) and M′ (after).

    If M < threshold: α(f′ − f)/f_max + β·reward_lane − δ·M′; otherwise the
    speed and lane terms change sign: −α(f′ − f)/f_max − β·reward_lane − δ·M′.

    See ``docs/design.md#reward``.
    """
    progress = rw.alpha * (f_next - f) / f_max + rw.beta * reward_lane
    if m >= rw.threshold:
        progress = -progress
    return progress - rw.delta * m_next


#: The fixed penalty of the ``progress`` reward on an ending by collision, off-road or the rest limit: a tenth of
#: what a whole route pays (see ``docs/design.md#reward-variants``).
INFRACTION_PENALTY = 0.1


def reward_paper(
    m: float, m_next: float, f: int, f_next: int, f_max: int, reward_lane: float, advanced: float, available: float,
    reference: float, termination: str | None, rw: RewardWeights,
) -> float:
    """The ``paper`` reward: :func:`step_reward`, the paper's as written (§4.3); the other arguments are unused.

    See ``docs/design.md#reward``.
    """
    return step_reward(m, m_next, f, f_next, f_max, reward_lane, rw)


def reward_frames(
    m: float, m_next: float, f: int, f_next: int, f_max: int, reward_lane: float, advanced: float, available: float,
    reference: float, termination: str | None, rw: RewardWeights,
) -> float:
    """The ``frames`` reward: the paper's with the lane term paid per frame of road, not per step.

    If M < threshold: α(f′ − f)/f_max + β·reward_lane·a/v_ref − δ·M′; otherwise the speed and lane terms change
    sign. a is the frames the step advanced (f′, or fewer on the chunk's last frame), v_ref the reference speed
    (``reference``, ⌊(f_max + 1)/2⌋), so crossing a chunk pays the same lane reward at any speed.

    See ``docs/design.md#reward-variants``.
    """
    progress = rw.alpha * (f_next - f) / f_max + rw.beta * reward_lane * advanced / reference
    if m >= rw.threshold:
        progress = -progress
    return progress - rw.delta * m_next


def reward_progress(
    m: float, m_next: float, f: int, f_next: int, f_max: int, reward_lane: float, advanced: float, available: float,
    reference: float, termination: str | None, rw: RewardWeights,
) -> float:
    """The ``progress`` reward (CaRL's form): route completion gained × lane factor × clearance, minus a fixed penalty
    on an infraction ending.

    (a / A) · clip(reward_lane, 0, 1) · (1 − M′), and − :data:`INFRACTION_PENALTY` when ``termination`` is one of
    :data:`INFRACTION_ENDINGS`. a is the frames the step advanced, A the frames the episode could advance from its
    start (``available``; a start on the last frame gains nothing). A whole route driven in the lane's middle,
    heading along it and clear of every object, pays 1.

    See ``docs/design.md#reward-variants``.
    """
    gained = advanced / available if available > 0 else 0.0
    r = gained * min(1.0, max(0.0, reward_lane)) * (1.0 - m_next)
    if termination in INFRACTION_ENDINGS:
        r -= INFRACTION_PENALTY
    return r


#: The rewards by the config key ``reward``, each called with (M, M′, f, f′, f_max, reward_lane, frames advanced,
#: frames available from the episode's start, reference speed, termination or None, weights).
REWARDS = {"paper": reward_paper, "frames": reward_frames, "progress": reward_progress}


# -------------------------------------------------------------------- termination


def termination_reason(
    m_next: float,
    x_next: float,
    agent_width: float,
    l_lane: float,
    r_lane: float,
    rest_steps: int,
    collision_threshold: float = 0.5,
    rest_limit: int = 5,
) -> str | None:
    """Why the episode ends after a step, or None (paper §4.3).

    In order: a collision (M′ > collision threshold); leaving the road (the whole
    agent box lies left of l_lane or right of r_lane); resting (f = 0 for more
    than ``rest_limit`` consecutive steps).

    See ``docs/design.md#termination``.
    """
    if m_next > collision_threshold:
        return COLLISION
    if x_next + agent_width / 2 < l_lane or x_next - agent_width / 2 > r_lane:
        return OFF_ROAD
    if rest_steps > rest_limit:
        return REST
    return None


def agent_row(w: int, agent_height: float) -> float:
    """y_agent: the fixed row of the agent's centre, at the bottom of the frame (w − H1/2 − 1).

    See ``docs/design.md#coordinates``.
    """
    return w - agent_height / 2 - 1
