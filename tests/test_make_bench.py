"""`make bench` writes only into ignored folders: after it, the checkout is as it was (so `make test`, whose
committed-results tests compare reports/ with results/, passes after it). Run through the Makefile itself, with a
smoke-sized grid in place of the default one."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
STORE = ".cache/test-make-bench/store"


def git_status() -> str:
    return subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=REPO, capture_output=True,
                          text=True, check=True).stdout


@pytest.fixture
def checkout():
    if shutil.which("make") is None or shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("needs make and a git checkout")
    if not (REPO / ".venv" / ".installed").is_file():
        pytest.skip("needs the Makefile's .venv (make install): the test runs make bench through it")
    yield
    shutil.rmtree(REPO / ".cache" / "test-make-bench", ignore_errors=True)


def test_make_bench_leaves_the_checkout_as_it_was(checkout):
    before = git_status()
    committed = {p: p.read_bytes() for p in (REPO / "reports").glob("*.md")}
    env = {**os.environ, "VIDEODRIVE_SPEED_CHECK": "0"}
    done = subprocess.run(["make", "bench", "BENCH_PROFILE=smoke", f"BENCH_RESULTS={STORE}",
                           "BENCH_ARGS=--envs synthetic:straight-day --agents random intelligent --seeds 1 --no-progress"],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"the reports of this run are in {STORE}-reports" in done.stdout
    assert (REPO / STORE / "slices.json").is_file() and (REPO / f"{STORE}-reports" / "table1.md").is_file()
    assert git_status() == before  # nothing tracked changed, nothing untracked appeared
    assert {p: p.read_bytes() for p in (REPO / "reports").glob("*.md")} == committed
