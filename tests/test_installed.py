"""The tools work from a non-editable ``pip install .``, with the source tree off the path.

The package is built from a copy of the sources and installed (no dependencies) into a fresh venv whose
only other path entry is this interpreter's site-packages (for numpy, torch, …; its ``.pth`` files, the
editable install's among them, are not run). The commands then run in a temporary directory: nothing may
depend on where the source files lie.
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: What a build needs: everything but the local state, the tests and the generated outputs.
NOT_SOURCES = shutil.ignore_patterns(
    ".git", ".venv", ".cache", "results", "reports", "tests", "docs", "build", "dist", "*.egg-info", "__pycache__",
    ".pytest_cache", ".benchmarks", ".hypothesis",
)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bin/ folder of a venv with videodrive installed from a wheel built off a copy of the sources."""
    root = tmp_path_factory.mktemp("installed")
    src = root / "src"
    shutil.copytree(REPO, src, ignore=NOT_SOURCES)
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    purelib = subprocess.run(
        [str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()
    Path(purelib, "videodrive-test-deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    pip = [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "-q", "--no-deps",
           "--no-build-isolation", str(src)]
    done = subprocess.run(pip, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    shutil.rmtree(src)  # the installed package must not need its sources
    return venv / "bin"


def run(bin_dir: Path, *args: str, cwd: Path, **env: str) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIDEODRIVE_DATA")}
    return subprocess.run([str(bin_dir / args[0]), *args[1:]], capture_output=True, text=True, cwd=cwd,
                          env={**environ, **env}, timeout=600)


def test_the_package_is_imported_from_the_venv_not_the_checkout(installed, tmp_path):
    done = run(installed, "python", "-c", "import videodrive.envs, videodrive.bench.cli as c; print(videodrive.envs.__file__)", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    where = Path(done.stdout.strip())
    assert installed.parent in where.parents and REPO not in where.parents


def test_evaluate_without_data_says_what_to_pass(installed, tmp_path):
    done = run(installed, "videodrive", "perceive", "--evaluate", cwd=tmp_path)
    assert done.returncode == 2
    assert "--data DIR" in done.stderr and "VIDEODRIVE_DATA" in done.stderr


def test_evaluate_runs_on_a_data_folder_given_with_data(installed, tmp_path, session_cache):
    cache = {"VIDEODRIVE_CACHE_DIR": str(session_cache)}
    data = tmp_path / "my-data"
    made = run(installed, "videodrive", "synth", "--scenario", "straight-day", "--frames", "30", "--quiet",
               "-o", str(data / "videos" / "clip.mp4"), cwd=tmp_path, **cache)
    assert made.returncode == 0, made.stderr
    work = tmp_path / "work"
    work.mkdir()
    done = run(installed, "videodrive", "perceive", "--evaluate", "--data", str(data), "--frames", "10",
               "--scenarios", "straight-day", "--workers", "1", "--no-progress", cwd=work, **cache)
    assert done.returncode == 0, done.stderr
    assert f"{data.resolve()} (from --data)" in done.stdout
    report = (work / "reports" / "perception.md").read_text()
    assert "clip.mp4" in report and "from --data" in report


def test_import_videodrive_registers_every_env_when_installed(installed, tmp_path):
    code = ("import gymnasium as gym, videodrive\n"
            "for name in ('VideoDrive-v0', 'TorcsOval-v0', 'HighwayMeta-v0', 'SynthLoop-v0'): gym.spec('videodrive/' + name)\n"
            "env = gym.make('videodrive.envs:videodrive/TorcsOval-v0'); env.reset(seed=0)\n"
            "gym.make('videodrive/SynthLoop-v0', w=64, max_chunks=2).reset(seed=0); print(videodrive.__file__)")
    done = run(installed, "python", "-c", code, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert installed.parent in Path(done.stdout.strip()).parents
    listed = run(installed, "videodrive", "envs", cwd=tmp_path)
    assert listed.returncode == 0 and "TorcsOval-v0" in listed.stdout, listed.stderr


def test_the_bench_profiles_ship_in_the_wheel(installed, tmp_path):
    code = "from videodrive.bench.profiles import builtin_profiles, load_profile; print(builtin_profiles(), load_profile('smoke').episodes)"
    done = run(installed, "python", "-c", code, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "'smoke'" in done.stdout and "'default'" in done.stdout and "'paper'" in done.stdout
