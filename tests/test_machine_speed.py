"""The machine-speed reference and the store's slice log: what `videodrive bench` records of each slice it runs,
and how the report states it (bench.md, the README's block, the report page)."""

from __future__ import annotations

import json
import subprocess
import sys
from datetime import datetime
from pathlib import Path

import pytest

from videodrive.bench import cli
from videodrive.bench.harness import plan, run_grid
from videodrive.bench.html_report import run_facts
from videodrive.bench.machine_speed import (DEFAULT_SPEED_CHECK_S, REFERENCE_ENV, SPEED_CHECK_ENV, SpeedReading,
                                            measure_machine_speed, speed_check_seconds)
from videodrive.bench.profiles import load_profile
from videodrive.bench.readme import results_block
from videodrive.bench.slices import SLICE_LOG, begin_slice, machine_speed_summary, read_slices, slice_lines
from videodrive.bench.store import ResultStore
from videodrive.bench.reports import write_reports
from videodrive.bench.tables import load_grid
from videodrive.envs.errors import ConfigError


def test_a_reading_steps_the_reference_env_for_the_time_given():
    reading = measure_machine_speed(0.3)
    assert reading.env == REFERENCE_ENV == "highway-fast-v0"
    assert reading.steps >= 1 and reading.seconds >= 0.3
    assert reading.steps_per_s == pytest.approx(reading.steps / reading.seconds)
    assert datetime.fromisoformat(reading.at).utcoffset().total_seconds() == 0  # UTC
    assert SpeedReading.from_dict(json.loads(json.dumps(reading.to_dict()))) == reading
    assert f"{reading.steps_per_s:.1f} steps/s" in str(reading)


def test_the_seconds_of_a_reading_come_from_the_option_then_the_environment(monkeypatch):
    monkeypatch.delenv(SPEED_CHECK_ENV, raising=False)
    assert speed_check_seconds() == DEFAULT_SPEED_CHECK_S == 10.0
    monkeypatch.setenv(SPEED_CHECK_ENV, "2.5")
    assert speed_check_seconds() == 2.5
    assert speed_check_seconds(0) == 0.0  # the option wins
    monkeypatch.setenv(SPEED_CHECK_ENV, "fast")
    with pytest.raises(ConfigError, match=r"\$VIDEODRIVE_SPEED_CHECK='fast' is not a number"):
        speed_check_seconds()
    with pytest.raises(ConfigError, match=r"--speed-check -1.*or 0 for none"):
        speed_check_seconds(-1)


def grid_specs(episodes: int = 1):
    profile = load_profile("smoke").with_overrides(envs=["synthetic:straight-day"], agents=["random"], seeds=1,
                                                   episodes=episodes)
    return plan(profile)[0]


def test_each_bench_logs_its_slice_with_the_machine_speed_at_its_start_and_end(tmp_path, session_cache):
    store = ResultStore(tmp_path / "results")
    specs = grid_specs()
    run_grid(specs, store, progress=False, speed_check_s=0.2)
    run_grid(specs, store, resume=True, progress=False)  # nothing left to run, and no readings asked for
    first, second = read_slices(store.root)
    assert first["profile"] == "smoke" and first["executor"] == "local" and first["workers"] == 1
    assert (first["runs"], first["todo"], first["ran"], first["failed"]) == (1, 1, 1, 0)
    assert first["started"] == first["speed_start"]["at"] <= first["speed_end"]["at"] <= first["ended"]
    for which in ("speed_start", "speed_end"):
        assert first[which]["env"] == REFERENCE_ENV and first[which]["steps"] >= 1
        assert first[which]["seconds"] >= 0.2
    assert (second["todo"], second["ran"], second["speed_start"], second["speed_end"]) == (0, 0, None, None)
    assert "revision" in first  # the code's git revision (None outside a checkout)

    write_reports(store, tmp_path / "reports")
    bench_md = (tmp_path / "reports" / "bench.md").read_text()
    start = first["speed_start"]["steps"] / first["speed_start"]["seconds"]
    assert f"| {first['started']} | {first['ended']} |" in bench_md
    assert f"| 1 (0) of 1 | {start:.1f} |" in bench_md
    grid = load_grid(store)
    summary = machine_speed_summary(grid.slices)
    assert summary == (f"2 slice(s) logged, {first['started'][:10]}, the machine at their start: highway-fast-v0 "
                       f"with random actions at {start:.1f} steps/s")
    # the README's block states the speed at the slices' start, without the day (the store's README and bench.md
    # give the days)
    facts = results_block(grid, "reports").split("\n")[0]
    assert f"the machine at its slices' start: highway-fast-v0, random actions, {start:.1f} steps/s" in facts
    assert first["started"][:10] not in facts
    assert ("machine speed", summary) in run_facts(grid, store)


def test_a_slice_cut_off_keeps_no_end_and_the_report_says_so(tmp_path):
    begin_slice(tmp_path, profile="default", executor="local", workers=2, runs=10, todo=4, revision="abc",
                reading=None)
    (record,) = read_slices(tmp_path)
    assert record["ended"] is None and record["ran"] is None
    (row,) = [line for line in slice_lines([record]) if line.startswith("| 20")]
    assert "| — | abc | local × 2 | cut off of 4 | — | — |" in row
    assert machine_speed_summary([record]) is None  # no reading, no claim about the machine


def test_a_store_without_a_slice_log_reports_as_before(tmp_path, session_cache):
    store = ResultStore(tmp_path / "results")
    run_grid(grid_specs(), store, progress=False)
    (store.root / SLICE_LOG).unlink()  # a store made before the log existed
    grid = load_grid(store)
    assert grid.slices == [] and slice_lines(grid.slices) == []
    assert "machine" not in results_block(grid, "reports").split("\n")[0]
    assert all(what != "machine speed" for what, _ in run_facts(grid, store))


def test_a_negative_speed_check_is_refused_before_anything_runs(tmp_path, capsys):
    results = tmp_path / "results"
    code = cli.main(["bench", "--profile", "smoke", "--speed-check", "-2", "--results", str(results), "--no-progress"])
    assert code == 2
    assert "--speed-check -2.0: give the seconds to measure the machine's speed for, or 0 for none" in capsys.readouterr().err
    assert not Path(results).exists()


def test_machine_speed_prints_one_reading(capsys):
    assert cli.main(["machine-speed", "--seconds", "0.2"]) == 0
    assert "highway-fast-v0 with random actions:" in capsys.readouterr().out
    assert cli.main(["machine-speed", "--seconds", "0"]) == 2
    assert "--seconds 0.0: give the time to measure for" in capsys.readouterr().err


def test_a_slice_stopped_by_ctrl_c_is_ended_with_the_runs_it_finished(tmp_path, monkeypatch, session_cache):
    from videodrive.bench import harness

    specs = plan(load_profile("smoke").with_overrides(envs=["synthetic:straight-day"], agents=["random"], seeds=3,
                                                      episodes=1))[0]

    class StoppedAfterOne:
        def started(self) -> int:
            return 1

        def run(self, todo, root, resume):
            yield todo[0], "finished"
            raise KeyboardInterrupt

    monkeypatch.setattr(harness, "make_executor", lambda executor, workers: StoppedAfterOne())
    with pytest.raises(KeyboardInterrupt):
        run_grid(specs, ResultStore(tmp_path / "results"), progress=False, speed_check_s=0.1)
    (record,) = read_slices(tmp_path / "results")
    assert (record["todo"], record["ran"], record["failed"], record["interrupted"]) == (3, 1, 0, True)
    assert record["ended"] is not None and record["speed_start"] is not None and record["speed_end"] is None
    assert "| 1 (0), interrupted of 3 |" in "\n".join(slice_lines([record]))



#: One process logging 40 slices into the store given as its argument.
LOG_40_SLICES = ("import sys\nfrom videodrive.bench.slices import begin_slice\nfor _ in range(40):\n"
                 "    begin_slice(sys.argv[1], profile='p', executor='local', workers=1, runs=1, todo=1, revision=None,"
                 " reading=None)\n")


def test_two_processes_logging_slices_at_once_lose_no_record(tmp_path):
    procs = [subprocess.Popen([sys.executable, "-c", LOG_40_SLICES, str(tmp_path)]) for _ in range(2)]
    assert [p.wait(timeout=120) for p in procs] == [0, 0]
    assert len(read_slices(tmp_path)) == 80
