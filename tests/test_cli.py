"""The `videodrive` command line: help, bench → report round trip, render, errors."""

import subprocess
import sys
import tomllib
from pathlib import Path

import cv2
import pytest

from videodrive.bench import cli
from helpers.toy import write_toy_clip

REPO = Path(__file__).resolve().parents[1]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "videodrive.bench.cli", *args], capture_output=True, text=True, cwd=REPO)


def test_help_lists_every_subcommand():
    out = run("--help")
    assert out.returncode == 0
    for name in ("synth", "render", "bench", "report", "cache"):
        assert name in out.stdout


@pytest.mark.parametrize("name", ["synth", "render", "bench", "report", "cache", "perceive", "envs", "progress",
                                  "machine-speed"])
def test_each_subcommand_has_help(name, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main([name, "--help"])
    assert exit_.value.code == 0
    assert "usage: videodrive " + name in capsys.readouterr().out


def toy_profile(tmp_path, video, agents=("random", "intelligent"), seeds=2, episodes=3):
    """A bench profile file over one toy clip."""
    path = tmp_path / "toy.toml"
    names = ", ".join(f'"{a}"' for a in agents)
    path.write_text(f'envs = ["{video}"]\nagents = [{names}]\nseeds = {seeds}\nepisodes = {episodes}\nwindow = {episodes}\n')
    return path


def test_bench_then_report_round_trip(tmp_path, tmp_cache):
    video = write_toy_clip(tmp_path, tmp_cache, n_frames=120)
    results, reports = tmp_path / "results", tmp_path / "reports"
    args = ["--profile", str(toy_profile(tmp_path, video)), "--results", str(results), "--reports", str(reports),
            "--cache-dir", str(tmp_cache), "--no-progress"]
    assert cli.main(["bench", *args]) == 0
    table = (reports / "table1.md").read_text()
    assert "| env | Random | Intelligent |" in table and "seeds [0, 1]; 4/4 runs finished, 0 failed" in table
    rows = (reports / "table1.csv").read_text().splitlines()
    assert rows[0].startswith("env,agent,seeds,episodes,mean,std,iqm") and len(rows) == 3
    runs = sorted(results.glob("*/*/*/seed-*/train.csv"))
    assert len(runs) == 4 and all(len(r.read_text().splitlines()) == 4 for r in runs)  # header + 3 episodes
    stamps = [p.stat().st_mtime_ns for p in runs]
    assert cli.main(["bench", *args, "--resume"]) == 0  # resumes: nothing left to run
    assert [p.stat().st_mtime_ns for p in runs] == stamps
    (reports / "table1.md").unlink()
    assert cli.main(["report", "--results", str(results), "--reports", str(reports)]) == 0
    assert (reports / "table1.md").read_text() == table


def test_report_without_results_is_one_clear_error(tmp_path, capsys):
    assert cli.main(["report", "--results", str(tmp_path / "none"), "--reports", str(tmp_path)]) == 2
    assert "no runs in the result store" in capsys.readouterr().err


def test_unknown_agent_is_one_clear_error(tmp_path, tmp_cache, capsys):
    video = write_toy_clip(tmp_path, tmp_cache)
    code = cli.main(["bench", "--envs", str(video), "--agents", "nope", "--seeds", "1", "--episodes", "1",
                     "--results", str(tmp_path / "r"), "--reports", str(tmp_path), "--cache-dir", str(tmp_cache)])
    assert code == 2
    assert "unknown agent 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_render_writes_an_annotated_episode(tmp_path, tmp_cache):
    video = write_toy_clip(tmp_path, tmp_cache)
    out = tmp_path / "episode.mp4"
    assert cli.main(["render", str(video), "-o", str(out), "--cache-dir", str(tmp_cache)]) == 0
    cap = cv2.VideoCapture(str(out))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n >= 10 and cap.get(cv2.CAP_PROP_FRAME_WIDTH) == 672


def test_every_subpackage_is_listed_in_pyproject():
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        "videodrive." + ".".join(p.parent.relative_to(REPO).parts)
        for top in ("envs", "agents", "bench")
        for p in (REPO / top).rglob("__init__.py")
    }
    assert (REPO / "__init__.py").is_file()  # the top level, videodrive/__init__.py, registers every env
    assert found | {"videodrive"} == listed
