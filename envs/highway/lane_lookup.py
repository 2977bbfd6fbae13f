"""The lane closest to a position, as highway-env finds it, measuring only the lanes that can be closest.

highway-env's ``RoadNetwork.get_closest_lane_index(position, heading)`` measures
``lane.distance_with_heading(position, heading)`` for every lane of the network and takes the first smallest
(``np.argmin``). Every vehicle calls it on every simulation step, so on TorcsOval's 24 lanes it is a tenth of a
fast A2C-MA training step (docs/measurements.md#the-fast-paths). :class:`PrunedRoadNetwork` returns the same index by measuring
only the lanes whose lower bound (:func:`box_distance` to a box holding the lane's centre line) does not exceed
the best distance measured so far, in order of their bounds; ties go to the first lane in the network's order,
as ``np.argmin``'s do. The measured distances are highway-env's own, so the result is the same, bit for bit.

Why the bound holds: for a straight or circular lane, ``distance_with_heading`` is ``|lateral| + how far the
longitudinal coordinate lies outside [0, length] + |heading difference|``. The first two terms are the length of
a path from the position to a point of the lane's centre line (across to the lane, then along it), so they are at
least the straight-line distance to the centre line, which is at least the distance to any box holding it.
"""

from __future__ import annotations

import math

import numpy as np
from highway_env.road.lane import AbstractLane, CircularLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

#: Spacing (m) of the points a circular lane's box is taken round; the box is widened by it, so it holds the arc.
ARC_STEP = 0.5
#: Subtracted from every bound (m), so that a float rounding can never lift a bound above its lane's distance.
BOUND_MARGIN = 1e-6


def lane_box(lane: AbstractLane) -> tuple[float, float, float, float] | None:
    """``(x_min, y_min, x_max, y_max)`` of a box holding the lane's centre line, or None for a lane type whose
    distance the bound was not shown for (such a lane is always measured)."""
    if type(lane) is StraightLane:
        (x0, y0), (x1, y1) = lane.start, lane.end
        return min(x0, x1), min(y0, y1), max(x0, x1), max(y0, y1)
    if type(lane) is CircularLane:
        n = max(2, math.ceil(lane.length / ARC_STEP) + 1)
        points = np.array([lane.position(s, 0.0) for s in np.linspace(0.0, lane.length, n)])
        step = lane.length / (n - 1)  # every point of the arc lies within step / 2 of a sampled one
        (x0, y0), (x1, y1) = points.min(axis=0) - step, points.max(axis=0) + step
        return float(x0), float(y0), float(x1), float(y1)
    return None


def box_distance(position: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """The Euclidean distance from ``position`` to each box ``(x_min, y_min, x_max, y_max)`` of ``boxes`` (N, 4)."""
    dx = np.maximum(np.maximum(boxes[:, 0] - position[0], position[0] - boxes[:, 2]), 0.0)
    dy = np.maximum(np.maximum(boxes[:, 1] - position[1], position[1] - boxes[:, 3]), 0.0)
    return np.hypot(dx, dy)


class PrunedRoadNetwork(RoadNetwork):
    """highway-env's road network whose :meth:`get_closest_lane_index` measures only the lanes that can be closest
    (see the module docstring); everything else is highway-env's."""

    @classmethod
    def of(cls, network: RoadNetwork) -> PrunedRoadNetwork:
        """The same network (the same graph and lanes, not copies) with the pruned lookup."""
        pruned = cls.__new__(cls)
        pruned.__dict__.update(network.__dict__)
        pruned._index = None
        return pruned

    def add_lane(self, _from: str, _to: str, lane: AbstractLane) -> None:
        super().add_lane(_from, _to, lane)
        self._index = None

    def _lanes(self) -> tuple[list[LaneIndex], list[AbstractLane], np.ndarray]:
        """Every lane in the network's order, with its index and its box (unbounded: −inf … inf)."""
        if getattr(self, "_index", None) is None:
            indexes, lanes, boxes = [], [], []
            for _from, to_dict in self.graph.items():
                for _to, group in to_dict.items():
                    for _id, lane in enumerate(group):
                        indexes.append((_from, _to, _id))
                        lanes.append(lane)
                        boxes.append(lane_box(lane) or (-np.inf, -np.inf, np.inf, np.inf))
            self._index = (indexes, lanes, np.array(boxes, dtype=float).reshape(-1, 4))
        return self._index

    def get_closest_lane_index(self, position: np.ndarray, heading: float | None = None) -> LaneIndex:
        """highway-env's closest lane to ``position`` (weighing the heading difference when ``heading`` is
        given): the same index as :meth:`RoadNetwork.get_closest_lane_index`, from fewer lanes measured."""
        point = np.asarray(position, dtype=float)
        if not np.all(np.isfinite(point)) or (heading is not None and not math.isfinite(heading)):
            return super().get_closest_lane_index(position, heading)  # NaN distances: np.argmin's own rule
        indexes, lanes, boxes = self._lanes()
        bounds = box_distance(point, boxes) - BOUND_MARGIN
        best, best_i = math.inf, None
        for i in np.argsort(bounds, kind="stable"):
            if bounds[i] > best:
                break
            d = lanes[i].distance_with_heading(position, heading)
            if d < best or (d == best and i < best_i) or best_i is None:
                best, best_i = d, int(i)
        return indexes[best_i]
