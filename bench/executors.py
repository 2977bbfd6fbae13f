"""Executors: where the runs of a grid execute — this process, local worker processes, or Ray tasks.

Each executor takes the grid's :class:`~videodrive.bench.runner.RunSpec` list and calls
:func:`videodrive.bench.runner.execute` once per run, which writes only into that run's directory of the
store. So every executor gives the same store, and the same seeds give the same tables, locally or on a
cluster. :meth:`Executor.run` yields ``(spec, status)`` as runs end, for the progress display.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Iterator, Sequence
from multiprocessing import connection, get_context
from multiprocessing.connection import Connection
from typing import Any

import cv2
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from videodrive.bench.run_claim import live_holder, read_holder, remove_claim
from videodrive.bench.runner import FAILED, RunSpec, execute
from videodrive.bench.store import ResultStore
from videodrive.envs.errors import ConfigError
from videodrive.envs.orphans import die_with_parent

EXECUTORS = ("local", "ray")


class Executor:
    """Runs specs and yields ``(spec, status)`` as each run ends (what :func:`~videodrive.bench.runner.execute`
    returns: ``finished``, ``failed``, or ``skipped``/``claimed`` for a run another writer did or holds)."""

    def __init__(self, workers: int = 1, retries: int = 1):
        if not isinstance(workers, int) or workers < 1:
            raise ConfigError(f"--workers {workers!r}: give an integer ≥ 1")
        self.workers = workers
        self.retries = check_retries(retries)  # how often a run whose worker died is tried again

    def run(self, specs: Sequence[RunSpec], store_root: str, resume: bool) -> Iterator[tuple[RunSpec, str]]:
        raise NotImplementedError

    def started(self) -> int:
        """How many runs are executing right now (for the progress display)."""
        return 0


def check_retries(retries: int) -> int:
    """``retries`` when it is a count (≥ 0); a :class:`ConfigError` otherwise."""
    if not isinstance(retries, int) or retries < 0:
        raise ConfigError(f"--retries {retries!r}: give an integer ≥ 0")
    return retries


def _threads_per_worker(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)


def use_threads(threads: int) -> None:
    """Compute on ``threads`` threads: torch's pool and the BLAS numpy calls (acting in numpy, agents/numpy_acting.py),
    so that the workers of a grid share the cores instead of each starting a pool the size of the machine."""
    import torch  # deferred: torch's start-up, paid only by a process that trains

    torch.set_num_threads(threads)
    threadpool_limits(threads, user_api="blas")


def _init_worker(threads: int) -> None:
    """Bench worker start-up: end with the parent, share the cores (one torch/BLAS/OpenCV pool per worker), and hold
    no semaphore that its death would leak."""
    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the parent stops the workers
    use_threads(threads)
    # tqdm's default lock is a multiprocessing semaphore, which a worker killed with SIGKILL would leak (the
    # resource tracker warns of it at the end); a worker's bars need only a lock of its own threads.
    tqdm.set_lock(threading.RLock())
    cv2.setNumThreads(1)


def death_reason(exitcode: int | None) -> str:
    """What a worker's exit code says about how it died: the signal (SIGKILL: "killed, perhaps for memory", what
    the kernel's OOM killer sends), or the exit status."""
    if exitcode is None:
        return "it vanished without an exit status"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        why = {"SIGKILL": "killed, perhaps for memory (the kernel's OOM killer sends SIGKILL)",
               "SIGSEGV": "a segmentation fault", "SIGBUS": "a bus error", "SIGABRT": "aborted"}.get(name, "a signal")
        return f"it was ended by {name}: {why}"
    return f"it exited with status {exitcode}"


def record_dead_worker(spec: RunSpec, store_root: str, pid: int | None, reason: str, final: bool) -> None:
    """Record in the store that the worker ``pid`` running ``spec`` died of ``reason``: its claim, scratch dirs and
    half-written checkpoint go, and the run is failed (``final``: with no retry to come) with the reason."""
    run = ResultStore(store_root).run(spec.key)
    if pid is not None:
        remove_claim(run.path, pid=pid)
    elif (dead := read_holder(run.path)) is not None and not dead.alive():  # a Ray worker's: its pid is not known here
        remove_claim(run.path, inode=dead.inode)
    holder = live_holder(run.path)
    if holder is not None or not run.path.is_dir():  # another writer holds the run now, or it never began
        return
    run.sweep()
    st = run.status()
    if st["status"] == "finished":
        return
    message = f"the worker process {f'(pid {pid}) ' if pid is not None else ''}running it died: {reason}"
    run.set_status("failed", error=message + ("" if final else "; retried from its last checkpoint"),
                   worker_deaths=[*st.get("worker_deaths", []), reason],
                   **({"seconds": round(time.time() - st["started"], 3)} if st.get("started") else {}))


def _worker_main(conn: Connection, threads: int) -> None:
    """A bench worker: runs each ``(spec, store_root, resume)`` it receives, sends back ``("ok", status)`` or
    ``("error", exception)``, and ends on None or when the parent's end of the pipe closes."""
    _init_worker(threads)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            reply: tuple[str, object] = ("ok", execute(*task))
        except Exception as exc:  # noqa: BLE001 - the parent raises it (a full disk, an unreadable store)
            reply = ("error", exc)
        try:
            conn.send(reply)
        except Exception:  # noqa: BLE001 - an exception that does not pickle goes as its traceback
            conn.send(("error", RuntimeError(traceback.format_exc())))


class _Worker:
    """One worker process of :class:`LocalExecutor` and the run it is on."""

    def __init__(self, ctx: Any, threads: int):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, threads), daemon=True, name="videodrive-bench-worker")
        self.proc.start()
        child.close()
        self.task: tuple[RunSpec, bool, int] | None = None  # (spec, resume, attempt)

    def stop(self, kill: bool) -> None:
        """End the process: ask it to (``kill``: SIGKILL it), wait for it, close the pipe."""
        if kill:
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except OSError:
                pass
        self.proc.join(timeout=None if kill else 30)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join()
        self.conn.close()
        self.proc.close()


class LocalExecutor(Executor):
    """``workers == 1``: each run in this process, in grid order; more: that many spawned worker processes, each
    running one run at a time. A worker that dies (a signal, the OOM killer, a crash of native code) fails its run
    with the reason, is replaced by a fresh one, and its run is retried up to ``retries`` times from its last
    checkpoint; the runs on the other workers go on."""

    def __init__(self, workers: int = 1, retries: int = 1):
        super().__init__(workers, retries)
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
        ctx = get_context("spawn")
        queue = deque((spec, resume, 0) for spec in specs)
        workers: list[_Worker] = []
        clean = False
        try:
            while queue or any(w.task for w in workers):
                for w in workers:
                    if w.task is None and queue:
                        w.task = queue.popleft()
                        w.conn.send((w.task[0], store_root, w.task[1]))
                while queue and len(workers) < self.workers:
                    w = _Worker(ctx, threads)
                    workers.append(w)
                    w.task = queue.popleft()
                    w.conn.send((w.task[0], store_root, w.task[1]))
                busy = [w for w in workers if w.task is not None]
                self._running = len(busy)
                ready = set(connection.wait([w.conn for w in busy] + [w.proc.sentinel for w in busy]))
                for w in busy:
                    if w.conn not in ready and w.proc.sentinel not in ready:
                        continue
                    spec, _, attempt = w.task
                    reply = None
                    if w.conn.poll():
                        try:
                            reply = w.conn.recv()
                        except (EOFError, OSError):
                            reply = None
                    if reply is not None:
                        w.task = None
                        kind, value = reply
                        if kind == "error":
                            raise value
                        yield spec, value
                        continue
                    if w.proc.is_alive():  # the pipe closed first; the exit status follows
                        w.proc.join(timeout=10)
                    pid, reason = w.proc.pid, death_reason(w.proc.exitcode)
                    workers.remove(w)
                    w.task = None
                    w.stop(kill=True)
                    retry = attempt < self.retries
                    record_dead_worker(spec, store_root, pid, reason, final=not retry)
                    if retry:
                        print(f"note: {spec.key}: its worker (pid {pid}) died, {reason}; retrying it from its last "
                              "checkpoint", file=sys.stderr, flush=True)
                        queue.appendleft((spec, True, attempt + 1))
                    else:
                        yield spec, FAILED
            clean = True
        finally:
            self._running = 0
            for w in workers:
                task, pid = w.task, w.proc.pid
                w.stop(kill=not clean)
                if task is not None:  # stopped mid-run (an error, Ctrl-C): its claim and scratch go; --resume continues it
                    run = ResultStore(store_root).run(task[0].key)
                    if remove_claim(run.path, pid=pid):
                        run.sweep()


class RayExecutor(Executor):
    """Each run is one Ray task. The cluster is ``$RAY_ADDRESS`` when set, else a local Ray with ``workers`` CPUs.
    A task whose worker dies fails its run with the reason and is retried up to ``retries`` times from its
    last checkpoint (Ray's own task retries are off, so that a retry resumes)."""

    def __init__(self, workers: int = 1, retries: int = 1):
        super().__init__(workers, retries)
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
            task = ray.remote(num_cpus=1, max_retries=0)(_ray_execute)
            threads = 1 if not os.environ.get("RAY_ADDRESS") else 0
            refs = {task.remote(s, str(store_root), resume, threads): (s, 0) for s in specs}
            while refs:
                self._running = min(len(refs), self.workers)
                ready, _ = ray.wait(list(refs), num_returns=1)
                for ref in ready:
                    spec, attempt = refs.pop(ref)
                    try:
                        status = ray.get(ref)
                    except ray.exceptions.RayTaskError as exc:  # execute raised: a full disk, an unreadable store
                        cause = getattr(exc, "cause", None)
                        raise (cause if isinstance(cause, BaseException) else exc) from None
                    except ray.exceptions.RayError as exc:  # the task's worker died (a signal, out of memory)
                        said = str(exc).strip().splitlines()
                        reason = f"its Ray worker died ({type(exc).__name__}{': ' + said[0] if said else ''})"
                        retry = attempt < self.retries
                        record_dead_worker(spec, str(store_root), None, reason, final=not retry)
                        if retry:
                            refs[task.remote(spec, str(store_root), True, threads)] = (spec, attempt + 1)
                            continue
                        status = FAILED
                    yield spec, status
        finally:
            self._running = 0
            if own:
                ray.shutdown()


def _ray_execute(spec: RunSpec, store_root: str, resume: bool, threads: int) -> str:
    if threads:
        use_threads(threads)
    return execute(spec, store_root, resume)


def make_executor(name: str, workers: int = 1, retries: int = 1) -> Executor:
    """The executor called ``name`` (:data:`EXECUTORS`); a run whose worker dies is retried ``retries`` times."""
    if name == "local":
        return LocalExecutor(workers, retries)
    if name == "ray":
        return RayExecutor(workers, retries)
    raise ConfigError(f"unknown executor {name!r}; choose one of {list(EXECUTORS)}")
