"""How well the agent's view of a recorded clip stands for a camera truly moved: the re-projection
(:mod:`videodrive.envs.view`) checked against the synthetic world rendered at the moved pose.

For each synthetic scenario, at frames spread over its clip, the ground truth of the clip's own camera (the clip's
driver's lateral place x) is re-projected by d metres and compared with the ground truth the renderer computes for a
camera at x + d (:meth:`~videodrive.envs.loop.scene.Scene.truth`), over the pixels the re-projection knows:

* IoU of the free ground (segmentation 0 below the horizon: the road and its verges where no vehicle stands, the
  drivable space as the maps hold it; they hold no class that tells the road from the verge) and of the vehicles
  (segmentation > 0), each pooled over the frames (summed intersections over summed unions);
* the mean absolute inverse-depth error, in uint8 codes (255 = z_near);
* the share of unknown pixels (nothing landed there);
* the lanes' x at the agent row (each painted line matched by its kind) and the boxes' centre x (each vehicle
  matched by its instance id), mean absolute error in w×w pixels.

:func:`measure` computes the rows, :func:`markdown` writes them as the table ``videodrive view-check`` writes to
``reports/view_check.md``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from videodrive.envs import mdp, view
from videodrive.envs.config import DEFAULT_AGENT_HEIGHT, DEFAULT_W
from videodrive.envs.loop.scene import Scene
from videodrive.envs.synth.render import FrameTruth
from videodrive.envs.synth.scenarios import CAMERA, LANE_WIDTH_M, SCENARIOS

#: The camera offsets checked (m): none, small, a lane's half and a whole lane, each way.
OFFSETS_M: tuple[float, ...] = (0.0, 0.5, -0.5, 1.0, -1.0, LANE_WIDTH_M / 2, -LANE_WIDTH_M / 2, LANE_WIDTH_M,
                                -LANE_WIDTH_M)
#: Frames checked per scenario, spread evenly over its clip.
FRAMES = 12
#: The goal: the free ground's IoU at least this within half a lane.
GOAL_IOU = 0.9


@dataclass(frozen=True)
class Row:
    """One scenario at one offset, over its checked frames (see the module's docstring); NaN where nothing was
    there to measure (no vehicle, no lane matched)."""

    scenario: str
    offset_m: float
    frames: int
    iou_ground: float
    iou_vehicles: float
    inv_depth_mae: float
    unknown: float
    lane_x_error: float
    box_x_error: float


@dataclass
class _Tally:
    """Sums over the frames of one (scenario, offset)."""

    ground: np.ndarray  # [intersection, union]
    vehicles: np.ndarray
    depth_error: float = 0.0
    known: int = 0
    pixels: int = 0
    frames: int = 0

    def __post_init__(self) -> None:
        self.lane_errors: list[float] = []
        self.box_errors: list[float] = []


def reproject(truth: FrameTruth, d: float, w: int) -> tuple[np.ndarray, np.ndarray]:
    """The maps of ``truth`` seen from its camera moved ``d`` m (the synthetic camera): (maps, known)."""
    maps = truth.perception().maps()
    shifts = view.map_shifts(maps[0], CAMERA, w, view.bottom_row_depth(CAMERA, w), d)
    return view.warp_maps(maps, shifts)


def _classes(maps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(free ground, vehicles) masks of (2, w, w) maps."""
    return (maps[1] == 0) & (maps[0] > 0), maps[1] > 0


def _line_names(kinds: Sequence[str]) -> list[str]:
    """A name per painted line of a frame: its kind and its place among the lines of that kind, left to right."""
    return [f"{kind}-{kinds[:i].count(kind)}" for i, kind in enumerate(kinds)]


def _add(tally: _Tally, moved: FrameTruth, truth: FrameTruth, d: float, w: int, y_agent: float) -> None:
    warped, known = reproject(moved, d, w)
    target = truth.perception().maps()
    for (a, b), sums in zip(zip(_classes(warped), _classes(target)), (tally.ground, tally.vehicles)):
        sums += (np.count_nonzero(a & b & known), np.count_nonzero((a | b) & known))
    tally.depth_error += float(np.abs(warped[0].astype(np.int32) - target[0].astype(np.int32))[known].sum())
    tally.known += int(known.sum())
    tally.pixels += known.size
    tally.frames += 1
    shifted = dict(zip(_line_names(moved.lane_kinds), view.shift_lanes(moved.lanes, CAMERA, w, d)))
    same = moved.lane_kinds == truth.lane_kinds  # the same lines seen (a line may leave the frame)
    for name, lane in zip(_line_names(truth.lane_kinds), truth.lanes):
        if name in shifted and (same or not name.startswith("dashed")):
            tally.lane_errors.append(abs(mdp.lane_x_at_row(shifted[name], y_agent) - mdp.lane_x_at_row(lane, y_agent)))
    boxes = dict(zip(moved.ids.tolist(), view.shift_boxes(moved.boxes, CAMERA, w, d)))
    for vid, box in zip(truth.ids.tolist(), np.asarray(truth.boxes, np.float64)):
        if vid in boxes and 0 < box[0] and box[2] < w and 0 < boxes[vid][0] and boxes[vid][2] < w:  # not cut by the frame
            tally.box_errors.append(abs(0.5 * (boxes[vid][0] + boxes[vid][2]) - 0.5 * (box[0] + box[2])))


def _ratio(sums: np.ndarray) -> float:
    return float(sums[0] / sums[1]) if sums[1] else float("nan")


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


def measure(scenarios: Iterable[str] = tuple(SCENARIOS), offsets: Sequence[float] = OFFSETS_M, frames: int = FRAMES,
            w: int = DEFAULT_W, seed: int = 0) -> list[Row]:
    """The rows of the check: each scenario (its clip's world, seed ``seed``) at each offset, over ``frames`` frames
    spread evenly over the clip (the first at frame 0)."""
    y_agent = mdp.agent_row(w, DEFAULT_AGENT_HEIGHT)
    rows = []
    for name in scenarios:
        scenario = SCENARIOS[name]
        sample = np.linspace(0, scenario.frames - 1, frames).round().astype(int).tolist()
        scene = Scene(scenario, seed, w, sample)
        tallies = {d: _Tally(np.zeros(2), np.zeros(2)) for d in offsets}
        for i in sample:
            world = scene.recorded(i)
            x = float(world.x_cam)
            moved = scene.truth(world, x)
            for d in offsets:
                _add(tallies[d], moved, scene.truth(world, x + d), d, w, y_agent)
        for d, t in tallies.items():
            rows.append(Row(name, float(d), t.frames, _ratio(t.ground), _ratio(t.vehicles),
                            t.depth_error / t.known if t.known else float("nan"), 1.0 - t.known / t.pixels,
                            _mean(t.lane_errors), _mean(t.box_errors)))
    return rows


def markdown(rows: Sequence[Row]) -> str:
    """The rows as a markdown table, scenario by scenario, offsets in ascending order."""
    lines = [
        "| scenario | d (m) | frames | IoU free ground | IoU vehicles | inverse-depth MAE (codes) | unknown | "
        "lane x error (px) | box x error (px) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (list(SCENARIOS).index(r.scenario), r.offset_m)):
        lines.append(
            f"| {r.scenario} | {r.offset_m:+.2f} | {r.frames} | {r.iou_ground:.3f} | {r.iou_vehicles:.3f} | "
            f"{r.inv_depth_mae:.2f} | {100 * r.unknown:.1f} % | {r.lane_x_error:.2f} | {r.box_x_error:.2f} |"
        )
    return "\n".join(lines) + "\n"


def report(table: str, verdict: str, frames: int) -> str:
    """The markdown page ``videodrive view-check`` writes: what was compared, the table, what its columns mean and
    whether the goal is met."""
    return f"""# The agent's view against the moved camera

Written by `videodrive view-check` (`bench/view_check.py`). For each synthetic scenario, at {frames} frames spread
evenly over its clip (world seed 0, w = 224), the ground truth of the clip's own camera is re-projected to the
camera moved d m across the road (`envs/view.py`: the maps forward-warped by their own depth, the lanes and boxes
moved by the road's depth at their row), as VideoDrive-v0 with `view="agent"` re-projects a cached frame, and
compared with the ground truth the renderer computes for a camera truly at that place
(`Scene.truth(world, x + d)`). Design: docs/design.md, "The agent's view on recorded clips".

{table}
* IoU free ground: segmentation 0 below the horizon (the road and its verges where no vehicle stands: the drivable
  space as the maps hold it; they have no class that tells the road from the verge); IoU vehicles: segmentation
  > 0. Both over the pixels the re-projection knows, pooled over the frames.
* inverse-depth MAE: mean absolute difference of the uint8 inverse depth (255 = the depth of the bottom row) over
  the known pixels.
* unknown: the share of pixels nothing landed on (the strip the moved camera sees beside the recorded view, and
  the ground behind vehicles that the recorded camera could not see).
* lane x error: |x| at the agent row between each re-projected painted line and the same line rendered at the
  moved pose; box x error: between the centres of each vehicle's re-projected and rendered boxes (vehicles that a
  frame edge cuts left out).

Goal, free ground IoU ≥ {GOAL_IOU} at every offset within half a lane ({LANE_WIDTH_M / 2:g} m): {verdict}.
"""


def goal_met(rows: Sequence[Row]) -> dict[str, bool]:
    """Per scenario: whether the free ground's IoU is at least :data:`GOAL_IOU` at every offset within half a lane."""
    out: dict[str, bool] = {}
    for r in rows:
        if abs(r.offset_m) <= LANE_WIDTH_M / 2 + 1e-9:
            out[r.scenario] = out.get(r.scenario, True) and r.iou_ground >= GOAL_IOU
    return out


__all__ = ["FRAMES", "GOAL_IOU", "OFFSETS_M", "Row", "goal_met", "markdown", "measure", "report", "reproject"]
