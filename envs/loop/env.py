"""SynthLoop-v0: the paper's MDP (§4, §6) as a closed loop over the synthetic world.

VideoDrive-v0's agent steers a box over a recorded drive; here the camera rides with the agent. Each step the
agent's action [f′, θ′] moves the world on by f′ video frames (the traffic steps f′ times and the ego car, which
carries the camera, drives on at its own speed for f′/FPS s) and moves the ego car across the road by the motion
formula's pixels (:data:`~videodrive.envs.mdp.MOTIONS`, with θ′ measured against the current frame's θ_lane of the
road's direction, or of the agent's view: ``heading_reference``) converted to metres at the agent row through the
camera model (:func:`~videodrive.envs.loop.pose.metres_per_pixel`). The new frame's ground
truth, rendered from that pose, is the observation, and the reward and the ending are VideoDrive-v0's functions of
it (:mod:`videodrive.envs.mdp`).

Heading: the camera keeps facing along the road (its heading is the road's tangent where it stands); θ′ moves it
across the road and is the state's heading, as in VideoDrive-v0, without turning the view. That is the simplest
choice faithful to the MDP: the motion formula, the intersection's cos(θ − 90°) and the lane reward all read θ′
against the lanes of an image taken along the road, so a camera turned by θ′ would count the heading twice and
turn the lanes of the next step's motion formula with it.

The agent's box keeps its place in the image (its x is drawn at the reset and stays: the camera moves with it), so
the lanes move under it: drifting left moves them right. With ``traffic="react"`` the ego car is put in the lanes
the agent's box covers (:func:`~videodrive.envs.loop.pose.occupied_lanes`, its lateral place being the camera's
plus the box's offset from the image centre at the agent row) for the frames the world steps, so the traffic's
car-following reacts to it and the ego car follows the car ahead in those lanes; with ``"replay"`` the world steps
as the scenario's clip records it, and only the camera's lateral place is the agent's.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np

from videodrive.envs import collection, driving, layout, mdp
from videodrive.envs.chunks import training_run_stop
from videodrive.envs.errors import ResetNeeded
from videodrive.envs.loop import pose
from videodrive.envs.loop.config import make_config
from videodrive.envs.loop.scene import Scene, View, copy_world, view_of
from videodrive.envs.synth.scenarios import CAMERA, FPS, SCENARIOS
from videodrive.envs.synth.world import World

#: The camera's lateral place is kept within this many metres of the ego lane's centre (the ground the world draws:
#: median, shoulders and guard rail lie within it), as VideoDrive-v0 keeps its agent's x inside the frame.
LATERAL_LIMIT_M = 9.0


class SynthLoopEnv(gym.Env):
    """The paper's MDP over the synthetic world, closed: the agent's steering moves the view.

    Made with ``gymnasium.make("videodrive/SynthLoop-v0", **config)``, ``config`` keys those of
    :data:`~videodrive.envs.loop.config.DEFAULT_CONFIG`.

    * action: ``MultiDiscrete([f_max + 1, 17])``, observation ``{"map": uint8 (2, w, w), "scalars": float32 (6,)}``:
      VideoDrive-v0's spaces at the same config (:mod:`videodrive.envs.layout`);
    * ``info``: VideoDrive-v0's keys (``clip`` is ``synthetic:<scenario>``), ``x_cam`` (the camera's lateral
      offset from the ego lane's centre line, m), ``theta_reference`` (the θ_lane the heading is measured against,
      as ``heading_reference`` says) and, on the step that ends the episode, ``driving``.

    ``mode="train"`` resets to a random train chunk of the scenario's clip length (its chunks cut and split as
    VideoDrive-v0 cuts and splits a clip's), the world as the clip records it at the chunk's first frame, the
    camera at the clip's driver's lateral place, x uniform within l_lane and r_lane and a random angle;
    ``mode="test"`` plays the clip's length from frame 0 with θ = 90°, x = (l_lane + r_lane)/2.
    ``reset(options={"chunk": k})`` plays chunk k. The same seed gives the same episode.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(self, config: dict[str, Any] | None = None, render_mode: str | None = None, **overrides: Any):
        self.config = make_config({**(config or {}), **overrides})
        c = self.config
        self.render_mode = render_mode
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not supported; use one of {self.metadata['render_modes']}")
        scenario = SCENARIOS[c["scenario"]]
        self.clip_name = f"synthetic:{scenario.name}"
        self.n_frames: int = scenario.frames
        self.w: int = c["w"]
        self.f_max: int = c["f_max"]
        self.y_agent = mdp.agent_row(self.w, c["agent_height"])
        #: Metres across the road of one pixel at the agent row.
        self.metres_per_pixel = pose.metres_per_pixel(CAMERA, self.w, self.y_agent)
        self._move = mdp.MOTIONS[c["motion"]]
        self._steer = mdp.STEERINGS[c["steering"]]
        self._reward = mdp.REWARDS[c["reward"]]
        self._weights = mdp.RewardWeights(c["alpha"], c["beta"], c["mu"], c["nu"], c["delta"], c["threshold"])
        self._react = c["traffic"] == "react"

        self._index = collection.chunk_index(
            [self.n_frames], c["chunk_size"], c["chunk_stride"], c["max_chunks"], "chunk", c["test_fraction"],
            c["split_seed"],
        )
        self.chunks, self.train_chunks, self.test_chunks = self._index.chunks, self._index.train, self._index.test
        self._scene = Scene(scenario, c["world_seed"], self.w, [start for start, _ in self.chunks])

        self.action_space = layout.action_space(self.f_max + 1)
        self.observation_space = layout.observation_space(self.w, self.w)

        self._world: World | None = None
        self._view: View | None = None
        self._frame = self._stop = 0
        self._chunk: int | None = None
        self._x = self._x_cam = 0.0
        self._heading_reference = 90.0  # θ_lane that θ′ is measured against at the current frame (_observe)
        self._lane_lines = pose.lane_lines(pose.lane_of(0.0))
        self._f = 0
        self._theta = 90.0
        self._m = 0.0
        self._rest = 0
        self._done = True
        self._start = 0
        self._tally = driving.DrivingTally()
        self._reference_speed = driving.video_reference_speed(self.f_max)

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        c = self.config
        k = options.get("chunk")
        if k is not None:
            if not 0 <= k < len(self.chunks):
                raise ValueError(f"options['chunk']={k} is out of range; this env has {len(self.chunks)} chunks")
            start, stop = self.chunks[k]
        elif c["mode"] == "test":
            start, stop = 0, self.n_frames
        else:
            k = collection.draw_train_chunk(self.np_random, self._index, None)
            start, stop = self.chunks[k]
            if c["train_episode"] == "run":
                stop = training_run_stop(self._index.chunks, self._index.clip_of, self._index.train, k)
        self._chunk = None if k is None else int(k)
        self._world = self._scene.recorded(start)
        self._x_cam = float(self._world.x_cam)  # where the clip's driver is at the start
        self._lane_lines = pose.lane_lines(pose.lane_of(self._x_cam))  # the lane it starts in (lane_edges="lane")
        self._view = self._observe()
        left, right = self._view.left, self._view.right
        if c["mode"] == "test":
            x, theta = 0.5 * (left + right), 90.0
        else:
            x = float(self.np_random.uniform(left, right))
            theta = float(layout.ANGLES_DEG[int(self.np_random.integers(layout.N_ANGLES))])
        self._frame, self._stop, self._start = start, stop, start
        self._x, self._f, self._theta = float(np.clip(x, 0, self.w - 1)), 0, theta
        self._rest = 0
        self._done = False
        self._tally = driving.DrivingTally()
        self._m = self._intersection(self._view, theta)
        info = self._info(self._m, self._m, None, self._lane_centre(self._view))
        return self._observation(), info

    def step(self, action):
        if self._done:
            raise ResetNeeded(
                "step() called after the episode ended (or before the first reset); call env.reset() first"
            )
        f_new, a = layout.parse_action(action, self.f_max, self.action_space)
        # θ′ as `steering` reads the angle: from the θ_lane the heading is measured against at this frame
        theta_new = self._steer(float(layout.ANGLES_DEG[a]), self._heading_reference, layout.ANGLES_DEG[0], layout.ANGLES_DEG[-1])
        c = self.config
        i, last = self._frame, self._stop - 1
        truncated = i + f_new > last
        advanced = min(i + f_new, last) - i
        dx = self._move(self._x, advanced, theta_new, self._heading_reference, c["pixels_per_frame"]) - self._x
        x_cam = self._x_cam + dx * self.metres_per_pixel
        self._x_cam = float(min(max(x_cam, -LATERAL_LIMIT_M), LATERAL_LIMIT_M))
        self._advance(advanced)
        view = self._view = self._observe()
        x = self._x
        m_new = self._intersection(view, theta_new)
        l_prime = self._lane_centre(view)
        lane_r = mdp.lane_reward(theta_new, self._heading_reference, l_prime, x, self.w, self._weights)
        self._rest = self._rest + 1 if f_new == 0 else 0
        reason = mdp.termination_reason(
            m_new, x, c["agent_width"], view.left, view.right, self._rest, c["collision_threshold"], c["rest_limit"],
        )
        reward = self._reward(self._m, m_new, self._f, f_new, self.f_max, lane_r, advanced, last - self._start,
                              self._reference_speed, reason, self._weights)
        terminated = reason is not None
        if not terminated and truncated:
            reason = mdp.END_OF_CHUNK
        m_old = self._m
        self._tally.add(advanced, m_new >= c["threshold"], driving.box_in_lane(x, c["agent_width"], view.left, view.right))
        self._frame, self._f, self._theta, self._m = i + advanced, f_new, theta_new, m_new
        self._done = terminated or truncated
        info = self._info(m_old, m_new, reason, l_prime)
        if self._done:
            info[driving.INFO_KEY] = self._tally.metrics(last - self._start, self._reference_speed, reason).as_dict()
        return self._observation(), reward, terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self._world is None:
            return None
        return self._scene.image(self._world, self._x_cam, self._frame)

    def __deepcopy__(self, memo: dict[int, Any]) -> SynthLoopEnv:
        """A copy that plays its own episodes in the same scene (shared: its recorded states are the same for every
        copy), with its own world, random state and tally."""
        new = copy.copy(self)
        memo[id(self)] = new
        new.config = copy.deepcopy(self.config, memo)
        new._np_random = copy.deepcopy(self._np_random, memo)
        new._tally = copy.deepcopy(self._tally, memo)
        new._world = None if self._world is None else copy_world(self._world)
        return new

    # -------------------------------------------------------------- helpers
    def _advance(self, frames: int) -> None:
        """Step the world ``frames`` frames; with ``traffic="react"`` the ego car in the lanes the agent's box covers."""
        world = self._world
        if self._react and frames:
            offset = self._x_cam + (self._x - self.w / 2) * self.metres_per_pixel
            world.set_ego_lanes(*pose.occupied_lanes(offset, world.ego.width))
        for _ in range(frames):
            world.step()

    def _observe(self) -> View:
        """The ground truth of the current pose, as the MDP reads it; and the θ_lane the agent's heading is measured
        against there (``heading_reference``)."""
        truth = self._scene.truth(self._world, self._x_cam)
        edges = self.config["lane_edges"]
        lane = self._start_lane_x() if edges == "lane" else None
        view = view_of(truth.perception(), self.y_agent, self.w, self._scene.theta_mode, edges, lane)
        road = self.config["heading_reference"] == "road"
        self._heading_reference = self._scene.road_theta_lane(self._world, self.y_agent) if road else view.theta_lane
        return view

    def _start_lane_x(self) -> tuple[float, float]:
        """The x's at the agent row of the two lines of the lane the episode started in, from the current pose (a
        line the road's sampling does not reach at that row takes the paper's fallback of its side)."""
        left, right = (self._scene.line_x(self._world, self._x_cam, offset, self.y_agent) for offset in self._lane_lines)
        return (mdp.FALLBACK_LEFT * self.w if left is None else left,
                mdp.FALLBACK_RIGHT * self.w if right is None else right)

    def _lane_centre(self, view: View) -> float:
        """l′ of the view for the agent's x, as ``lane_centre`` forms it (docs/design.md#lane-centre)."""
        if self.config["lane_centre"] == "ego":
            return mdp.ego_lane_centre(view.left, view.right)
        return mdp.lane_centre(view.xs, self._x, self.w)

    def _intersection(self, view: View, theta: float) -> float:
        c = self.config
        box = mdp.agent_box(self._x, self.y_agent, c["agent_width"], c["agent_height"])
        return mdp.max_intersection(box, view.boxes, theta)

    def _observation(self) -> dict[str, np.ndarray]:
        v = self._view
        s = layout.Scalars(self._x, self._f, self._theta, v.left, v.right, v.theta_lane)
        return {"map": v.maps, "scalars": layout.encode_scalars(s, self.w, self.f_max)}

    def _info(self, m: float, m_new: float, reason: str | None, l_prime: float) -> dict[str, Any]:
        v = self._view
        return {
            "M": m,
            "M_prime": m_new,
            "theta_lane": v.theta_lane,
            "l_lane": v.left,
            "r_lane": v.right,
            "l_prime": l_prime,
            "x": self._x,
            "f": self._f,
            "theta": self._theta,
            "frame": self._frame,
            "chunk": self._chunk,
            "clip": self.clip_name,
            "termination": reason,
            "x_cam": self._x_cam,
            "theta_reference": self._heading_reference,
        }


__all__ = ["LATERAL_LIMIT_M", "SynthLoopEnv"]
