"""Executors: where the runs of a grid execute — this process, local worker processes, or Ray tasks.

Each executor takes the grid's :class:`~videodrive.bench.runner.RunSpec` list and calls
:func:`videodrive.bench.runner.execute` once per run, which writes only into that run's directory of the
store. So every executor gives the same store, and the same seeds give the same tables, locally or on a
cluster. :meth:`Executor.run` yields ``(spec, status)`` as runs end, for the progress display.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing import get_context

from videodrive.bench.runner import RunSpec, execute
from videodrive.envs.errors import ConfigError

EXECUTORS = ("local", "ray")


class Executor:
    """Runs specs and yields ``(spec, status)`` as each run ends (``finished`` or ``failed``)."""

    def __init__(self, workers: int = 1):
        if not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"--workers {workers!r}: give an integer ≥ 1")
        self.workers = workers

    def run(self, specs: Sequence[RunSpec], store_root: str, resume: bool) -> Iterator[tuple[RunSpec, str]]:
        raise NotImplementedError

    def started(self) -> int:
        """How many runs are executing right now (for the progress display)."""
        return 0


def _threads_per_worker(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)


def use_threads(threads: int) -> None:
    """Compute on ``threads`` threads: torch's pool and the BLAS numpy calls (acting in numpy, agents/numpy_acting.py),
    so that the workers of a grid share the cores instead of each starting a pool the size of the machine."""
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(threads)
    threadpool_limits(threads, user_api="blas")


def _init_worker(threads: int) -> None:
    """Bench worker start-up: end with the parent, and share the cores (one torch/BLAS/OpenCV pool per worker)."""
    from videodrive.envs.orphans import die_with_parent

    die_with_parent()
    use_threads(threads)
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover - opencv is a dependency
        pass


class LocalExecutor(Executor):
    """``workers == 1``: each run in this process, in grid order; more: a pool of spawned worker processes."""

    def __init__(self, workers: int = 1):
        super().__init__(workers)
        self._running = 0

    def started(self) -> int:
        return self._running

    def run(self, specs: Sequence[RunSpec], store_root: str, resume: bool) -> Iterator[tuple[RunSpec, str]]:
        if self.workers == 1:
            for spec in specs:
                self._running = 1
                status = execute(spec, store_root, resume)
                self._running = 0
                yield spec, status
            return
        threads = _threads_per_worker(self.workers)
        with ProcessPoolExecutor(self.workers, mp_context=get_context("spawn"), initializer=_init_worker,
                                 initargs=(threads,)) as pool:
            pending: dict[Future, RunSpec] = {pool.submit(execute, s, store_root, resume): s for s in specs}
            try:
                while pending:
                    self._running = min(self.workers, len(pending))
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in done:
                        yield pending.pop(fut), fut.result()
            finally:
                for fut in pending:
                    fut.cancel()
        self._running = 0


class RayExecutor(Executor):
    """Each run is one Ray task. The cluster is ``$RAY_ADDRESS`` when set, else a local Ray with ``workers`` CPUs."""

    def __init__(self, workers: int = 1):
        super().__init__(workers)
        try:
            import ray
        except ImportError:
            raise ConfigError("--executor ray needs Ray: pip install 'videodrive[ray]'") from None
        self.ray = ray
        self._running = 0

    def started(self) -> int:
        return self._running

    def run(self, specs: Sequence[RunSpec], store_root: str, resume: bool) -> Iterator[tuple[RunSpec, str]]:
        ray = self.ray
        own = not ray.is_initialized()
        if own:
            address = os.environ.get("RAY_ADDRESS")
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=False)
        try:
            task = ray.remote(num_cpus=1)(_ray_execute)
            threads = 1 if not os.environ.get("RAY_ADDRESS") else 0
            refs = {task.remote(s, str(store_root), resume, threads): s for s in specs}
            while refs:
                self._running = min(len(refs), self.workers)
                ready, _ = ray.wait(list(refs), num_returns=1)
                for ref in ready:
                    yield refs.pop(ref), ray.get(ref)
        finally:
            self._running = 0
            if own:
                ray.shutdown()


def _ray_execute(spec: RunSpec, store_root: str, resume: bool, threads: int) -> str:
    if threads:
        use_threads(threads)
    return execute(spec, store_root, resume)


def make_executor(name: str, workers: int = 1) -> Executor:
    """The executor called ``name`` (:data:`EXECUTORS`)."""
    if name == "local":
        return LocalExecutor(workers)
    if name == "ray":
        return RayExecutor(workers)
    raise ConfigError(f"unknown executor {name!r}; choose one of {list(EXECUTORS)}")
