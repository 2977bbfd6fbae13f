"""The world a closed loop plays: one scenario's road and traffic, its recorded states, and the ground truth seen
from any pose (:class:`View`, what the MDP reads of it).

:class:`Scene` starts from the world of the scenario's synthetic clip (:func:`~videodrive.envs.synth.clips.clip_world`:
same scenario and seed, same road and traffic) and keeps copies of that world as the clip records it at the frames an
episode may start from, so a reset to frame k copies a state instead of simulating k frames again. Its ground truth
is :meth:`~videodrive.envs.synth.render.Renderer.truth`: no image is drawn.
"""

from __future__ import annotations

import bisect
import copy
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from videodrive.envs import mdp
from videodrive.envs.cache import FramePerception, lane_table, theta_mode
from videodrive.envs.synth.clips import clip_world, perception_config
from videodrive.envs.synth.render import FrameTruth
from videodrive.envs.synth.scenarios import Scenario
from videodrive.envs.synth.world import World


@dataclass(frozen=True)
class View:
    """One pose's ground truth as the MDP reads it, formed as VideoDrive-v0 forms a cached frame's.

    ``maps`` the observation's (2, w, w) uint8 maps; ``boxes`` the object boxes (x1, y1, x2, y2) as plain floats;
    ``xs`` the lanes' x at the agent row, ascending; ``theta_lane``, ``left``, ``right``: θ_lane, l_lane, r_lane.
    """

    maps: np.ndarray
    boxes: list[tuple[float, float, float, float]]
    xs: list[float]
    theta_lane: float
    left: float
    right: float


def view_of(frame: FramePerception, y_agent: float, w: int, theta: str, lane_edges: str,
            lane: tuple[float, float] | None = None) -> View:
    """The :class:`View` of one frame's perception at agent row ``y_agent``: the maps as a cache stores them, the boxes
    as the env's hot path reads them, θ_lane (formed as ``theta`` says) and the lane x's as a cache's lane table
    forms them; l_lane and r_lane as ``lane_edges`` says ("lane": ``lane``, the x's of the two lines of the lane the
    episode started in; "road": :func:`~videodrive.envs.mdp.road_extremes`, "raw": the lane table's
    :func:`~videodrive.envs.mdp.lane_extremes`)."""
    table = lane_table([frame.lanes], y_agent, w, theta)
    xs = table.xs[0]
    if lane_edges == "lane":
        if lane is None:
            raise ValueError("lane_edges='lane' needs the x's of the start lane's lines (lane=(left, right))")
        left, right = lane
    elif lane_edges == "road":
        left, right = mdp.road_extremes(xs, w)
    else:
        left, right = float(table.left[0]), float(table.right[0])
    boxes = [tuple(b) for b in np.asarray(frame.boxes, np.float32).reshape(-1, 4).astype(float).tolist()]
    return View(frame.maps(), boxes, xs, float(table.theta[0]), float(left), float(right))


def copy_world(world: World) -> World:
    """A copy of ``world`` that moves on its own (its vehicles and random state copied; the road, which never changes,
    and the scenario shared)."""
    return copy.deepcopy(world, {id(world.road): world.road, id(world.scenario): world.scenario})


class Scene:
    """The world of ``scenario`` with seed ``seed`` (``scenario.frames`` frames long, as its clip), rendered at w×w.

    ``starts`` are the frames episodes start from (the chunks' first frames): the recorded world is kept at each
    one the first time it is reached.
    """

    def __init__(self, scenario: Scenario, seed: int, w: int, starts: Iterable[int]):
        self.scenario = scenario
        self.frames = scenario.frames
        world, self.renderer = clip_world(scenario, self.frames, seed, scenario.traffic, w)
        self._recorded: dict[int, World] = {0: world}
        self._starts = set(starts)
        #: How θ_lane is formed: as the caches of the synthetic clips form it.
        self.theta_mode = theta_mode(perception_config(scenario.name, self.frames, seed, scenario.traffic))

    def recorded(self, frame: int) -> World:
        """A copy of the world as the clip records it at ``frame`` (its ego driver in the ego lane), to play on."""
        if not 0 <= frame < self.frames:
            raise ValueError(f"frame {frame} is outside the scene's {self.frames} frames")
        known = sorted(self._recorded)
        at = known[bisect.bisect_right(known, frame) - 1]
        world = copy_world(self._recorded[at])
        for i in range(at + 1, frame + 1):
            world.step()
            if i in self._starts:
                self._recorded[i] = copy_world(world)
        return world

    def truth(self, world: World, x_cam: float) -> FrameTruth:
        """The ground truth of a camera at the world's ego car (``world.s_cam``), ``x_cam`` m right of the ego lane's
        centre line and facing along the road."""
        return self.renderer.truth(world.road.frame(world.s_cam, x_cam), world.s_cam, world.vehicles)

    def road_theta_lane(self, world: World, y: float) -> float:
        """θ_lane at row ``y`` (w×w) of the road's direction where the ego car is: the lanes seen from the ego lane's
        centre line (x_cam = 0, the middle of the road, where the clip's driver drives), formed as the synthetic
        caches form θ_lane; what the recorded clip's θ_lane is at this place along the road."""
        lanes = self.renderer.lanes(world.road.frame(world.s_cam, 0.0))
        return mdp.theta_lane(lanes, y, self.renderer.w, self.theta_mode)

    def line_x(self, world: World, x_cam: float, offset_m: float, y: float) -> float | None:
        """Where the painted line at lateral ``offset_m`` crosses row ``y`` (w×w) seen from the same pose as
        :meth:`truth` (:meth:`~videodrive.envs.synth.render.Renderer.line_x`: inside the frame or beside it)."""
        return self.renderer.line_x(world.road.frame(world.s_cam, x_cam), offset_m, y)

    def image(self, world: World, x_cam: float, index: int) -> np.ndarray:
        """The dashcam image (RGB uint8, source size) of the same pose; ``index`` picks the sensor-noise tile."""
        return self.renderer.render(world.road.frame(world.s_cam, x_cam), world.s_cam, world.vehicles, index)[0]
