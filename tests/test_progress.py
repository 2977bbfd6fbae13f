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
agents = ["pg-ma", "pg-sa"]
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
    """pg-ma: seed 0 finished (200 steps in 30 s), seed 1 three episodes in; pg-sa: nothing yet. The reference
    holds every run at 5 episodes of 20 steps, in 10 s."""
    (tmp_path / "grid.toml").write_text(PROFILE)
    profile = load_profile(tmp_path / "grid.toml")
    specs, _ = plan(profile)
    store, reference = ResultStore(tmp_path / "store"), ResultStore(tmp_path / "reference")
    for s in (store, reference):
        s.create()
    for spec in specs:
        add_log(reference, spec.key, [20, 20, 20, 20, 20], [1.0] * 5, seconds=10.0)
    pg_ma = [s for s in specs if s.key.agent == "pg-ma"]
    add_log(store, pg_ma[0].key, [20] * 10, [0.0] * 6 + [1.0, 2.0, 3.0, 4.0], seconds=30.0)
    add_log(store, pg_ma[1].key, [20, 20, 20], [0.0] * 3, seconds=None)
    return tmp_path, specs, store, reference, profile


def by_key(runs):
    return {(r.spec.key.agent, r.spec.key.seed): r for r in runs}


def test_remaining_comes_from_the_finished_seeds_else_the_reference(grid):
    _, specs, store, reference, profile = grid
    runs = by_key(progress(specs, store, reference, profile.window))
    done, under_way = runs[("pg-ma", 0)], runs[("pg-ma", 1)]
    assert done.finished and done.seconds == 30.0 and done.last_mean == 2.5 and done.remaining == 0.0
    # from its finished seed: 200 steps in 30 s, less the 60 played = 140 steps at 20/3 steps/s
    assert under_way.episodes == 3 and under_way.steps == 60 and under_way.estimated_from == "seeds"
    assert under_way.remaining == pytest.approx(21.0)
    # pg-sa has no finished seed: the reference's 100 steps + 5 more episodes of 20, at 10 steps/s
    for seed in (0, 1):
        assert runs[("pg-sa", seed)].estimated_from == "reference" and runs[("pg-sa", seed)].remaining == pytest.approx(20.0)
    assert remaining_seconds(store.run(specs[1].key), 10, 0, 4) is None  # an unfinished reference estimates nothing
    text = summary(list(runs.values()), workers=2)
    assert "1 of 4 runs finished, 30 run-seconds" in text and "about 61 run-seconds left" in text
    assert "1 run(s) from this store's finished seeds of the same env and agent, 2 from the reference store's" in text
    assert "pg-ma: 2.5 to 2.5 (1 seeds)" in text and "interim last-window means" in text


def test_the_command_prints_it_and_refuses_a_missing_store(grid, capsys):
    root, *_ = grid
    args = ["progress", "--profile", str(root / "grid.toml"), "--results", str(root / "store")]
    assert cli.main([*args, "--reference", str(root / "reference")]) == 0
    out = capsys.readouterr().out
    assert "1 of 4 runs finished" in out and "estimated left: about 61 run-seconds" in out
    assert cli.main(args) == 0  # no reference: only pg-ma seed 1, from its finished seed
    out = capsys.readouterr().out
    assert "estimated left: about 21 run-seconds" in out and "and 2 run(s) not estimated" in out
    assert "(+ 2 run(s) with nothing to estimate from)" in out
    assert cli.main(["progress", "--profile", str(root / "grid.toml"), "--results", str(root / "nowhere")]) == 2
    assert "no result store at" in capsys.readouterr().err


def test_nothing_to_estimate_from_says_so(tmp_path, capsys):
    (tmp_path / "grid.toml").write_text(PROFILE)
    ResultStore(tmp_path / "store").create()
    assert cli.main(["progress", "--profile", str(tmp_path / "grid.toml"), "--results", str(tmp_path / "store")]) == 0
    out = capsys.readouterr().out
    assert "0 of 4 runs finished" in out and "4 unfinished run(s), not estimated" in out and "estimated left" not in out


def test_a_grid_run_with_another_preset_is_read_with_it(tmp_path, capsys):
    """`bench --preset lean` over a profile of another preset: progress finds its runs with the same --preset."""
    (tmp_path / "grid.toml").write_text(PROFILE)
    lean = load_profile(tmp_path / "grid.toml").with_overrides(preset="lean")
    store = ResultStore(tmp_path / "store")
    store.create()
    for spec in plan(lean)[0]:
        add_log(store, spec.key, [20] * 10, [1.0] * 10, seconds=5.0)
    args = ["progress", "--profile", str(tmp_path / "grid.toml"), "--results", str(tmp_path / "store")]
    assert cli.main(args) == 0
    assert "0 of 4 runs finished" in capsys.readouterr().out  # the profile's preset (fast): none of these runs
    assert cli.main([*args, "--preset", "lean"]) == 0
    out = capsys.readouterr().out
    assert "4 of 4 runs finished, 20 run-seconds" in out
    # a complete grid is not called interim: its tables are `videodrive report`'s to draw
    assert "interim" not in out and "the grid is complete: `videodrive report` draws its tables" in out
