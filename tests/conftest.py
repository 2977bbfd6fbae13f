"""Shared fixtures: the real data in ../shared/data and throw-away cache dirs."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"

# `python -m pytest` from the checkout puts the current directory first on sys.path, which would make the
# top-level folders importable as `envs`, `agents`, `bench` beside `videodrive.*` (two copies of every
# module, two backend registries). The code is importable only as videodrive.*: drop the root.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != REPO]

# `videodrive bench` measures the machine's speed for 10 s at the start and the end of a slice; the tests' many
# small grids (in this process and in the CLI subprocesses they start) take no readings unless a test asks for one.
os.environ["VIDEODRIVE_SPEED_CHECK"] = "0"


def require_shared() -> Path:
    """Path of ../shared/data; skip the test when it is absent (fail under VIDEODRIVE_REQUIRE_SHARED=1)."""
    if SHARED_DATA.is_dir():
        return SHARED_DATA
    reason = f"real data not found at {SHARED_DATA} (the project's shared/ folder beside the checkout)"
    if os.environ.get("VIDEODRIVE_REQUIRE_SHARED") == "1":
        pytest.fail(f"{reason}, and VIDEODRIVE_REQUIRE_SHARED=1 says it must be there")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data: real dashcam clips, stills and small models (read-only)."""
    return require_shared()


@pytest.fixture
def tmp_cache(tmp_path: Path) -> Path:
    """An empty perception-cache directory for one test."""
    d = tmp_path / "cache"
    d.mkdir()
    return d


@pytest.fixture(scope="session")
def session_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache directory shared by the whole test session (built-in synthetic clips are generated once).

    Uses $VIDEODRIVE_CACHE_DIR when set (the Makefile points it at the project's .cache/),
    so repeated `make test` runs reuse the generated clips.
    """
    env = os.environ.get("VIDEODRIVE_CACHE_DIR")
    if env:
        Path(env).mkdir(parents=True, exist_ok=True)
        return Path(env)
    return tmp_path_factory.mktemp("videodrive-cache")


@pytest.fixture(scope="module")
def one_torch_thread():
    """One torch thread for a module's tests (``pytestmark = pytest.mark.usefixtures("one_torch_thread")``):
    batch-1 forward passes on a shared 2-core machine run far faster on one thread."""
    from helpers.torch_threads import torch_threads

    with torch_threads(1):
        yield
