"""Lane backends for the worker-pool tests, defined outside videodrive (the workers import this module).

Importing it registers them; :func:`unregister` takes them out again (other tests list the registry).
"""

from __future__ import annotations

import os

import numpy as np

from videodrive.envs.perception.base import LANE_BACKENDS, LaneBackend, register


class Unpicklable:
    """A value that cannot be sent back from a worker process."""

    def __reduce__(self):
        raise TypeError("this lane result cannot be pickled (a test backend's on purpose)")


@register
class UnpicklableLanes(LaneBackend):
    """Returns a result that fails to pickle, except in the process that made the pool (so only the workers' fail)."""

    name = "test-unpicklable"
    defaults = {"parent": 0}

    def find(self, frame: np.ndarray) -> list[np.ndarray]:
        if os.getpid() == int(self.options["parent"]):
            return []
        return [Unpicklable()]  # type: ignore[list-item]


@register
class DyingLanes(LaneBackend):
    """Kills its worker process outright on the first frame it gets there (a crash, not an exception)."""

    name = "test-dying"
    defaults = {"parent": 0}

    def find(self, frame: np.ndarray) -> list[np.ndarray]:
        if os.getpid() != int(self.options["parent"]):
            os._exit(0)  # exit code 0: the old pool counted only non-zero exits as dead
        return []


TEST_BACKENDS = (UnpicklableLanes, DyingLanes)


def register_all() -> None:
    """Put the test backends (back) in the lane registry."""
    for cls in TEST_BACKENDS:
        register(cls)


def unregister() -> None:
    """Take the test backends out of the lane registry."""
    for cls in TEST_BACKENDS:
        LANE_BACKENDS.pop(cls.name, None)
