"""The adapters on highway-env's own road machinery: the references the cheaper lookups are measured against.

``videodrive``'s adapters replace two pieces of highway-env's road with ones that give the same answers with
less work (TorcsOval-v0: the pruned closest-lane lookup; HighwayMeta-v0: the cached neighbour search). These
subclasses put highway-env's own back, for the tests that compare answers and trajectories and for the
benchmarks that time both.
"""

from __future__ import annotations

from highway_env.envs.highway_env import HighwayEnvFast
from highway_env.envs.racetrack_env import RacetrackEnvOval

from videodrive.envs.highway.meta import HighwayMetaEnv
from videodrive.envs.highway.torcs import TorcsOvalEnv


class UnprunedTorcsOval(TorcsOvalEnv):
    """TorcsOval-v0 with highway-env's own closest-lane lookup (every lane measured)."""

    def _make_road(self) -> None:
        RacetrackEnvOval._make_road(self)


class PlainRoadMeta(HighwayMetaEnv):
    """HighwayMeta-v0 on highway-env's own road (every neighbour search projects every vehicle)."""

    def _create_road(self) -> None:
        HighwayEnvFast._create_road(self)
