"""Drawing the env's state on its video frame (the paper's Figure 1 look): as the recorded camera saw it
(:meth:`StateRenderer.draw`) or as a camera riding with the agent sees it (:meth:`StateRenderer.draw_agent_view`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np

from videodrive.envs import mdp
from videodrive.envs.agent_view import AgentView
from videodrive.envs.cache import PerceptionCache
from videodrive.envs.video_io import FrameReader

LANE_COLOUR = (0, 255, 0)
BOX_COLOUR = (255, 64, 64)
AGENT_COLOUR = (0, 0, 0)
ARROW_COLOUR = (255, 220, 0)
#: What the agent's view shows where the recorded camera saw nothing (:meth:`StateRenderer.draw_agent_view`).
UNSEEN_COLOUR = (96, 0, 96)


def draw_lanes(img: np.ndarray, lanes: Sequence[np.ndarray], scale: float, colour=LANE_COLOUR) -> None:
    """Draw lane polylines (w×w coordinates) onto ``img`` scaled by ``scale``, in place."""
    for lane in lanes:
        pts = np.round(np.asarray(lane) * scale).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [pts], False, colour, max(1, int(scale)), cv2.LINE_AA)


def draw_boxes(img: np.ndarray, boxes: np.ndarray, scale: float, labels: Sequence[str] | None = None, colour=BOX_COLOUR) -> None:
    """Draw object boxes (w×w coordinates) onto ``img``, in place, with optional labels."""
    for j, (x1, y1, x2, y2) in enumerate(np.asarray(boxes, dtype=float).reshape(-1, 4)):
        p1, p2 = (int(x1 * scale), int(y1 * scale)), (int(x2 * scale), int(y2 * scale))
        cv2.rectangle(img, p1, p2, colour, max(1, int(scale)), cv2.LINE_AA)
        if labels is not None:
            cv2.putText(img, labels[j], (p1[0], max(p1[1] - 3, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.35 * scale, colour, 1, cv2.LINE_AA)


def draw_agent(img: np.ndarray, x: float, y: float, width: float, height: float, theta: float, scale: float) -> None:
    """Draw the agent box (black, as in the paper) and its heading arrow at angle ``theta``."""
    x1, y1, x2, y2 = (v * scale for v in mdp.agent_box(x, y, width, height))
    cv2.rectangle(img, (int(x1), int(y1)), (int(x2), int(y2)), AGENT_COLOUR, -1)
    length = 0.9 * height * scale
    cx, cy = x * scale, y * scale
    tip = (int(cx + length * math.cos(math.radians(theta))), int(cy - length * math.sin(math.radians(theta))))
    cv2.arrowedLine(img, (int(cx), int(cy)), tip, ARROW_COLOUR, max(2, int(scale)), cv2.LINE_AA, tipLength=0.3)


def draw_text(img: np.ndarray, lines: Sequence[str], scale: float) -> None:
    """Write status lines at the top-left, white on a darkened band."""
    thick = max(1, int(scale // 2))
    band = img[: int((8 + 12 * len(lines)) * scale)]
    band[:] = (band * 0.35).astype(img.dtype)
    for k, line in enumerate(lines):
        org = (int(4 * scale), int((12 + 12 * k) * scale))
        cv2.putText(img, line, org, cv2.FONT_HERSHEY_SIMPLEX, 0.38 * scale, (255, 255, 255), thick, cv2.LINE_AA)


class StateRenderer:
    """Renders an env state: frame, lanes, object boxes, agent box, heading arrow, speed/angle text."""

    def __init__(self, cache: PerceptionCache, config: dict[str, Any], scale: int = 3):
        self.cache, self.config, self.scale = cache, config, scale
        self.frames = FrameReader(cache.video_path, cache.w, cache.crop)

    def draw(self, frame: int, x: float, y: float, f: int, theta: float, theta_lane: float) -> np.ndarray:
        """The recorded frame with its lanes and boxes, the agent's box at x, and the state as text."""
        boxes, _, _ = self.cache.boxes(frame)
        return self._compose(self.frames.read(frame), self.cache.lanes(frame), boxes, x, y, f, theta,
                             [f"frame {frame}  speed f={f}  angle {theta:.0f} deg", f"lane angle {theta_lane:.1f} deg  x={x:.1f}"])

    def draw_agent_view(self, agent_view: AgentView, frame: int, x: float, x0: float, y: float, f: int,
                        theta: float) -> np.ndarray:
        """The same state seen from the camera moved with the agent (:class:`~videodrive.envs.agent_view.AgentView`):
        the recorded frame, its lanes and boxes re-projected to the camera d = (x − x0)·m/px to the right, what the
        recorded camera never saw in :data:`UNSEEN_COLOUR`, and the agent's box at x0, where that camera keeps it."""
        d = agent_view.offset(x - x0)
        image, known = agent_view.image(frame, d, self.frames.read(frame))
        image[~known] = UNSEEN_COLOUR
        return self._compose(image, agent_view.lanes(frame, d), agent_view.boxes(frame, d), x0, y, f, theta,
                             [f"frame {frame}  speed f={f}  angle {theta:.0f} deg", f"agent's view: camera {d:+.2f} m"])

    def _compose(self, image: np.ndarray, lanes: Sequence[np.ndarray], boxes: np.ndarray, x: float, y: float, f: int,
                 theta: float, text: Sequence[str]) -> np.ndarray:
        s = self.scale
        w = self.cache.w
        img = cv2.resize(image, (w * s, w * s), interpolation=cv2.INTER_LINEAR)
        draw_lanes(img, lanes, s)
        draw_boxes(img, boxes, s)
        c = self.config
        draw_agent(img, x, y, c["agent_width"], c["agent_height"], theta, s)
        draw_text(img, text, s)
        return img

    def close(self) -> None:
        self.frames.close()
