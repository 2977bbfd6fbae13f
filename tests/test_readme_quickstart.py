"""The README a newcomer reads: its one-minute start runs as written, and the page stays short and free of dates.

The blocks under the README's "One-minute start" heading are run here exactly as the README prints them, in an
empty folder: the ```bash block through `bash -e` with this interpreter's bin folder first on PATH (so
`videodrive` is the checkout's), then the ```python block with this interpreter. Their output lands in the
temporary folder (the commands write relative paths) and the perception cache in a temporary cache folder, never in
the repository.
"""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
HEADING = "## One-minute start"
#: The README is read in five minutes: this many bytes at most.
MAX_BYTES = 15_000
DATE = re.compile(r"\b\d{4}-\d{2}-\d{2}\b")


def section(text: str, heading: str) -> str:
    """The text under ``heading`` up to the next heading of its level (or the end)."""
    assert text.count(f"\n{heading}\n") == 1, f"README.md must have one {heading!r} heading"
    body = text.split(f"\n{heading}\n", 1)[1]
    return re.split(r"\n## ", body, maxsplit=1)[0]


def code_blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```$", text, flags=re.M | re.S)


def quickstart() -> tuple[str, str]:
    """The one-minute start's bash block and its python block (each exactly one)."""
    body = section(README.read_text(), HEADING)
    (bash,) = code_blocks(body, "bash")
    (python,) = code_blocks(body, "python")
    return bash, python


def test_the_quickstart_blocks_are_found_unambiguously():
    bash, python = quickstart()
    assert bash.splitlines()[0].startswith("videodrive bench --profile smoke")
    assert 'gym.make("videodrive/VideoDrive-v0"' in python


def test_the_one_minute_start_runs_as_written(tmp_path):
    bin_dir = Path(sys.executable).parent
    if not (bin_dir / "videodrive").is_file():
        pytest.skip(f"no `videodrive` command beside {sys.executable}: install the project (make install) first")
    bash, python = quickstart()
    cache = tmp_path / "cache"
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
           "VIDEODRIVE_CACHE_DIR": str(cache)}
    work = tmp_path / "work"
    work.mkdir()
    ran = subprocess.run(["bash", "-e", "-c", bash], cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert ran.returncode == 0, f"the README's bash block failed:\n{ran.stdout[-3000:]}\n{ran.stderr[-3000:]}"

    # what the README says the first line writes: Tables 1 and 2, the claims and a report page
    reports = work / ".cache" / "smoke-reports"
    for name in ("table1.md", "table2.md", "claims.md", "index.html"):
        assert (reports / name).is_file(), f"{name} missing from {reports}"
    with open(reports / "table1.csv", newline="") as fh:
        cells = {(row["env"], row["agent"]) for row in csv.DictReader(fh)}
    words = bash.splitlines()[0].split()
    after = words[words.index("--agents") + 1:]
    agents = after[:next(i for i, w in enumerate(after) if w.startswith("--"))]
    assert len(agents) == 4 and len({agent for _, agent in cells}) == 4, cells
    assert len({env for env, _ in cells}) == 2, cells  # a synthetic clip and TorcsOval
    statuses = [json.loads(p.read_text()) for p in (work / ".cache" / "smoke").rglob("status.json")]
    assert len(statuses) == 8 and all(s["status"] == "finished" for s in statuses)
    # the clip and its perceived cache (besides the clip's ground truth)
    assert (work / "clip.mp4").is_file()
    assert len([d for d in cache.iterdir() if d.name.startswith("clip-")]) >= 2, sorted(cache.iterdir())
    assert not (REPO / "clip.mp4").exists()

    played = subprocess.run([sys.executable, "-c", python], cwd=work, env=env, capture_output=True, text=True,
                            timeout=300)
    assert played.returncode == 0, f"the README's python block failed:\n{played.stderr[-3000:]}"
    reward, termination = played.stdout.split()
    float(reward)
    assert termination in ("None", "collision", "off_road", "rest", "end_of_chunk")


def test_the_readme_is_short_opens_with_its_two_commands_and_has_no_dates():
    text = README.read_text()
    assert len(text.encode()) <= MAX_BYTES, f"README.md is {len(text.encode())} bytes, more than {MAX_BYTES}"
    first = code_blocks(text, "sh")[0].splitlines()
    assert [line.split("#")[0].strip() for line in first] == ["make bench", "make test"]
    assert text.index("```") == text.index("```sh\nmake bench")  # the page's first commands
    # no dates anywhere, the generated blocks included: which slice ran when is the store's own README's to say
    assert not DATE.findall(text), DATE.findall(text)


def test_the_readmes_time_estimate_is_the_default_blocks():
    """The main job's wall-time estimate is the one the default store's block gives (which
    tests/test_committed_results.py holds to the store)."""
    text = README.read_text()
    block = text.split("<!-- videodrive report: default -->", 1)[1].split("<!-- /videodrive report: default -->")[0]
    facts = re.search(r"([\d.]+) h summed over the runs; the machine at its slices' start: highway-fast-v0, random "
                      r"actions, ([\d.–]+) steps/s\. Wall time estimated from the run-seconds \(sum / N \+ the slowest "
                      r"run, ([\d.]+) h\): ≈ ([\d.]+) h on 2, ≈ ([\d.]+) h on 8 workers", block)
    assert facts, block[:600]
    summed, speeds, slowest, on2, on8 = facts.groups()
    prose = section(text, "## The main job: `make bench`")
    assert f"records {summed} h of run-seconds summed over its 250 runs, the slowest {slowest} h" in prose
    assert f"about {float(on2):.1f} h on 2 cores, {float(on8):.1f} h on 8" in prose
    assert f"at\n{speeds} steps/s" in prose or f"at {speeds} steps/s" in prose
