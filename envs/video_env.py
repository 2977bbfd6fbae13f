"""VideoDrive-v0: the paper's MDP (§4, §6) over the perception cache of one video.

The agent is a box at the bottom of the frame. Each step it picks a speed f′
(frames to advance) and an angle θ′; the video moves on by f′ frames and the
agent's x moves by the motion formula; the reward comes from lane alignment
and the agent's intersection with the detected objects (the config key ``reward``
picks the paper's or a variant that pays for road covered). All the maths lives in
:mod:`videodrive.envs.mdp`; this class holds the state and the cache.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np

from videodrive.envs import collection, driving, layout, mdp
from videodrive.envs.agent_view import AgentView
from videodrive.envs.chunks import training_run_stop
from videodrive.envs.collection import ClipTables
from videodrive.envs.config import DEFAULT_CONFIG, VIEWS, make_config
from videodrive.envs.errors import ConfigError, ResetNeeded
from videodrive.envs.loop.scene import View
from videodrive.envs.render import StateRenderer
from videodrive.envs.sources import open_source


class VideoDriveEnv(gym.Env):
    """A driving MDP made from one video (or a built-in synthetic clip), or from a collection of them.

    Made with ``gymnasium.make("videodrive/VideoDrive-v0", video=..., **config)``
    where ``video`` is a video path (its perception cache is opened, or built)
    or ``"synthetic:<scenario>"``, and ``config`` keys are those of
    :data:`~videodrive.envs.config.DEFAULT_CONFIG`. ``video`` may also be a list of
    them or a folder of videos: one env over every clip's chunks
    (:mod:`videodrive.envs.collection`; keys ``split``, ``test_clips``, ``clip_weights``).

    * action: ``MultiDiscrete([f_max + 1, 17])`` — speed f and angle index
      (θ = 10°·(index + 1)), see :mod:`videodrive.envs.layout`;
    * observation: ``{"map": uint8 (2, w, w), "scalars": float32 (6,)}``; the map
      is a fresh copy of the cached frame maps;
    * ``info``: ``M``, ``M_prime``, ``theta_lane``, ``l_lane``, ``r_lane``,
      ``l_prime`` (the lane centre l′), ``x``, ``f``, ``theta``, ``frame``,
      ``chunk``, ``clip`` (the clip's name: the file's stem or the synthetic spec)
      and ``termination`` (None, "collision", "off_road", "rest" or "end_of_chunk"); when the episode ends,
      also ``driving``: its driving metrics (:mod:`videodrive.envs.driving`; the frames it could advance run to
      the chunk's last frame, the video's in the test).

    ``lane_edges`` picks the per-frame l_lane and r_lane, formed once from the cache when the env is made: each
    frame's lane extremes as perceived ("raw", the default) or held so that one frame cannot switch them ("steady",
    :mod:`videodrive.envs.lane_steadiness`).

    ``mode="train"`` resets to a random train chunk with a random x within the
    lanes and a random angle; ``mode="test"`` plays the whole video from f = 0,
    θ = 90°, x = (l_lane + r_lane)/2 — in a collection the first of
    :attr:`test_clips`. ``reset(options={"chunk": k})`` picks chunk k (an index into
    :attr:`chunks`, every clip's chunks end to end); ``reset(options={"clip": name})``
    plays that clip whole, initialised as the mode says.

    ``view`` says whose view the observation, the reward and the ending read. ``"recorded"`` (the default, the
    paper's): the recorded camera's, over which the agent's box moves. ``"agent"``: the camera rides with the agent,
    as SynthLoop-v0's does (``docs/design.md#the-agents-view-on-recorded-clips``): each frame is re-projected
    (:mod:`videodrive.envs.agent_view`) to the recorded camera moved d = (x − x0)·metres-per-pixel across the road,
    x being where the motion formula has taken the agent in the recorded frame and x0 its x at the reset, and the
    agent's box stays at x0 in that view: the maps, boxes, θ_lane, l_lane, r_lane and l′ are the re-projected
    frame's, the scalars' x and ``info["x"]`` are x0, and ``info`` adds ``x_cam`` (d, m) and ``theta_reference``: the
    θ_lane the heading is measured against by the motion formula and the lane reward, the recorded frame's (the
    road's direction where the car is, as SynthLoop-v0's ``heading_reference="road"``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        video: str | os.PathLike[str],
        config: dict[str, Any] | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.config = make_config({**(config or {}), **overrides})
        c = self.config
        self.video = video
        self.render_mode = render_mode
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r} is not supported; use one of {self.metadata['render_modes']}")

        clips = collection.resolve_clips(video)  # a folder, a list, or one clip: all checked before perception
        held_out, self._clip_p = collection.config_of(clips, c)
        if collection.is_collection(video):
            collection.probe_clips(clips)
        self.clip_names: list[str] = [clip.name for clip in clips]
        self.w: int = c["w"]
        self.f_max: int = c["f_max"]
        self.y_agent = mdp.agent_row(self.w, c["agent_height"])
        if collection.is_collection(video):  # each clip's cache opened once, the missing ones under one bar
            caches = collection.open_clips(clips, c["perception"], c["w"], c["cache_dir"])
        else:
            caches = [open_source(clips[0].source, c["perception"], w=c["w"], cache_dir=c["cache_dir"])]
        self._clips = [ClipTables.of(cache, self.y_agent, c["lane_edges"]) for cache in caches]  # edges formed once, here
        self._agent_mode = c["view"] == "agent"
        #: Each clip seen from a camera that rides with the agent, made on first use (:meth:`_agent_view_of`):
        #: view="agent" reads its clip's every step, and ``render_view("agent")`` draws it in either view.
        self._agent_views: dict[int, AgentView] = {}
        self._move = mdp.MOTIONS[c["motion"]]
        self._steer = mdp.STEERINGS[c["steering"]]
        self._reward = mdp.REWARDS[c["reward"]]
        self._weights = mdp.RewardWeights(c["alpha"], c["beta"], c["mu"], c["nu"], c["delta"], c["threshold"])

        self._index = collection.chunk_index(
            [t.cache.n_frames for t in self._clips], c["chunk_size"], c["chunk_stride"], c["max_chunks"],
            c["split"], c["test_fraction"], c["split_seed"], held_out,
        )
        self.chunks, self.train_chunks, self.test_chunks = self._index.chunks, self._index.train, self._index.test
        #: The clip (an index into :attr:`clip_names`) each of :attr:`chunks` is of.
        self.chunk_clip: list[int] = self._index.clip_of
        #: The clips ``mode="test"`` plays whole: the held-out ones (split="clip"), else every clip.
        self.test_clips: list[str] = [self.clip_names[i] for i in held_out] if held_out else list(self.clip_names)
        self._bind(self.clip_names.index(self.test_clips[0]) if c["mode"] == "test" else 0)

        self.action_space = layout.action_space(self.f_max + 1)
        self.observation_space = layout.observation_space(self.w, self.w)

        self._frame = 0
        self._stop = 0
        self._chunk: int | None = None
        self._x = self._f = 0.0
        self._x0 = 0.0  # the agent's x at the reset: with view="agent" its box stays there in the view
        self._agent_view: View | None = None  # view="agent": the frame as the camera moved with the agent sees it
        self._theta = 90.0
        self._m = 0.0
        self._rest = 0
        self._done = True
        self._episode_span = (0, 0)  # [first frame, one past the last frame played] of the episode
        self._tally = driving.DrivingTally()
        self._reference_speed = driving.video_reference_speed(self.f_max)
        self._renderer = None

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        self.cache.release(*self._episode_span)  # keep only the chunk being played resident
        k = options.get("chunk")
        if k is not None:
            if not 0 <= k < len(self.chunks):
                raise ValueError(f"options['chunk']={k} is out of range; this video has {len(self.chunks)} chunks")
            clip, (start, stop) = self._index.clip_of[k], self.chunks[k]
        elif "clip" in options:
            clip, k = collection.clip_indices(self.clip_names, [options["clip"]], "options['clip']")[0], None
        elif self.config["mode"] == "test":
            clip = self.clip_names.index(self.test_clips[0])
        else:
            k = collection.draw_train_chunk(self.np_random, self._index, self._clip_p)
            clip, (start, stop) = self._index.clip_of[k], self.chunks[k]
            if self.config["train_episode"] == "run":
                stop = training_run_stop(self._index.chunks, self._index.clip_of, self._index.train, k)
        self._bind(clip)
        if k is None:
            start, stop = 0, self.n_frames
        self._chunk = None if k is None else int(k)
        left, right = self._left[start], self._right[start]
        if self.config["mode"] == "test":
            x, theta = 0.5 * (left + right), 90.0
        else:
            x = float(self.np_random.uniform(left, right))
            theta = float(layout.ANGLES_DEG[int(self.np_random.integers(layout.N_ANGLES))])
        self._frame, self._stop = start, stop
        self._x, self._f, self._theta = float(np.clip(x, 0, self.w - 1)), 0, theta
        self._x0 = self._x  # where a camera riding with the agent starts: the recorded camera's place
        self._rest = 0
        self._done = False
        self._episode_span = (start, start + 1)
        self._tally = driving.DrivingTally()
        if self._agent_mode:
            return self._reset_agent_view()
        self._m = self._intersection(self._x, start, theta)
        info = self._info(self._m, self._m, None, self._lane_centre(start, self._x))
        return self._observation(), info

    def step(self, action):
        if self._done:
            raise ResetNeeded(
                "step() called after the episode ended (or before the first reset); call env.reset() first"
            )
        if self._agent_mode:
            return self._step_agent_view(action)
        f_new, a = layout.parse_action(action, self.f_max, self.action_space)
        i, last = self._frame, self._stop - 1
        theta_new = self._heading(a, i)
        i_new = i + f_new
        truncated = i_new > last
        if truncated:
            i_new = last
        c = self.config
        x_new = self._move(self._x, i_new - i, theta_new, self._theta_lane[i], c["pixels_per_frame"])
        x_new = min(max(x_new, 0.0), self.w - 1.0)
        m_new = self._intersection(x_new, i_new, theta_new)
        l_prime = self._lane_centre(i_new, x_new)
        lane_r = mdp.lane_reward(theta_new, self._theta_lane[i_new], l_prime, x_new, self.w, self._weights)
        self._rest = self._rest + 1 if f_new == 0 else 0
        reason = mdp.termination_reason(
            m_new, x_new, c["agent_width"], self._left[i_new], self._right[i_new], self._rest,
            c["collision_threshold"], c["rest_limit"],
        )
        reward = self._reward(self._m, m_new, self._f, f_new, self.f_max, lane_r, i_new - i, last - self._episode_span[0],
                              self._reference_speed, reason, self._weights)
        terminated = reason is not None
        if not terminated and truncated:
            reason = mdp.END_OF_CHUNK
        m_old = self._m
        self._tally.add(i_new - i, m_new >= c["threshold"],
                        driving.box_in_lane(x_new, c["agent_width"], self._left[i_new], self._right[i_new]))
        self._frame, self._x, self._f, self._theta, self._m = i_new, x_new, f_new, theta_new, m_new
        self._episode_span = (self._episode_span[0], i_new + 1)
        self._done = terminated or truncated
        info = self._info(m_old, m_new, reason, l_prime)
        if self._done:
            info[driving.INFO_KEY] = self._tally.metrics(last - self._episode_span[0], self._reference_speed, reason).as_dict()
        return self._observation(), reward, terminated, truncated, info

    def _heading(self, a: int, i: int) -> float:
        """θ′ of angle index ``a`` taken at frame ``i``, as ``steering`` reads it (the recorded frame's θ_lane: the
        road's direction, in either view)."""
        return self._steer(float(layout.ANGLES_DEG[a]), self._theta_lane[i], layout.ANGLES_DEG[0], layout.ANGLES_DEG[-1])

    def _lane_centre(self, i: int, x: float) -> float:
        """l′ of frame ``i`` for an agent at ``x``, as ``lane_centre`` forms it (docs/design.md#lane-centre)."""
        if self.config["lane_centre"] == "ego":
            return mdp.ego_lane_centre(self._left[i], self._right[i])
        return mdp.lane_centre(self._lanes.xs[i], x, self.w)

    def render(self):
        """The state drawn on its frame (``render_mode="rgb_array"``) in the env's ``view``."""
        return self.render_view(self.config["view"])

    def render_view(self, view: str):
        """The state drawn as ``view`` shows it, whatever the env's own view: ``"recorded"`` (the recorded frame, the
        agent's box at x) or ``"agent"`` (the frame re-projected to a camera riding with the agent, the box at the
        reset's x0: :meth:`~videodrive.envs.render.StateRenderer.draw_agent_view`). None unless
        ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        if view not in VIEWS:
            raise ConfigError(f"view={view!r} is not a view; choose one of {list(VIEWS)}")
        if self._renderer is not None and self._renderer.cache is not self.cache:  # a collection moved to another clip
            self._renderer.close()
            self._renderer = None
        if self._renderer is None:
            self._renderer = StateRenderer(self.cache, self.config)
        if view == "agent":
            return self._renderer.draw_agent_view(self._agent_view_of(self._clip), self._frame, self._x, self._x0, self.y_agent,
                                                  self._f, self._theta)
        return self._renderer.draw(self._frame, self._x, self.y_agent, self._f, self._theta, self._theta_lane[self._frame])

    def _agent_view_of(self, clip: int) -> AgentView:
        """Clip ``clip`` seen from a camera riding with the agent (made once, on first use)."""
        if clip not in self._agent_views:
            self._agent_views[clip] = AgentView(self._clips[clip], self.y_agent)
        return self._agent_views[clip]

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __deepcopy__(self, memo: dict[int, Any]) -> VideoDriveEnv:
        """A copy that plays its own episodes over the same perception cache (shared, read-only: a copy costs
        no memory for the video) — what a learner playing several episodes side by side makes."""
        import copy

        new = copy.copy(self)
        memo[id(self)] = new
        new.config = copy.deepcopy(self.config, memo)
        new._np_random = copy.deepcopy(self._np_random, memo)
        new._tally = copy.deepcopy(self._tally, memo)
        new._renderer = None
        return new

    @property
    def clip_caches(self) -> dict[str, Any]:
        """Each clip's perception cache (:class:`~videodrive.envs.cache.PerceptionCache`) by clip name, in the
        order of :attr:`clip_names` (one entry for a single-clip env)."""
        return {name: t.cache for name, t in zip(self.clip_names, self._clips)}

    # -------------------------------------------------------------- helpers
    def _bind(self, clip: int) -> None:
        """Play clip ``clip``: its cache and tables become the ones the hot path reads."""
        t = self._clips[clip]
        self._clip, self.cache, self.n_frames = clip, t.cache, t.cache.n_frames
        self._maps, self._boxes, self._lanes = t.cache.maps, t.boxes, t.lanes
        self._theta_lane, self._left, self._right = t.theta_lane, t.left, t.right
        if self._agent_mode:
            self._clip_view = self._agent_view_of(clip)

    def _intersection(self, x: float, frame: int, theta: float) -> float:
        c = self.config
        box = mdp.agent_box(x, self.y_agent, c["agent_width"], c["agent_height"])
        return mdp.max_intersection(box, self._boxes[frame], theta)

    def _observation(self) -> dict[str, np.ndarray]:
        return self.observation_at(self._frame, self._x, self._f, self._theta)

    def observation_at(self, frame: int, x: float, f: int = 0, theta: float = 90.0) -> dict[str, np.ndarray]:
        """The recorded view's observation at ``frame`` of the clip being played with the agent at ``x`` (px), after
        speed ``f`` and heading ``theta`` (°): what the env would hand a policy in that state, for probing what the
        policy reads (:mod:`videodrive.bench.probe`). The env's own state is not touched."""
        s = layout.Scalars(x, f, theta, self._left[frame], self._right[frame], self._theta_lane[frame])
        return {"map": np.array(self._maps[frame]), "scalars": layout.encode_scalars(s, self.w, self.f_max)}

    def lane_edges_at(self, frame: int) -> tuple[float, float]:
        """(l_lane, r_lane) at the agent row of ``frame`` of the clip being played, as ``lane_edges`` forms them."""
        return float(self._left[frame]), float(self._right[frame])

    def _info(self, m: float, m_new: float, reason: str | None, l_prime: float) -> dict[str, Any]:
        i = self._frame
        return {
            "M": m,
            "M_prime": m_new,
            "theta_lane": self._theta_lane[i],
            "l_lane": self._left[i],
            "r_lane": self._right[i],
            "l_prime": l_prime,
            "x": self._x,
            "f": self._f,
            "theta": self._theta,
            "frame": i,
            "chunk": self._chunk,
            "clip": self.clip_names[self._clip],
            "termination": reason,
        }

    # ------------------------------------------------------- the agent's view
    def _reset_agent_view(self):
        """The end of :meth:`reset` with ``view="agent"``: the camera at the recorded one's place, the box at x0."""
        self._agent_view = self._clip_view.frame(self._frame, 0.0)
        self._m = self._view_intersection(self._agent_view, self._theta)
        info = self._view_info(self._m, self._m, None, self._view_lane_centre(self._agent_view))
        return self._view_observation(), info

    def _step_agent_view(self, action):
        """:meth:`step` with ``view="agent"``: the motion formula moves x in the recorded frame, the camera follows
        it, and the reward and the ending are the same functions of the re-projected frame with the box at x0.

        The heading θ′ is measured against the recorded frame's θ_lane, the road's direction where the car is (as
        SynthLoop-v0's ``heading_reference="road"`` measures it), by the motion formula and the lane reward: the
        re-projected lanes lean as the camera leaves the recorded place, and measured against them a held heading
        would settle where they lean as much, a feedback no car has."""
        f_new, a = layout.parse_action(action, self.f_max, self.action_space)
        i, last = self._frame, self._stop - 1
        theta_new = self._heading(a, i)
        i_new = min(i + f_new, last)
        truncated = i + f_new > last
        c, x0 = self.config, self._x0
        x_new = self._move(self._x, i_new - i, theta_new, self._theta_lane[i], c["pixels_per_frame"])
        x_new = min(max(x_new, 0.0), self.w - 1.0)  # x moves in the recorded frame as in the open loop
        view = self._clip_view.frame(i_new, self._clip_view.offset(x_new - x0))
        m_new = self._view_intersection(view, theta_new)
        l_prime = self._view_lane_centre(view)
        lane_r = mdp.lane_reward(theta_new, self._theta_lane[i_new], l_prime, x0, self.w, self._weights)
        self._rest = self._rest + 1 if f_new == 0 else 0
        reason = mdp.termination_reason(
            m_new, x0, c["agent_width"], view.left, view.right, self._rest, c["collision_threshold"], c["rest_limit"],
        )
        reward = self._reward(self._m, m_new, self._f, f_new, self.f_max, lane_r, i_new - i, last - self._episode_span[0],
                              self._reference_speed, reason, self._weights)
        terminated = reason is not None
        if not terminated and truncated:
            reason = mdp.END_OF_CHUNK
        m_old = self._m
        self._tally.add(i_new - i, m_new >= c["threshold"], driving.box_in_lane(x0, c["agent_width"], view.left, view.right))
        self._frame, self._x, self._f, self._theta, self._m = i_new, x_new, f_new, theta_new, m_new
        self._agent_view = view
        self._episode_span = (self._episode_span[0], i_new + 1)
        self._done = terminated or truncated
        info = self._view_info(m_old, m_new, reason, l_prime)
        if self._done:
            info[driving.INFO_KEY] = self._tally.metrics(last - self._episode_span[0], self._reference_speed, reason).as_dict()
        return self._view_observation(), reward, terminated, truncated, info

    def _view_intersection(self, view: View, theta: float) -> float:
        c = self.config
        box = mdp.agent_box(self._x0, self.y_agent, c["agent_width"], c["agent_height"])
        return mdp.max_intersection(box, view.boxes, theta)

    def _view_lane_centre(self, view: View) -> float:
        """l′ of the agent's view for the box at x0, as ``lane_centre`` forms it."""
        if self.config["lane_centre"] == "ego":
            return mdp.ego_lane_centre(view.left, view.right)
        return mdp.lane_centre(view.xs, self._x0, self.w)

    def _view_observation(self) -> dict[str, np.ndarray]:
        v = self._agent_view
        s = layout.Scalars(self._x0, self._f, self._theta, v.left, v.right, v.theta_lane)
        return {"map": np.array(v.maps), "scalars": layout.encode_scalars(s, self.w, self.f_max)}

    def _view_info(self, m: float, m_new: float, reason: str | None, l_prime: float) -> dict[str, Any]:
        v = self._agent_view
        info = self._info(m, m_new, reason, l_prime)
        info.update(theta_lane=v.theta_lane, l_lane=v.left, r_lane=v.right, x=self._x0,
                    x_cam=self._clip_view.offset(self._x - self._x0), theta_reference=self._theta_lane[self._frame])
        return info


__all__ = ["VideoDriveEnv", "DEFAULT_CONFIG"]
