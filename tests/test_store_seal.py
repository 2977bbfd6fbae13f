"""A finished run seals its files (sizes and SHA-256 in status.json), and the report refuses or marks a run whose
files no longer match: truncated, edited or missing."""

from __future__ import annotations

import csv
import hashlib
import json
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers.sealed_store import make_store, rewards

from videodrive.bench import cli, stats
from videodrive.bench.store import ResultStore, Run, RunKey
from videodrive.bench.tables import load_grid, table1

DAMAGED = RunKey("TorcsOval-v0", "pg-ma", "fast", 1)


def cut_train_csv(run: Run) -> None:
    """Keep the header and the first 3 episodes (the issue's case: a finished train.csv cut to 3 rows)."""
    lines = run.train_csv.read_text().splitlines(keepends=True)
    run.train_csv.write_text("".join(lines[:4]))


def edit_train_csv(run: Run) -> None:
    """Change one digit of the last reward: the same size, another content."""
    text = run.train_csv.read_text()
    i = max(i for i, ch in enumerate(text) if ch.isdigit() and ch != "9")
    run.train_csv.write_text(text[:i] + str(int(text[i]) + 1) + text[i + 1:])


def edit_test_json(run: Run) -> None:
    test = json.loads((run.path / "test.json").read_text())
    test["reward"] += 100.0
    (run.path / "test.json").write_text(json.dumps(test))


def cut_config_json(run: Run) -> None:
    text = (run.path / "config.json").read_text()
    (run.path / "config.json").write_text(text[: len(text) // 2])


DAMAGES: dict[str, tuple[str, Callable[[Run], None]]] = {
    "train.csv cut to 3 rows": ("train.csv", cut_train_csv),
    "train.csv edited": ("train.csv", edit_train_csv),
    "train.csv missing": ("train.csv", lambda run: run.train_csv.unlink()),
    "test.json edited": ("test.json", edit_test_json),
    "test.json missing": ("test.json", lambda run: (run.path / "test.json").unlink()),
    "config.json truncated": ("config.json", cut_config_json),
    "config.json missing": ("config.json", lambda run: (run.path / "config.json").unlink()),
}


def table1_row(store: ResultStore, out: Path, env: str, agent: str) -> dict[str, str]:
    table1(load_grid(store), out)
    with open(out / "table1.csv", newline="") as fh:
        return next(r for r in csv.DictReader(fh) if r["env"] == env and r["agent"] == agent)


def test_a_finished_bench_run_is_sealed(tmp_path):
    results = tmp_path / "results"
    assert cli.main(["bench", "--profile", "smoke", "--envs", "synthetic:straight-day", "--agents", "random",
                     "--seeds", "1", "--episodes", "2", "--results", str(results), "--reports", str(tmp_path / "r"),
                     "--no-progress"]) == 0
    (run,) = ResultStore(results).runs()
    status = run.status()
    assert status["status"] == "finished" and status["key"] == {"env": "synthetic:straight-day", "agent": "random",
                                                                "preset": "-", "seed": 0}
    assert set(status["files"]) == {"config.json", "train.csv", "test.json"}
    for name, seal in status["files"].items():
        data = (run.path / name).read_bytes()
        assert seal == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    assert run.seal_problems() == {}


@pytest.mark.parametrize("damage", DAMAGES)
def test_a_damaged_run_is_named_and_counted_in_no_cell(tmp_path, damage):
    store = make_store(tmp_path / "results")
    assert store.damaged() == [] and [r.key.seed for r in load_grid(store).finished(DAMAGED.env, DAMAGED.agent)] == [0, 1, 2]
    name, spoil = DAMAGES[damage]
    spoil(store.run(DAMAGED))

    problems = store.run(DAMAGED).seal_problems()
    assert list(problems) == [name] and name in problems[name]
    assert [(run.key, found) for run, found in store.damaged()] == [(DAMAGED, problems)]
    grid = load_grid(store)
    (data,) = [r for r in grid.runs if r.key == DAMAGED]  # still listed, even without its config.json
    assert data.status == "failed" and data.corrupt == problems and problems[name] in data.error
    assert data.rewards == [] and data.test is None
    assert [r.key.seed for r in grid.finished(DAMAGED.env, DAMAGED.agent)] == [0, 2]
    assert all(len(r.rewards) == 8 for r in grid.runs if r.key != DAMAGED)  # the other runs are read as written


def test_report_warns_of_a_cut_train_csv_and_strict_refuses_it(tmp_path, capsys):
    store = make_store(tmp_path / "results")
    before = table1_row(store, tmp_path / "before", "TorcsOval", "PG-MA")
    cut_train_csv(store.run(DAMAGED))
    reports = tmp_path / "reports"
    args = ["report", "--results", str(store.root), "--reports", str(reports)]
    assert cli.main([*args, "--strict"]) == 2
    err = capsys.readouterr().err
    assert "no longer match their seal" in err and str(DAMAGED) in err and not reports.exists()

    assert cli.main(args) == 0
    err = capsys.readouterr().err
    assert f"warning: {DAMAGED}: train.csv has" in err and "truncated" in err
    with open(reports / "table1.csv", newline="") as fh:
        after = next(r for r in csv.DictReader(fh) if r["env"] == "TorcsOval" and r["agent"] == "PG-MA")
    expected = stats.summarise_cell([rewards(DAMAGED.env, DAMAGED.agent, s) for s in (0, 2)], 5)
    assert (before["seeds"], after["seeds"]) == ("3", "2") and float(after["mean"]) == pytest.approx(expected.mean)
    table = (reports / "table1.md").read_text()
    assert "1 failed" in table and f"{DAMAGED} — corrupt since it finished (train.csv has" in table
    summary = (reports / "bench.md").read_text()
    assert "no longer match their seal" in summary and f"- {DAMAGED}: train.csv has" in summary
    assert "carry no seal" not in summary


def test_a_run_finished_before_sealing_is_read_unchecked_as_before(tmp_path):
    store = make_store(tmp_path / "results")
    run = store.run(DAMAGED)
    run.set_status("finished")  # what a store of an older videodrive holds: no seal
    assert run.seal_problems() is None and "files" not in run.status()
    cut_train_csv(run)
    assert store.damaged() == []
    grid = load_grid(store)
    (data,) = [r for r in grid.runs if r.key == DAMAGED]
    assert data.status == "finished" and not data.sealed and len(data.rewards) == 3
    assert [len(r.rewards) for r in grid.finished(DAMAGED.env, DAMAGED.agent)] == [8, 3, 8]


def test_a_rerun_drops_the_seal_and_finishing_seals_the_new_files(tmp_path):
    store = make_store(tmp_path / "results")
    run = store.run(DAMAGED)
    run.set_status("running", pid=1)
    assert {"files", "key"}.isdisjoint(run.status()) and run.seal_problems() is None
    cut_train_csv(run)
    run.finish(seconds=2.0)
    assert run.seal_problems() == {} and run.status()["files"]["train.csv"]["bytes"] == run.train_csv.stat().st_size

