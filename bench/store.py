"""The result store: one directory per run (env, agent, preset, seed), every file written atomically.

Layout under the store's root (``results/`` by default)::

    store.json                      the store's format version and the videodrive that wrote it
    slices.json                     the slice log: one record per `videodrive bench` into the store, with the
                                    machine's speed at its start and end (:mod:`videodrive.bench.slices`)
    driving.json                    the driving metrics of test episodes replayed by `videodrive rescore`, one
                                    entry per run, outside every run's seal (:mod:`videodrive.bench.rescore`)
    <env>/<agent>/<preset>/seed-<n>/
        config.json                 what the run is: its key, the profile, the resolved env and agent
                                    configs, package versions, the git revision, the perception cache's hashes
        status.json                 pending | running | finished | failed (with the traceback), and timings;
                                    a finished run's seal: the size and SHA-256 of each file below
        train.csv                   one row per training episode (reward, length, termination, wall time, …)
        train.partial.csv           the same while the run is unfinished (a resumed run truncates it to its
                                    checkpoint first)
        test.json                   the test episode over the whole video (Table 2), with per-step rewards
        test_closed_loop.json       a synthetic clip's run only, with the profile's closed_loop_test: the same test
                                    episode played in the closed loop of the clip's world (loop:<scenario>)
        checkpoint.pt               the learner's last checkpoint (ignored by git; what --resume continues from)
        claim.json                  while a `videodrive bench` trains the run: who (host, pid) and its heartbeat
                                    (:mod:`videodrive.bench.run_claim`); never sealed, removed when the run ends

Every file but the partial CSV is written to a private scratch name and renamed into place
(:func:`write_json`), so a reader never sees half a file and a SIGKILL leaves only scratch files that the
next writer sweeps (:mod:`videodrive.envs.scratch`). ``videodrive report`` reads this store alone.

Sealing: when a run finishes (:meth:`Run.finish`) its ``status.json`` records its key and the size and SHA-256 of
every file the report reads (:data:`SEALED_FILES`); :meth:`Run.seal_problems` says which of them no longer match
(truncated, edited or missing), so that a report never reads a damaged run as if it were whole. Runs finished
before sealing existed carry no seal and are read unchecked, as they always were.
"""

from __future__ import annotations

import csv
import errno
import json
import os
import re
import shutil
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from videodrive.agents.training_log import earlier_attempts_seconds
from videodrive.bench.provenance import package_versions
from videodrive.envs.cache import file_sha256
from videodrive.envs.errors import VideoDriveError
from videodrive.envs.scratch import make_scratch_dir, sweep_stale

#: Bump when the layout or a file's meaning changes: ``report`` refuses a store of another version.
STORE_VERSION = 1
STATUSES = ("pending", "running", "finished", "failed")
#: The files of a run that a finished run's seal covers: everything the report reads but status.json itself.
SEALED_FILES = ("config.json", "train.csv", "test.json", "test_closed_loop.json")


#: The preset of a run whose agent has none (the baselines).
NO_PRESET = "-"


class StoreError(VideoDriveError):
    """A result store that cannot be read: another format version, or damaged files."""


#: The errors of a disk that takes no more writes: full (space or quota), read-only, or not ours to write.
DISK_FAULTS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM})


class StoreWriteError(StoreError):
    """A store (or report folder) that takes no more writes: what :func:`disk_fault` says about it."""


def disk_fault_of(exc: BaseException) -> OSError | None:
    """The :data:`DISK_FAULTS` OSError that ``exc`` is or was caused by, else None."""
    seen = 0
    while exc is not None and seen < 10:
        if isinstance(exc, OSError) and exc.errno in DISK_FAULTS:
            return exc
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return None


def disk_fault(exc: OSError, where: str | os.PathLike[str]) -> StoreWriteError:
    """One line for a write that failed with ``exc`` in ``where`` (a store or report folder): the path, the free
    space there and what to do."""
    path = Path(exc.filename) if exc.filename else Path(where)
    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        free = f"{shutil.disk_usage(probe).free / 2**20:,.1f} MiB free there"
    except OSError:
        free = "free space unknown"
    reason = os.strerror(exc.errno).lower()
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        todo = "free some space"
    else:
        todo = f"make {where} writable"
    return StoreWriteError(f"cannot write {path}: {reason} ({free}); nothing half-written was sealed: {todo}, then "
                           "rerun the same `videodrive bench` with --resume to complete the grid")


@dataclass(frozen=True, order=True)
class RunKey:
    """What names one run."""

    env: str  # the env spec as the profile names it ("desert", "synthetic:curved-day", "TorcsOval-v0")
    agent: str
    preset: str  # the learners' preset; NO_PRESET for the baselines, which have none
    seed: int

    @property
    def relpath(self) -> Path:
        return Path(slug(self.env), self.agent, self.preset, f"seed-{self.seed}")

    def __str__(self) -> str:
        return f"{self.env} × {self.agent} ({self.preset}) seed {self.seed}"


def slug(text: str) -> str:
    """A file-name-safe form of an env spec: ``synthetic:curved-day`` → ``synthetic_curved-day``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "_"


def write_atomically(path: str | os.PathLike[str], write: Callable[[Path], None]) -> Path:
    """Have ``write(tmp)`` write a file in a scratch dir beside ``path``, then rename it onto ``path``. On failure
    the scratch dir goes and ``path`` is left as it was; a full or unwritable disk raises an OSError naming
    ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = make_scratch_dir(path.parent, path.name)
    try:
        tmp = scratch / path.name
        write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        if exc.errno in DISK_FAULTS:  # name the file that could not be written, not its scratch copy
            raise OSError(exc.errno, os.strerror(exc.errno), str(path)) from exc
        raise
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return path


def write_json(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically."""
    text = json.dumps(obj, indent=1, sort_keys=True, default=_jsonable) + "\n"
    return write_atomically(path, lambda tmp: tmp.write_text(text))


def _jsonable(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, (set, tuple)):
        return list(value)
    raise TypeError(f"{type(value).__name__} is not JSON-serialisable")


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise StoreError(f"{path} cannot be read ({exc}); delete its run directory and rerun it with --resume") from None


class Run:
    """One run's directory."""

    def __init__(self, root: Path, key: RunKey):
        self.key = key
        self.path = root / key.relpath

    # ----------------------------------------------------------------- paths
    @property
    def checkpoint(self) -> Path:
        return self.path / "checkpoint.pt"

    @property
    def train_csv(self) -> Path:
        return self.path / "train.csv"

    @property
    def partial_csv(self) -> Path:
        return self.path / "train.partial.csv"

    # ---------------------------------------------------------------- status
    def status(self) -> dict[str, Any]:
        f = self.path / "status.json"
        return read_json(f) if f.is_file() else {"status": "pending"}

    def set_status(self, status: str, **fields: Any) -> None:
        """Record ``status`` with ``fields`` on top of the previous status; a previous seal is dropped (only
        :meth:`finish` seals)."""
        assert status in STATUSES, status
        previous = {k: v for k, v in self.status().items() if k not in ("key", "files")}
        write_json(self.path / "status.json", {**previous, "status": status, **fields})

    def finish(self, **fields: Any) -> None:
        """Record the run as finished and seal its files: its key and each file's size and SHA-256 go into
        ``status.json`` (:meth:`seal_problems` checks them)."""
        self.set_status("finished", key=asdict(self.key), files=self.file_seals(), **fields)

    @property
    def finished(self) -> bool:
        return self.status()["status"] == "finished"

    # ------------------------------------------------------------------ seal
    def file_seals(self) -> dict[str, dict[str, Any]]:
        """The size and SHA-256 of each of :data:`SEALED_FILES` that the run has."""
        return {name: {"bytes": (self.path / name).stat().st_size, "sha256": file_sha256(self.path / name)}
                for name in SEALED_FILES if (self.path / name).is_file()}

    def seal_problems(self) -> dict[str, str] | None:
        """How the run's files differ from its seal: file name → what is wrong, for each truncated, edited or
        missing file ({} when every sealed file is intact); None for a run without a seal (unfinished, or
        finished before sealing existed)."""
        status = self.status()
        seals = status.get("files") if status["status"] == "finished" else None
        if seals is None:
            return None
        problems = {}
        for name, seal in sorted(seals.items()):
            f = self.path / name
            if not f.is_file():
                problems[name] = f"{name} is missing (sealed with {seal['bytes']} bytes)"
            elif (size := f.stat().st_size) != seal["bytes"]:
                problems[name] = f"{name} has {size} bytes, sealed with {seal['bytes']} (truncated or rewritten)"
            elif file_sha256(f) != seal["sha256"]:
                problems[name] = f"{name} was edited (its {size} bytes no longer have the sealed SHA-256)"
        return problems

    # ----------------------------------------------------------------- files
    def begin(self) -> None:
        """Make the directory and sweep what a killed writer left in it (its scratch dirs and half-written
        checkpoints); called by the run's one writer, once it holds the run's claim."""
        self.path.mkdir(parents=True, exist_ok=True)
        self.sweep()

    def sweep(self) -> None:
        """Remove what a dead writer of the run left: scratch dirs and the temp files of a checkpoint being saved."""
        sweep_stale(self.path)
        for tmp in self.path.glob(f"{self.checkpoint.name}.*.tmp"):
            tmp.unlink(missing_ok=True)

    def write_config(self, config: dict[str, Any]) -> None:
        write_json(self.path / "config.json", {"key": asdict(self.key), **config})

    def config(self) -> dict[str, Any]:
        return read_json(self.path / "config.json")

    def write_test(self, test: dict[str, Any]) -> None:
        write_json(self.path / "test.json", test)

    def test(self) -> dict[str, Any] | None:
        f = self.path / "test.json"
        return read_json(f) if f.is_file() else None

    def write_closed_loop_test(self, test: dict[str, Any]) -> None:
        """The test episode of a run trained on a synthetic clip, played again in the closed loop of its world."""
        write_json(self.path / "test_closed_loop.json", test)

    def closed_loop_test(self) -> dict[str, Any] | None:
        f = self.path / "test_closed_loop.json"
        return read_json(f) if f.is_file() else None

    def train_rows(self) -> list[dict[str, Any]]:
        """The training log rows (the final CSV of a finished run, else the partial one)."""
        f = self.train_csv if self.train_csv.is_file() else self.partial_csv
        if not f.is_file():
            return []
        with open(f, newline="") as fh:
            return list(csv.DictReader(fh))

    def train_rewards(self) -> list[float]:
        return [float(r["reward"]) for r in self.train_rows()]

    def seconds(self) -> float:
        """The run's wall time over all its attempts: ``status.json``'s ``seconds`` (the last attempt's, set up and
        test episode included) plus the training time of the attempts a ``--resume`` continued (from the
        training log, :func:`~videodrive.agents.training_log.earlier_attempts_seconds`)."""
        earlier = earlier_attempts_seconds([float(r["wall_time"]) for r in self.train_rows() if r.get("wall_time")])
        return float(self.status().get("seconds", 0.0)) + earlier

    def truncate_partial(self, episodes: int) -> None:
        """Keep the first ``episodes`` rows of the partial training log (what the checkpoint has seen)."""
        if not self.partial_csv.is_file():
            return
        with open(self.partial_csv, newline="") as fh:
            rows = list(csv.reader(fh))
        keep = rows[: 1 + episodes]

        def write(tmp: Path) -> None:
            with open(tmp, "w", newline="") as fh:
                csv.writer(fh).writerows(keep)

        write_atomically(self.partial_csv, write)

    def seal_train_log(self) -> None:
        """The partial training log becomes the final one (an atomic rename)."""
        if self.partial_csv.is_file():
            os.replace(self.partial_csv, self.train_csv)


class ResultStore:
    """A result store rooted at ``root``; created on first write, version-checked on every open."""

    def __init__(self, root: str | os.PathLike[str]):
        self.root = Path(root)

    def check_version(self) -> None:
        """Raise :class:`StoreError` when the store was written by another format version (or is no store)."""
        meta = self.root / "store.json"
        if not meta.is_file():
            if self.root.is_file() or any(self.root.glob("*.jsonl")):
                raise StoreError(f"{self.root} is a result store of an older videodrive (JSON lines); rerun the bench "
                                 "into a new --results directory")
            return
        version = read_json(meta).get("version")
        if version != STORE_VERSION:
            raise StoreError(f"result store {self.root} has format version {version}; this videodrive reads version "
                             f"{STORE_VERSION}: rerun the bench into a new --results directory (or use the videodrive "
                             "that wrote it)")

    def create(self) -> None:
        self.check_version()
        if not (self.root / "store.json").is_file():
            write_json(self.root / "store.json", {"version": STORE_VERSION, "videodrive": package_versions()["videodrive"]})

    def run(self, key: RunKey) -> Run:
        return Run(self.root, key)

    def runs(self) -> Iterator[Run]:
        """Every run with a seal or a config in the store, in key order (a sealed run is named by its seal, so that
        one whose config.json is damaged or gone is still listed)."""
        self.check_version()
        keys = [key for d in self.root.glob("*/*/*/seed-*") if (key := _key_of(d)) is not None]
        for key in sorted(keys):
            yield self.run(key)

    def damaged(self) -> list[tuple[Run, dict[str, str]]]:
        """Every sealed run whose files no longer match its seal, with what is wrong (:meth:`Run.seal_problems`)."""
        return [(run, problems) for run in self.runs() if (problems := run.seal_problems())]


def _key_of(run_dir: Path) -> RunKey | None:
    """The key of a run directory: from its seal in status.json, else from its config.json (None with neither)."""
    status, config = run_dir / "status.json", run_dir / "config.json"
    k = read_json(status).get("key") if status.is_file() else None
    if k is None and config.is_file():
        k = read_json(config)["key"]
    return None if k is None else RunKey(k["env"], k["agent"], k["preset"], int(k["seed"]))
