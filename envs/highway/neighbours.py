"""The vehicles ahead of and behind a vehicle on a lane, as highway-env finds them, measuring each vehicle once.

highway-env's ``Road.neighbour_vehicles(vehicle, lane_index)`` projects every other vehicle on the lane
(``lane.local_coordinates``, then ``lane.on_lane``) and keeps the nearest one ahead and the nearest one behind.
Every IDM vehicle asks it several times a simulation step (its own lane, then each lane MOBIL weighs, for itself
and for the vehicles it would cut in front of), so on HighwayMeta-v0 (10 vehicles, 4 lanes) it takes about a
quarter of a step with random actions (docs/measurements.md#the-fast-paths), almost all of it projecting the same vehicles on the same lanes
again. :class:`NeighbourCacheRoad` keeps each projection, keyed by the lane and the position it projected, so a
vehicle that has not moved is measured on a lane once; what is kept is highway-env's own result, so every answer
is the same, bit for bit. The kept projections are dropped when the road steps (the vehicles move then).
"""

from __future__ import annotations

from highway_env.road.lane import AbstractLane
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark

#: highway-env's margin (m) round a lane's width within which a vehicle counts as on it, for neighbours.
ON_LANE_MARGIN = 1


class NeighbourCacheRoad(Road):
    """highway-env's road whose :meth:`neighbour_vehicles` measures a vehicle on a lane once per position (see
    the module docstring); everything else is highway-env's."""

    @classmethod
    def of(cls, road: Road) -> NeighbourCacheRoad:
        """The same road (its network, vehicles and random generator, not copies) with the cached projections."""
        cached = cls.__new__(cls)
        cached.__dict__.update(road.__dict__)
        cached._projections = {}
        return cached

    def _projection(self, lane: AbstractLane, position) -> tuple[float, float, bool]:
        """``(longitudinal, lateral, on the lane within the margin)`` of ``position`` on ``lane``, highway-env's."""
        key = (id(lane), float(position[0]), float(position[1]))
        found = self._projections.get(key)
        if found is None:
            s, lat = lane.local_coordinates(position)
            found = self._projections[key] = (s, lat, lane.on_lane(position, s, lat, margin=ON_LANE_MARGIN))
        return found

    def step(self, dt: float) -> None:
        super().step(dt)
        self._projections.clear()

    def neighbour_vehicles(self, vehicle: Vehicle, lane_index: LaneIndex = None) -> tuple[Vehicle | None, Vehicle | None]:
        """highway-env's preceding and following vehicles of ``vehicle`` on ``lane_index`` (default: its own
        lane), from the kept projections; the search itself is highway-env 1.12's, line for line."""
        if self.neighbour_vehicles_connected_lanes:
            return super().neighbour_vehicles(vehicle, lane_index)  # searches connected lanes too: not cached
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        lane = self.network.get_lane(lane_index)
        s = self._projection(lane, vehicle.position)[0]
        s_front = s_rear = None
        v_front = v_rear = None
        for v in self.vehicles + self.objects:
            if v is vehicle or isinstance(v, Landmark):
                continue
            s_v, _, on_lane = self._projection(lane, v.position)
            if not on_lane:
                continue
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front = s_v
                v_front = v
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear = s_v
                v_rear = v
        return v_front, v_rear
