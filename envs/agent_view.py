"""The agent's view of a recorded clip: each frame's cached perception re-projected to a camera moved across the road
with the agent, what VideoDrive-v0 reads with ``view="agent"``.

The recorded camera rode where the recording's driver drove. With ``view="agent"`` the camera rides with the agent
instead, as SynthLoop-v0's does: d = (x − x0)·metres-per-pixel at the agent row (x the agent's place in the recorded
frame, x0 its place at the reset, :func:`~videodrive.envs.loop.pose.metres_per_pixel`), and the frame is seen from
the recorded camera moved d metres to the right (:mod:`videodrive.envs.view`). At the agent row the road moves by
exactly −(x − x0) pixels, so the agent's box, kept at x0 in that view, stands where it stood in the recorded frame.

Which camera: a synthetic clip's is the one it is rendered with (:data:`~videodrive.envs.synth.scenarios.CAMERA`);
a real clip's is the one the ground-plane depth backend inverts (:class:`~videodrive.envs.perception.ground_plane.GroundPlaneDepth`:
the clip's source size, the backend's ``hfov_deg``, ``camera_height_m`` and its configured ``horizon``, as the cache's
perception config records them, else the backend's defaults). The backend smooths the horizon frame by frame from
the lanes and the cache does not keep it, so a real clip is re-projected with the configured horizon. The inverse
depth is read with the backend's normalisation: ``near_m`` when the config gives it, else the bottom row's depth.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from videodrive.envs import mdp, view
from videodrive.envs.cache import theta_mode
from videodrive.envs.camera import Camera
from videodrive.envs.collection import ClipTables
from videodrive.envs.loop.pose import metres_per_pixel
from videodrive.envs.loop.scene import View
from videodrive.envs.perception.ground_plane import GroundPlaneDepth
from videodrive.envs.synth.clips import SOURCE as SYNTHETIC_SOURCE
from videodrive.envs.synth.scenarios import CAMERA as SYNTHETIC_CAMERA


@dataclass(frozen=True)
class ClipCamera:
    """The camera a clip was taken with, as the re-projection needs it: the model and the depth its inverse-depth
    map is normalised by (z_near: code 255)."""

    camera: Camera
    z_near: float


def clip_camera(meta: Mapping[str, Any], w: int) -> ClipCamera:
    """The :class:`ClipCamera` of a perception cache from its ``meta.json`` (see the module's docstring)."""
    perception = meta["perception"]
    if isinstance(perception, Mapping) and perception.get("source") == SYNTHETIC_SOURCE:
        return ClipCamera(SYNTHETIC_CAMERA, view.bottom_row_depth(SYNTHETIC_CAMERA, w))
    depth = perception.get("depth") if isinstance(perception, Mapping) else None
    options = dict(GroundPlaneDepth.defaults)
    if isinstance(depth, Mapping) and depth.get("name") == GroundPlaneDepth.name:
        options.update({k: v for k, v in depth.items() if k in options})
    width, height = (int(v) for v in meta["video"]["source_size"])
    camera = Camera(width, height, float(options["hfov_deg"]), float(options["camera_height_m"]), float(options["horizon"]))
    near = options["near_m"]
    return ClipCamera(camera, float(near) if near is not None else view.bottom_row_depth(camera, w))


class AgentView:
    """One clip's frames seen from the recorded camera moved across the road: :meth:`frame` gives frame i at offset
    d as a :class:`~videodrive.envs.loop.scene.View` (what the observation, the reward and the ending read).

    ``tables`` are the clip's as the env forms them (l_lane and r_lane as ``lane_edges`` says); ``y_agent`` the
    agent row.
    """

    def __init__(self, tables: ClipTables, y_agent: float):
        self.tables = tables
        self.w = tables.cache.w
        self.y_agent = y_agent
        self.clip = clip_camera(tables.cache.meta, self.w)
        #: Metres across the road of one pixel at the agent row.
        self.metres_per_pixel = metres_per_pixel(self.clip.camera, self.w, y_agent)
        self._theta_mode = theta_mode(tables.cache.meta["perception"])

    def offset(self, dx: float) -> float:
        """The camera's offset d (m, + right) for the agent ``dx`` pixels right of its place at the reset."""
        return dx * self.metres_per_pixel

    def frame(self, i: int, d: float) -> View:
        """Frame ``i`` seen from the camera moved ``d`` m to the right.

        The maps are forward-warped by their own depth (unknown where nothing lands, :data:`~videodrive.envs.view.UNKNOWN_SEG`);
        the boxes moved by the road's depth at their bottom edge; the lanes' x at the agent row, and l_lane and
        r_lane (the edges the recorded frame has, as ``lane_edges`` formed them: the same lines, moved), by the
        road's depth at the agent row; θ_lane formed as the cache forms it from the moved polylines. At d = 0 it
        is the recorded frame.
        """
        t, cam, w, y = self.tables, self.clip.camera, self.w, self.y_agent
        if d == 0.0:
            return View(np.array(t.cache.maps[i]), t.boxes[i], t.lanes.xs[i], t.theta_lane[i], t.left[i], t.right[i])
        maps = np.asarray(t.cache.maps[i])
        warped, _ = view.warp_maps(maps, view.map_shifts(maps[0], cam, w, self.clip.z_near, d))
        boxes = [tuple(b) for b in self.boxes(i, d).tolist()]
        xs = view.shift_xs(t.lanes.xs[i], cam, w, y, d).tolist()
        theta = mdp.theta_lane(self.lanes(i, d), y, w, self._theta_mode)
        left, right = view.shift_xs([t.left[i], t.right[i]], cam, w, y, d).tolist()
        return View(warped, boxes, xs, float(theta), float(left), float(right))

    def boxes(self, i: int, d: float) -> np.ndarray:
        """Frame ``i``'s object boxes (N×4) seen from the camera moved ``d`` m: each moved by the road's depth at its
        bottom edge."""
        return view.shift_boxes(np.asarray(self.tables.boxes[i]), self.clip.camera, self.w, d)

    def lanes(self, i: int, d: float) -> list[np.ndarray]:
        """Frame ``i``'s lane polylines seen from the camera moved ``d`` m (for drawing the view)."""
        return view.shift_lanes(self.tables.cache.lanes(i), self.clip.camera, self.w, d)

    def image(self, i: int, d: float, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The recorded colour ``frame`` i (w×w×3) seen from the camera moved ``d`` m, each pixel moved by the depth
        of its map (:func:`~videodrive.envs.view.warp_image`), and where something landed (what the recorded camera
        never saw is black): for showing the view, not for the observation."""
        inv_depth = np.asarray(self.tables.cache.maps[i][0])
        return view.warp_image(frame, inv_depth, view.map_shifts(inv_depth, self.clip.camera, self.w, self.clip.z_near, d))


__all__ = ["AgentView", "ClipCamera", "clip_camera"]
