"""`videodrive bench` and `videodrive report`: profiles, the per-run store, resume after SIGKILL, executors, reports."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from videodrive.bench import cli
from videodrive.bench.harness import changed_options, plan
from videodrive.bench.runner import RunSpec
from videodrive.bench.profiles import PROFILE_KEYS, builtin_profiles, load_profile
from videodrive.bench.store import NO_PRESET, STORE_VERSION, ResultStore, RunKey
from videodrive.envs.errors import ConfigError
from videodrive.envs.scratch import owner_pid, process_running

def small(*agents: str, seeds: int = 2, episodes: int = 12) -> list[str]:
    """A small grid of the smoke profile on one clip (pg-ma checkpoints after every 5 episodes)."""
    return ["--profile", "smoke", "--envs", "synthetic:straight-day", "--agents", *(agents or ("pg-ma", "random")),
            "--seeds", str(seeds), "--episodes", str(episodes)]


SMALL = small()
TABLES = ("table1.md", "table1.csv", "table1.tex", "table2.md", "table2.csv", "table2.tex", "claims.md")


def bench(tmp_path: Path, name: str, *args: str, failed: int = 0) -> tuple[Path, Path]:
    """``videodrive bench`` into a store and reports of this name; it exits with the count of ``failed`` runs."""
    results, reports = tmp_path / f"results-{name}", tmp_path / f"reports-{name}"
    code = cli.main(["bench", *args, "--results", str(results), "--reports", str(reports), "--no-progress"])
    assert code == failed
    return results, reports


def tables(reports: Path) -> dict[str, str]:
    return {name: (reports / name).read_text() for name in TABLES}


def cli_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "videodrive.bench.cli", *args]


# ------------------------------------------------------------------ profiles
def test_builtin_profiles_load_and_say_what_they_cover():
    assert {"smoke", "default", "paper"} <= set(builtin_profiles())
    for name in builtin_profiles():
        profile = load_profile(name)
        assert profile.description and profile.envs and profile.agents


def test_bad_profiles_are_one_clear_error(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown profile 'nope'; choose one of \[.*'smoke'"):
        load_profile("nope")
    bad = tmp_path / "bad.toml"
    bad.write_text('envs = ["synthetic:straight-day"]\nagents = ["random"]\nepisodez = 3\n')
    with pytest.raises(ConfigError, match=r"unknown key\(s\) \['episodez'\]; valid keys are .*'episodes'"):
        load_profile(bad)
    bad.write_text('envs = ["synthetic:straight-day"]\nagents = ["random"]\nseeds = 0\n')
    with pytest.raises(ConfigError, match="seeds=0 is invalid"):
        load_profile(bad)
    assert set(PROFILE_KEYS) >= {"envs", "agents", "preset", "episodes", "seeds"}


@pytest.mark.parametrize("flag, value, message", [
    ("--agents", "foo", "unknown agent 'foo'"),
    ("--envs", "Nope-v0", "Nope-v0"),
    ("--preset", "huge", "unknown preset 'huge'"),
    ("--profile", "huge", "unknown profile 'huge'"),
])
def test_unknown_names_fail_before_anything_runs(tmp_path, capsys, flag, value, message):
    results = tmp_path / "results"
    code = cli.main(["bench", "--profile", "smoke", flag, value, "--results", str(results), "--reports", str(tmp_path)])
    assert code == 2
    assert message in capsys.readouterr().err
    assert not results.exists()


def test_plan_uses_the_fallback_clips_without_a_data_folder():
    specs, notes = plan(load_profile("default"), data=None)
    envs = {s.key.env for s in specs}
    assert {"synthetic:straight-day", "TorcsOval-v0"} <= envs and "desert" not in envs
    assert any("not found" in n for n in notes)


# ----------------------------------------------------------- the smoke profile
def test_smoke_profile_fills_every_cell(tmp_path):
    results, reports = bench(tmp_path, "smoke", "--profile", "smoke", "--workers", "2")
    profile = load_profile("smoke")
    with open(reports / "table1.csv", newline="") as fh:
        table1 = list(csv.DictReader(fh))
    assert len(table1) == len(profile.envs) * len(profile.agents)
    assert all(int(r["seeds"]) == profile.seeds and r["mean"] not in ("", None) for r in table1), table1
    with open(reports / "table2.csv", newline="") as fh:
        table2 = list(csv.DictReader(fh))
    assert len(table2) == len(profile.envs) * len(profile.agents) and all(int(r["seeds"]) == profile.seeds for r in table2)
    assert "—" not in (reports / "table1.md").read_text().split("| env |", 1)[1]
    assert (reports / "figure5.png").stat().st_size > 10_000
    for run in ResultStore(results).runs():
        assert run.finished and run.train_csv.is_file() and not run.partial_csv.exists()
        config = run.config()
        assert config["versions"]["torch"] and config["profile"]["name"] == "smoke" and "git" in config
    # the report regenerates the same tables from the store alone
    again = tmp_path / "again"
    assert cli.main(["report", "--results", str(results), "--reports", str(again)]) == 0
    assert tables(again) == tables(reports)


def test_a_rerun_without_resume_is_refused(tmp_path, capsys):
    results, _ = bench(tmp_path, "once", *small("random", seeds=1, episodes=2))
    code = cli.main(["bench", *small("random", seeds=1, episodes=2), "--results", str(results),
                     "--reports", str(tmp_path / "r"), "--no-progress"])
    assert code == 2 and "--resume" in capsys.readouterr().err


def test_resuming_a_store_made_with_other_options_is_refused(tmp_path, capsys):
    """A profile changed since its store was made: --resume would keep the old finished runs beside new ones, so it
    is refused with one line naming the option, what the store holds and what is asked, and the fix."""
    smoke = (Path(cli.__file__).parent / "profiles" / "smoke.toml").read_text()
    changed = tmp_path / "steered.toml"
    changed.write_text(smoke.replace("env_config = { w = 64, max_chunks = 4 }",
                                     'env_config = { w = 64, max_chunks = 4, steering = "lane" }'))
    args = ["--envs", "synthetic:straight-day", "--agents", "random", "--seeds", "1", "--episodes", "2"]
    results, _ = bench(tmp_path, "once", "--profile", "smoke", *args)
    capsys.readouterr()
    for profile, extra, field in ((str(changed), [], "env_config.steering = 'image', asked 'lane'"),
                                  ("smoke", ["--episodes", "3"], "episodes = 2, asked 3")):
        code = cli.main(["bench", "--profile", profile, *args, *extra, "--resume", "--results", str(results),
                         "--reports", str(tmp_path / "r"), "--no-progress"])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1, err
        assert "1 finished run(s) made with other options" in err[0] and field in err[0] and "new --results" in err[0]
    # the same options resume (nothing left to run)
    assert cli.main(["bench", "--profile", "smoke", *args, "--resume", "--results", str(results),
                     "--reports", str(tmp_path / "r"), "--no-progress"]) == 0


def test_a_record_without_a_field_added_later_reads_as_the_code_read_it():
    """changed_options: a config.json made before a key existed holds what the code then did (compare.ADDED_LATER),
    so asking for that value is no change and asking for another is; the model's path is not compared."""
    spec = RunSpec(RunKey("desert", "pg-ma", "lean", 0), "desert.mp4",
                   {"reward": "frames", "steering": "image", "perception": {"objects": {"model": "/here/m.onnx"}}},
                   episodes=300, agent_options={"actor_head_scale": 1.0, "device": "cuda"})
    old = {"episodes": 300, "env_config": {"reward": "frames", "perception": {"objects": {"model": "/there/m.onnx"}}},
           "agent_config": {"lr": 1e-3, "device": "cpu"}}
    assert changed_options(spec, old) == {}
    steered = RunSpec(spec.key, spec.env_spec, {**spec.env_config, "steering": "lane"}, episodes=300,
                      agent_options={"actor_head_scale": 0.01})
    assert changed_options(steered, old) == {"env_config.steering": ("image", "lane"),
                                             "agent_config.actor_head_scale": (1.0, 0.01)}


# ------------------------------------------------------------ kill and resume
def test_sigkill_then_resume_gives_the_tables_of_an_uninterrupted_run(tmp_path):
    _, reference = bench(tmp_path, "ref", *SMALL)
    results, reports = tmp_path / "results", tmp_path / "reports"
    args = [*SMALL, "--results", str(results), "--reports", str(reports), "--no-progress"]
    proc = subprocess.Popen(cli_command("bench", *args), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    learner_log = results / "synthetic_straight-day" / "pg-ma" / "fast" / "seed-1" / "train.partial.csv"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if learner_log.is_file() and len(learner_log.read_text().splitlines()) >= 8:  # past its first checkpoint
            break
        time.sleep(0.02)
    else:
        pytest.fail(f"the grid ended before it could be killed mid-run: {proc.stderr.read()}")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    store = ResultStore(results)
    finished_before = {str(r.key): r.status()["started"] for r in store.runs() if r.finished}
    assert finished_before and not all(r.finished for r in store.runs())
    done = subprocess.run(cli_command("bench", *args, "--resume"), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    after = {str(r.key): r.status()["started"] for r in store.runs()}
    assert all(after[k] == v for k, v in finished_before.items())  # no finished run was recomputed
    assert tables(reports) == tables(reference)
    leftovers = [p for p in results.rglob("*") if owner_pid(p) is not None]
    assert leftovers == []


@pytest.mark.parametrize("wall_times, earlier", [([0.5, 1.0, 1.5], 0.0), ([0.5, 1.0, 1.5, 0.4, 0.9], 1.5),
                                                 ([1.0, 2.0, 0.3, 0.7, 0.2, 0.6], 2.7), ([], 0.0)])
def test_earlier_attempts_seconds_are_where_the_wall_time_drops(wall_times, earlier):
    from videodrive.agents.training_log import earlier_attempts_seconds

    assert earlier_attempts_seconds(wall_times) == pytest.approx(earlier)


def test_a_resumed_run_counts_the_time_of_its_earlier_attempts(tmp_path):
    """status.json's seconds are the last attempt's; the run's (and the report's) wall time adds the training
    time of the attempts before it, read from the training log."""
    from videodrive.bench.store import RunKey
    from videodrive.bench.tables import load_grid

    store = ResultStore(tmp_path / "store")
    store.create()
    for seed, walls in ((0, [10.0, 20.0, 30.0]), (1, [10.0, 20.0, 5.0, 15.0])):  # seed 1 was killed after 20 s
        run = store.run(RunKey("synthetic_straight-day", "pg-ma", "fast", seed))
        run.begin()
        run.write_config({"profile": {"name": "test"}})
        with open(run.train_csv, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["episode", "reward", "length", "termination", "wall_time", "steps", "frames"])
            writer.writerows([[k + 1, 1.0, 5, "end_of_episode", w, 5 * (k + 1), 5] for k, w in enumerate(walls)])
        run.finish(seconds=walls[-1] + 2.0)  # + set-up and the test episode
    assert store.run(RunKey("synthetic_straight-day", "pg-ma", "fast", 0)).seconds() == 32.0
    assert store.run(RunKey("synthetic_straight-day", "pg-ma", "fast", 1)).seconds() == 17.0 + 20.0
    assert load_grid(store).facts()["wall_s"] == 32.0 + 37.0


def test_sigkill_of_a_grid_with_workers_leaves_no_worker(tmp_path):
    results = tmp_path / "results"
    proc = subprocess.Popen(cli_command("bench", *SMALL, "--workers", "2", "--results", str(results), "--reports",
                                        str(tmp_path / "reports"), "--no-progress"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + 60
    children: list[psutil.Process] = []
    while time.monotonic() < deadline and proc.poll() is None:
        children = parent.children(recursive=True)
        if len(children) >= 2 and any(results.rglob("status.json")):
            break
        time.sleep(0.05)
    else:
        pytest.fail("the grid ended before its workers could be seen")
    children = parent.children(recursive=True)
    proc.send_signal(signal.SIGKILL)
    proc.wait()

    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(process_running(c.pid) for c in children):
        time.sleep(0.1)
    assert not any(process_running(c.pid) for c in children), [c.pid for c in children if process_running(c.pid)]


# ------------------------------------------------------------------ failures
def test_a_crashing_run_is_recorded_and_the_grid_goes_on(tmp_path):
    profile = tmp_path / "crash.toml"
    profile.write_text('envs = ["synthetic:straight-day", "TorcsOval-v0"]\nagents = ["random"]\nseeds = 1\nepisodes = 2\n'
                       'env_config = { w = 64, max_chunks = 2 }\nadapter_config = { "TorcsOval-v0" = { bogus = 1 } }\n')
    results, reports = bench(tmp_path, "crash", "--profile", str(profile), failed=1)
    status = {str(r.key): r.status() for r in ResultStore(results).runs()}
    failed = [s for s in status.values() if s["status"] == "failed"]
    assert len(failed) == 1 and "bogus" in failed[0]["error"] and "Traceback" in failed[0]["error"]
    table = (reports / "table1.md").read_text()
    assert "1 failed" in table and "bogus" in table
    rows = {line.split(" | ")[0].strip("| "): line for line in table.splitlines() if line.startswith("| ")}
    assert rows["TorcsOval"].rstrip(" |").endswith("—")  # the failed run's cell is missing, not zero
    assert "—" not in rows["synthetic:straight-day"]


def test_report_refuses_a_store_of_another_version(tmp_path, capsys):
    results, _ = bench(tmp_path, "v", *small("random", seeds=1, episodes=1))
    (results / "store.json").write_text(json.dumps({"version": STORE_VERSION + 1}))
    assert cli.main(["report", "--results", str(results), "--reports", str(tmp_path / "r")]) == 2
    assert f"format version {STORE_VERSION + 1}" in capsys.readouterr().err


def test_report_of_an_empty_store_is_one_clear_error(tmp_path, capsys):
    assert cli.main(["report", "--results", str(tmp_path / "none"), "--reports", str(tmp_path / "r")]) == 2
    assert "no runs in the result store" in capsys.readouterr().err


# ---------------------------------------------------------------------- Ray
def test_ray_executor_gives_the_tables_of_the_local_one(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'videodrive[ray]')")
    args = small("pg-ma", "random", episodes=6)
    _, local = bench(tmp_path, "local", *args)
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    done = subprocess.run(cli_command("bench", *args, "--executor", "ray", "--workers", "2", "--results",
                                      str(tmp_path / "results-ray"), "--reports", str(tmp_path / "reports-ray"),
                                      "--no-progress"), capture_output=True, text=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-3000:]
    assert tables(tmp_path / "reports-ray") == tables(local)


def test_a_learner_run_records_its_preset_config_checkpoint_and_test(tmp_path):
    results, _ = bench(tmp_path, "learner", *small("pg-ma", "intelligent", seeds=1, episodes=3))
    runs = {r.key.agent: r for r in ResultStore(results).runs()}
    assert runs["pg-ma"].key.preset == "fast" and len(runs["pg-ma"].train_rewards()) == 3
    assert runs["pg-ma"].config()["agent_config"]["lr"] == 1e-3  # the fast preset's
    assert runs["pg-ma"].checkpoint.is_file() and runs["pg-ma"].test()["steps"] >= 1
    assert runs["intelligent"].key.preset == NO_PRESET and runs["intelligent"].config()["agent_config"] is None
    test = runs["intelligent"].test()
    assert test["video_frames"] > 0 and len(test["step_rewards"]) == test["steps"]


def test_runs_of_two_presets_are_never_pooled(tmp_path, capsys):
    results, _ = bench(tmp_path, "p1", *small("pg-ma", seeds=1, episodes=1))
    lean = tmp_path / "reports-lean"
    assert cli.main(["bench", *small("pg-ma", seeds=1, episodes=1), "--preset", "lean", "--resume", "--results",
                     str(results), "--reports", str(lean), "--no-progress"]) == 0
    assert "preset lean" in (lean / "table1.md").read_text()
    assert cli.main(["report", "--results", str(results), "--reports", str(tmp_path / "r")]) == 2
    assert "presets ['fast', 'lean']" in capsys.readouterr().err
    assert cli.main(["report", "--results", str(results), "--reports", str(tmp_path / "r"), "--preset", "fast"]) == 0
    assert "preset fast" in (tmp_path / "r" / "table1.md").read_text()


def test_a_profiles_agent_options_reach_the_agents_that_take_them(tmp_path):
    """``agent_options`` goes to every agent whose config has the key, is recorded in its runs' config, and a key
    no agent of the profile takes is refused before anything runs, with the keys they do take."""
    text = ('envs = ["synthetic:straight-day"]\nagents = ["pg-ma", "random"]\nepisodes = 3\nseeds = 1\nwindow = 3\n'
            'env_config = { w = 64, max_chunks = 4 }\n')
    good, bad = tmp_path / "layout.toml", tmp_path / "typo.toml"
    good.write_text(text + "agent_options = { channels_last = true }\n")
    bad.write_text(text + "agent_options = { channels_lst = true }\n")
    results, _ = bench(tmp_path, "options", "--profile", str(good))
    runs = {r.key.agent: r for r in ResultStore(results).runs()}
    assert runs["pg-ma"].config()["agent_config"]["channels_last"] is True
    assert runs["random"].config()["agent_config"] is None and runs["random"].finished
    with pytest.raises(ConfigError, match=r"\['channels_lst'\] is a setting of none of its agents .*'channels_last'"):
        plan(load_profile(bad))


def test_a_table_under_an_agents_name_in_agent_options_is_that_agents_alone(tmp_path):
    """``agent_options = { lr = …, "pg-ma" = { gamma = … } }``: the shared key goes to every agent that has it, the
    table's keys to pg-ma alone, on top; a table for an agent the profile does not run, or with a key that agent
    lacks, is refused naming the valid ones."""
    text = ('envs = ["synthetic:straight-day"]\nagents = ["pg-ma", "a2c-ma", "random"]\nepisodes = 3\nseeds = 1\n'
            'window = 3\nenv_config = { w = 64, max_chunks = 4 }\n')
    profile = tmp_path / "own.toml"
    profile.write_text(text + 'agent_options = { lr = 3e-4, "pg-ma" = { gamma = 0.9, lr = 1e-4 } }\n')
    specs = {s.key.agent: s.agent_options for s in plan(load_profile(profile))[0]}
    assert specs == {"pg-ma": {"lr": 1e-4, "gamma": 0.9}, "a2c-ma": {"lr": 3e-4}, "random": {}}
    for table, message in (('"dueling-dqn-sa" = { gamma = 0.9 }', r"a table for 'dueling-dqn-sa', which is not one of its agents"),
                           ('"pg-ma" = { value_coef = 0.5 }', r"agent_options.pg-ma \['value_coef'\] is not a setting of pg-ma; its settings are")):
        profile.write_text(text + f"agent_options = {{ {table} }}\n")
        with pytest.raises(ConfigError, match=message):
            plan(load_profile(profile))


def test_clip_agent_options_reach_the_runs_on_clips_alone(tmp_path):
    """``clip_agent_options`` goes on top of ``agent_options`` for the runs on a VideoDrive-v0 clip, not for an
    adapter's, and is checked in the same way, naming its own key."""
    profile = tmp_path / "clips.toml"
    text = ('envs = ["synthetic:straight-day", "TorcsOval-v0"]\nagents = ["pg-ma"]\nepisodes = 3\nseeds = 1\n'
            'window = 3\nagent_options = { lr = 3e-4 }\n')
    profile.write_text(text + 'clip_agent_options = { "pg-ma" = { gamma = 0.9 } }\n')
    specs = {s.key.env: s.agent_options for s in plan(load_profile(profile))[0]}
    assert specs == {"synthetic:straight-day": {"lr": 3e-4, "gamma": 0.9}, "TorcsOval-v0": {"lr": 3e-4}}
    profile.write_text(text + 'clip_agent_options = { "pg-ma" = { value_coef = 0.5 } }\n')
    with pytest.raises(ConfigError, match=r"clip_agent_options.pg-ma \['value_coef'\] is not a setting of pg-ma"):
        plan(load_profile(profile))
