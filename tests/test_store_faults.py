"""Faults of long unattended grids: a worker that dies, two writers on one store, a full or unwritable disk."""

from __future__ import annotations

import errno
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from videodrive.bench import cli
from videodrive.bench import store as store_module
from videodrive.bench.commands.bench import MAX_FAILURES_STATUS, failures_exit_status
from videodrive.bench.run_claim import CLAIM_FILE, live_holder, read_holder, try_claim
from videodrive.bench.store import ResultStore, RunKey
from videodrive.envs.scratch import owner_pid, process_running

#: pg-ma checkpoints after every 5 episodes; 12 episodes leave time to kill a worker past its first checkpoint.
GRID = ["--profile", "smoke", "--envs", "synthetic:straight-day", "--agents", "pg-ma", "random", "--seeds", "2",
        "--episodes", "12"]
TABLES = ("table1.md", "table1.csv", "table1.tex", "table2.md", "table2.csv", "table2.tex", "claims.md")
KILLED = RunKey("synthetic:straight-day", "pg-ma", "fast", 0)


def tables(reports: Path) -> dict[str, str]:
    return {name: (reports / name).read_text() for name in TABLES}


def command(*args: str) -> list[str]:
    return [sys.executable, "-m", "videodrive.bench.cli", *args]


def leftovers(results: Path) -> list[Path]:
    """Scratch dirs, temp files and claim files left in a store."""
    return [p for p in results.rglob("*") if owner_pid(p) is not None or p.name.endswith(".tmp") or p.name == CLAIM_FILE]


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[str, str]:
    """The tables of the grid run uninterrupted, in this process."""
    root = tmp_path_factory.mktemp("reference")
    assert cli.main(["bench", *GRID, "--results", str(root / "results"), "--reports", str(root / "reports"),
                     "--no-progress"]) == 0
    return tables(root / "reports")


def kill_a_worker_mid_run(tmp_path: Path, *extra: str, stop_the_grid: int | None = None,
                          ) -> tuple[subprocess.CompletedProcess, list[psutil.Process], int]:
    """Run the grid on 2 workers and SIGKILL the worker of :data:`KILLED` once it is past its first checkpoint
    (``stop_the_grid``: send that signal to the command instead); returns the finished command, every process it
    started, and the pid of the worker that ran :data:`KILLED`."""
    results = tmp_path / "results"
    proc = subprocess.Popen(command("bench", *GRID, "--workers", "2", "--results", str(results), "--reports",
                                    str(tmp_path / "reports"), "--no-progress", *extra),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    run = ResultStore(results).run(KILLED)
    parent = psutil.Process(proc.pid)
    seen: dict[int, psutil.Process] = {}
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            seen.update({c.pid: c for c in parent.children(recursive=True)})
            rows = len(run.partial_csv.read_text().splitlines()) if run.partial_csv.is_file() else 0
            pid = json.loads((run.path / "status.json").read_text()).get("pid") if rows else None
        except (OSError, ValueError, psutil.Error):
            continue
        if rows >= 7 and pid and pid != proc.pid:  # past the checkpoint after episode 5, in a worker
            os.kill(pid if stop_the_grid is None else proc.pid, signal.SIGKILL if stop_the_grid is None else stop_the_grid)
            break
        time.sleep(0.02)
    else:
        proc.kill()
        pytest.fail(f"the grid ended before a worker could be killed mid-run: {proc.communicate()[1][-3000:]}")
    out, err = proc.communicate(timeout=300 if stop_the_grid is None else 60)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err), list(seen.values()), pid


def assert_nothing_left(processes: list[psutil.Process], results: Path) -> None:
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(process_running(p.pid) for p in processes):
        time.sleep(0.1)
    assert not [p.pid for p in processes if process_running(p.pid)]
    assert leftovers(results) == []


# ------------------------------------------------------------ a worker dies
def test_a_killed_worker_fails_its_run_and_the_grid_goes_on(tmp_path, reference):
    done, processes, pid = kill_a_worker_mid_run(tmp_path, "--retries", "0")
    results = tmp_path / "results"
    assert done.returncode == 1, done.stderr[-3000:]  # the count of failed runs; the grid went on to its end
    assert f"1 failed: {KILLED}" in done.stdout
    assert "Traceback" not in done.stderr and "leaked" not in done.stderr and "BrokenProcessPool" not in done.stderr
    status = {r.key: r.status() for r in ResultStore(results).runs()}
    assert status[KILLED]["status"] == "failed"
    assert f"pid {pid}" in status[KILLED]["error"] and "SIGKILL" in status[KILLED]["error"]
    assert "killed, perhaps for memory" in status[KILLED]["error"]
    assert all(s["status"] == "finished" for k, s in status.items() if k != KILLED)
    assert_nothing_left(processes, results)
    again = subprocess.run(command("bench", *GRID, "--resume", "--results", str(results), "--reports",
                                   str(tmp_path / "reports"), "--no-progress"), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-3000:]
    assert "ran 1 run(s)" in again.stdout
    assert tables(tmp_path / "reports") == reference
    assert cli.main(["report", "--strict", "--results", str(results), "--reports", str(tmp_path / "strict")]) == 0


def test_a_killed_worker_s_run_is_retried_from_its_checkpoint(tmp_path, reference):
    done, processes, pid = kill_a_worker_mid_run(tmp_path)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "0 failed" in done.stdout and f"{KILLED}: its worker (pid {pid}) died" in done.stderr
    assert "retrying it from its last checkpoint" in done.stderr and "Traceback" not in done.stderr
    status = ResultStore(tmp_path / "results").run(KILLED).status()
    assert status["status"] == "finished" and "SIGKILL" in status["worker_deaths"][0]
    assert_nothing_left(processes, tmp_path / "results")
    assert tables(tmp_path / "reports") == reference


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_to_the_command_stops_the_grid_cleanly_and_resume_completes_it(tmp_path, reference, signum):
    started = time.monotonic()
    done, processes, _ = kill_a_worker_mid_run(tmp_path, stop_the_grid=signum)
    results = tmp_path / "results"
    assert done.returncode == 128 + signum, done.stderr[-3000:]
    assert time.monotonic() - started < 120
    assert f"videodrive bench: stopped by {signal.Signals(signum).name}" in done.stderr and "--resume" in done.stderr
    assert "Traceback" not in done.stderr and "leaked" not in done.stderr
    last = json.loads((results / "slices.json").read_text())["slices"][-1]
    assert last["interrupted"] is True and last["ended"] is not None
    assert_nothing_left(processes, results)
    assert ResultStore(results).run(KILLED).status()["status"] == "running"  # not finished: --resume continues it
    again = subprocess.run(command("bench", *GRID, "--resume", "--results", str(results), "--reports",
                                   str(tmp_path / "reports"), "--no-progress"), capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-3000:]
    assert tables(tmp_path / "reports") == reference


def test_the_exit_status_counts_the_failed_runs():
    assert [failures_exit_status(n) for n in (0, 1, 7)] == [0, 1, 7]
    assert failures_exit_status(250) == MAX_FAILURES_STATUS == 100


# ------------------------------------------------------- one writer per run
def test_two_concurrent_benches_train_each_run_once(tmp_path, reference):
    results = tmp_path / "results"
    procs = [subprocess.Popen(command("bench", *GRID, "--resume", "--results", str(results), "--reports",
                                      str(tmp_path / f"reports-{i}"), "--no-progress"),
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err[-3000:]
    ran = [int(re.search(r"ran (\d+) run\(s\)", out).group(1)) for out, _ in outs]
    assert sum(ran) == 4, [out for out, _ in outs]
    assert cli.main(["report", "--strict", "--results", str(results), "--reports", str(tmp_path / "reports")]) == 0
    assert tables(tmp_path / "reports") == reference
    assert leftovers(results) == []


def test_a_claim_of_a_live_process_is_respected_and_a_dead_ones_taken_over(tmp_path):
    run_dir = tmp_path / "run"
    mine, holder = try_claim(run_dir)
    assert mine is not None and holder is None
    # this process holds it, and says so in the file
    data = json.loads((run_dir / CLAIM_FILE).read_text())
    assert data["pid"] == os.getpid() and data["host"] == socket.gethostname()
    assert live_holder(run_dir) is not None
    mine.release()
    assert not (run_dir / CLAIM_FILE).exists()

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (run_dir / CLAIM_FILE).write_text(json.dumps({"host": socket.gethostname(), "pid": dead.pid, "started": time.time(),
                                                  "pid_started": None, "heartbeat_s": 30}))
    assert read_holder(run_dir) is not None and live_holder(run_dir) is None
    taken, _ = try_claim(run_dir)
    assert taken is not None and read_holder(run_dir).pid == os.getpid()
    taken.release()

    # another host's claim is live while its heartbeat is fresh, dead once it is older than 4 intervals
    (run_dir / CLAIM_FILE).write_text(json.dumps({"host": "elsewhere", "pid": 1, "started": time.time(),
                                                  "pid_started": None, "heartbeat_s": 30}))
    claim, holder = try_claim(run_dir)
    assert claim is None and holder.host == "elsewhere"
    old = time.time() - 4 * 30 - 1
    os.utime(run_dir / CLAIM_FILE, (old, old))
    claim, holder = try_claim(run_dir)
    assert claim is not None and holder is None
    claim.release()
    assert sorted(p.name for p in run_dir.iterdir()) == []


def test_a_claimed_run_is_skipped_and_shown_in_flight(tmp_path, capsys):
    """A run another live process holds is left to it, said at the end, and shown in flight by progress."""
    from videodrive.bench.harness import plan
    from videodrive.bench.profiles import load_profile
    from videodrive.bench.progress import progress, summary

    results = tmp_path / "results"
    args = ["--profile", "smoke", "--envs", "synthetic:straight-day", "--agents", "random", "--seeds", "2",
            "--episodes", "1"]
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    try:
        key = RunKey("synthetic:straight-day", "random", "-", 1)
        run = ResultStore(results).run(key)
        run.begin()
        run.write_config({"profile": {"name": "smoke"}})  # what the holder writes first
        run_dir = run.path
        (run_dir / CLAIM_FILE).write_text(json.dumps({
            "host": socket.gethostname(), "pid": holder.pid, "started": time.time(),
            "pid_started": psutil.Process(holder.pid).create_time(), "heartbeat_s": 30}))
        assert cli.main(["bench", *args, "--resume", "--results", str(results), "--reports", str(tmp_path / "r"),
                         "--no-progress"]) == 0
        out = capsys.readouterr().out
        assert "ran 1 run(s)" in out and "skipped 1 run(s) that another live `videodrive bench`" in out
        assert str(key) in out and "in flight" in out
        profile = load_profile("smoke").with_overrides(envs=["synthetic:straight-day"], agents=["random"], seeds=2,
                                                       episodes=1)
        specs, _ = plan(profile)
        text = summary(progress(specs, ResultStore(results), None, profile.window), 1)
        assert f"1 run(s) in flight, claimed by a live `videodrive bench`: {key} (pid {holder.pid}" in text
    finally:
        holder.kill()
        holder.wait()
    assert cli.main(["bench", *args, "--resume", "--results", str(results), "--reports", str(tmp_path / "r"),
                     "--no-progress"]) == 0
    assert "ran 1 run(s)" in capsys.readouterr().out and leftovers(results) == []


# ------------------------------------------------------------- a full disk
def test_a_full_disk_is_one_line_and_resume_completes_the_grid(tmp_path, reference, monkeypatch, capsys):
    results, reports = tmp_path / "results", tmp_path / "reports"
    original = store_module.write_atomically
    full = {"on": False}

    def write_atomically(path, write):
        """The disk fills up while the second pg-ma run writes its test episode, and stays full."""
        path = Path(path)
        if path.name == "test.json" and "pg-ma" in str(path) and path.parent.name == "seed-1":
            full["on"] = True
        if not full["on"]:
            return original(path, write)

        def short(tmp: Path) -> None:
            tmp.write_text('{"reward": ')  # half a file, then no more room
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        return original(path, short)

    monkeypatch.setattr(store_module, "write_atomically", write_atomically)
    code = cli.main(["bench", *GRID, "--results", str(results), "--reports", str(reports), "--no-progress"])
    err = capsys.readouterr().err
    assert code != 0
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "No space left on device".lower() in lines[0] and "MiB free" in lines[0] and "--resume" in lines[0]
    assert str(results) in lines[0]
    store = ResultStore(results)
    killed = store.run(RunKey("synthetic:straight-day", "pg-ma", "fast", 1))
    assert not killed.finished and not (killed.path / "test.json").exists()  # nothing sealed with a short file
    assert leftovers(results) == []
    monkeypatch.setattr(store_module, "write_atomically", original)  # space freed
    assert cli.main(["bench", *GRID, "--resume", "--results", str(results), "--reports", str(reports),
                     "--no-progress"]) == 0
    assert cli.main(["report", "--strict", "--results", str(results), "--reports", str(reports)]) == 0
    assert tables(reports) == reference


def test_an_unwritable_report_folder_is_one_line(tmp_path, monkeypatch, capsys):
    reports = tmp_path / "reports"
    write_text = Path.write_text

    def refuse(self, *args, **kwargs):
        if reports in self.parents:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return write_text(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", refuse)
    code = cli.main(["bench", "--profile", "smoke", "--envs", "synthetic:straight-day", "--agents", "random",
                     "--seeds", "1", "--episodes", "1", "--results", str(tmp_path / "results"), "--reports",
                     str(reports), "--no-progress"])
    err = capsys.readouterr().err
    assert code != 0 and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert "permission denied" in err and str(reports) in err and "--resume" in err
