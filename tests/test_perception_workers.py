"""The perception worker pool (envs/perception/workers.py): same results as one process, and no hang on a worker's failure."""

from __future__ import annotations

import os
import threading

import pytest

from helpers import worker_backends
from helpers.perception_clips import write_road
from videodrive.envs.perception import build_cache, perceive_frames
from videodrive.envs.perception.workers import PerceptionWorkerError, backend_modules
from videodrive.envs.perception.base import Backends

W = 224
worker_backends.unregister()  # registered by the import; the fixture registers them for each test


@pytest.fixture(autouse=True)
def test_backends():
    """The test lane backends, registered for one test only (the workers import their module themselves)."""
    worker_backends.register_all()
    yield
    worker_backends.unregister()


@pytest.fixture
def road(tmp_path):
    return write_road(tmp_path / "road.mp4", n=24)


def finishes_within(seconds: float, fn) -> BaseException | None:
    """Run ``fn`` in a thread; fail the test if it has not ended in ``seconds`` (a hang); its exception, if any."""
    caught: list[BaseException] = []

    def body():
        try:
            fn()
        except BaseException as exc:  # noqa: BLE001  (handed to the test)
            caught.append(exc)

    t = threading.Thread(target=body, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"perception did not end within {seconds} s: the worker pool hangs"
    return caught[0] if caught else None


@pytest.mark.parametrize("backend, message", [
    ("test-unpicklable", r"perception worker failed on frame \d+: .*cannot be pickled"),
    ("test-dying", r"perception worker died on frame \d+"),
])
def test_a_failing_worker_ends_perceive_with_one_clear_error(road, tmp_path, backend, message):
    spec = {"lanes": {"name": backend, "parent": os.getpid()}}
    exc = finishes_within(60, lambda: list(perceive_frames(road, spec, W, workers=2)))
    assert isinstance(exc, PerceptionWorkerError), exc
    assert __import__("re").search(message, str(exc)), str(exc)
    exc = finishes_within(60, lambda: build_cache(road, spec, cache_dir=tmp_path / "cache", workers=2))
    assert isinstance(exc, PerceptionWorkerError)
    assert not any((tmp_path / "cache").iterdir())  # nothing half-written left


def test_the_workers_import_the_backends_module():
    backends = Backends.build({"lanes": {"name": "test-unpicklable"}}, W)
    assert worker_backends.__name__ in backend_modules(backends)


@pytest.mark.parametrize("workers", [2, 3])
def test_any_number_of_workers_gives_every_frame_in_order(road, tmp_path, workers):
    config = {"lanes": "hough", "depth": "ground-plane"}
    one = build_cache(road, config, cache_dir=tmp_path / "one")
    many = build_cache(road, config, cache_dir=tmp_path / f"w{workers}", workers=workers)
    assert many.n_frames == one.n_frames == 24
    assert many.meta["tables_sha256"] == one.meta["tables_sha256"]
