"""`videodrive progress`: finished runs, their run-seconds, the estimate of what is left, the interim means."""

from __future__ import annotations

import csv

import pytest

from videodrive.bench import cli
from videodrive.bench.harness import plan
from videodrive.bench.profiles import load_profile
from videodrive.bench.progress import progress, remaining_seconds, summary
from videodrive.bench.store import ResultStore

PROFILE = """envs = ["synthetic:straight-day"]
agents = ["pg-ma"]
seeds = 2
episodes = 10
window = 4
"""


def add_log(store: ResultStore, key, lengths, rewards, seconds: float | None) -> None:
    """A run's training log (final with ``seconds``, as a finished run; partial without, as one under way)."""
    run = store.run(key)
    run.begin()
    run.write_config({"profile": {"name": "grid"}})
    path = run.train_csv if seconds is not None else run.partial_csv
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["episode", "reward", "length", "termination", "wall_time", "steps", "frames"])
        writer.writerows([[k + 1, r, n, "end_of_episode", 0.1 * (k + 1), 0, n] for k, (n, r) in enumerate(zip(lengths, rewards))])
    if seconds is not None:
        run.finish(seconds=seconds)


@pytest.fixture
def grid(tmp_path):
    (tmp_path / "grid.toml").write_text(PROFILE)
    profile = load_profile(tmp_path / "grid.toml")
    specs, _ = plan(profile)
    store, reference = ResultStore(tmp_path / "store"), ResultStore(tmp_path / "reference")
    for s in (store, reference):
        s.create()
    for spec in specs:  # the reference: 5 episodes, the last 4 of 20 steps, 100 steps in 10 s
        add_log(reference, spec.key, [20, 20, 20, 20, 20], [1.0] * 5, seconds=10.0)
    add_log(store, specs[0].key, [20] * 10, [0.0] * 6 + [1.0, 2.0, 3.0, 4.0], seconds=30.0)  # seed 0 finished
    add_log(store, specs[1].key, [20, 20, 20], [0.0] * 3, seconds=None)  # seed 1: 3 episodes played
    return tmp_path, specs, store, reference, profile


def test_remaining_is_the_reference_rate_times_the_steps_to_come(grid):
    _, specs, store, reference, profile = grid
    runs = progress(specs, store, reference, profile.window)
    done, todo = runs
    assert done.finished and done.seconds == 30.0 and done.last_mean == 2.5 and done.remaining == 0.0
    # 10 episodes: the reference's 100 steps + 5 more of 20, less the 60 played = 140 steps at 10 steps/s
    assert not todo.finished and todo.episodes == 3 and todo.steps == 60 and todo.remaining == pytest.approx(14.0)
    assert remaining_seconds(store.run(specs[1].key), 10, 0, 4) is None  # an unfinished reference estimates nothing
    text = summary(runs, workers=2)
    assert "1 of 2 runs finished, 30 run-seconds" in text and "about 14 run-seconds left" in text
    assert "pg-ma: 2.5 to 2.5 (1 seeds)" in text


def test_the_command_prints_it_and_refuses_a_missing_store(grid, capsys):
    root, *_ = grid
    args = ["progress", "--profile", str(root / "grid.toml"), "--results", str(root / "store")]
    assert cli.main([*args, "--reference", str(root / "reference")]) == 0
    out = capsys.readouterr().out
    assert "1 of 2 runs finished" in out and "estimated left: about 14 run-seconds" in out
    assert cli.main(args) == 0  # no reference, no estimate
    out = capsys.readouterr().out
    assert "estimated left" not in out and "1 under way; not estimated" in out
    assert cli.main(["progress", "--profile", str(root / "grid.toml"), "--results", str(root / "nowhere")]) == 2
    assert "no result store at" in capsys.readouterr().err
