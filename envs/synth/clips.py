"""Writing synthetic clips: the mp4 and its ground-truth perception cache.

:func:`generate` renders a scenario to an mp4 and writes its exact ground
truth through :class:`~videodrive.envs.cache.CacheWriter`; :func:`builtin`
returns the cache of a built-in clip, generating it on first use and reusing
it afterwards. :func:`iter_clip` yields the frames and ground truth without
writing anything (for tests, benchmarks and scoring perception backends).

Nothing partial is ever left behind: the mp4 is written under a private
temporary name and moved into place only after its cache is committed, and
the cache itself is built in a temporary directory and renamed atomically.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import uuid
import zlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from videodrive.envs.cache import CacheWriter, PerceptionCache, cache_path, default_cache_dir, file_sha256
from videodrive.envs.config import DEFAULT_W
from videodrive.envs.errors import CacheError, ConfigError
from videodrive.envs.scratch import make_scratch_dir, sweep_stale
from videodrive.envs.synth.render import FrameTruth, Renderer
from videodrive.envs.synth.scenarios import CAMERA, FPS, SCENARIOS, SOURCE_SIZE, Scenario
from videodrive.envs.synth.world import World
from videodrive.envs.video_io import VideoWriter

#: Version of the generator's output; bump whenever a clip or its ground truth changes.
GENERATOR_VERSION = 2
#: The perception "source" recorded in the cache config of synthetic clips.
SOURCE = "synthetic-ground-truth"
#: Smallest working-frame size accepted.
MIN_W = 32


def _scenario(name: str) -> Scenario:
    """The scenario called ``name``, or a ConfigError listing the valid ones."""
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"unknown synthetic scenario {name!r}; choose one of: {', '.join(SCENARIOS)}") from None


def resolve(scenario: str, frames: int | None, seed: int, traffic: float | None, w: int) -> tuple[Scenario, int, float]:
    """Validate the generator's arguments; returns (scenario, frames, traffic) with defaults filled in."""
    sc = _scenario(scenario)
    n = sc.frames if frames is None else frames
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError(f"frames must be a whole number ≥ 1, got {frames!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a whole number ≥ 0, got {seed!r}")
    dens = sc.traffic if traffic is None else traffic
    if isinstance(dens, bool) or not isinstance(dens, (int, float)) or not (0.0 <= float(dens) <= 6.0):
        raise ConfigError(f"traffic must be a density between 0 and 6 vehicles per lane per 100 m, got {traffic!r}")
    if isinstance(w, bool) or not isinstance(w, (int, np.integer)) or w < MIN_W:
        raise ConfigError(f"w must be a whole number ≥ {MIN_W}, got {w!r}")
    return sc, int(n), float(dens)


def perception_config(scenario: str, frames: int, seed: int, traffic: float) -> dict[str, Any]:
    """The perception config under which a synthetic clip's ground truth is cached."""
    return {
        "source": SOURCE,
        "scenario": scenario,
        "seed": int(seed),
        "frames": int(frames),
        "traffic": float(traffic),
        "generator": GENERATOR_VERSION,
    }


def clip_world(sc: Scenario, frames: int, seed: int, traffic: float, w: int) -> tuple[World, Renderer]:
    """The world (warmed up, at the clip's first frame) and the renderer of a clip of ``frames`` frames of ``sc``.

    Everything random is drawn from ``numpy`` Generators seeded only by (``seed``, scenario name), so the same
    arguments give the same world; :func:`iter_clip` renders a clip from them, and a closed loop
    (:mod:`videodrive.envs.loop`) starts from the same world as the clip of its scenario and seed.
    """
    world_ss, render_ss = np.random.SeedSequence([int(seed), zlib.crc32(sc.name.encode())]).spawn(2)
    world = World.create(sc, world_ss, frames, traffic)
    return world, Renderer(sc, w, np.random.default_rng(render_ss), world.road.length)


def iter_clip(
    scenario: str, *, frames: int | None = None, seed: int = 0, traffic: float | None = None, w: int = DEFAULT_W
) -> Iterator[tuple[np.ndarray, FrameTruth, World]]:
    """Yield (RGB image at 640×360, ground truth at w×w, the world) for every frame of a clip.

    Deterministic: everything random is drawn from ``numpy`` Generators
    seeded only by (``seed``, scenario name) — independent streams for the road,
    the driver, the traffic and the textures — so the same arguments give the same
    frames, and a shorter clip is a prefix of a longer one. The world is
    yielded live (it advances after each frame).
    """
    sc, n, dens = resolve(scenario, frames, seed, traffic, w)
    world, renderer = clip_world(sc, n, seed, dens, w)
    for i in range(n):
        img, truth = renderer.render(world.road_frame(), world.s_cam, world.vehicles, i)
        yield img, truth, world
        world.step()


def _video_meta(path: Path, sha: str | None, n: int) -> dict[str, Any]:
    """The cache's record of the mp4 (its hash is filled in once the mp4 is written)."""
    return {"path": str(path.resolve()), "sha256": sha, "fps": FPS, "source_size": list(SOURCE_SIZE), "container_frames": n}


def _stats(sc: Scenario) -> dict[str, Any]:
    """Facts recorded in the cache's statistics (mean boxes and lanes are added once known)."""
    return {
        "scenario": sc.description,
        "night": sc.night,
        "camera": {
            "hfov_deg": CAMERA.hfov_deg,
            "mount_height_m": CAMERA.mount_height_m,
            "horizon": CAMERA.horizon,
            "source_size": list(SOURCE_SIZE),
        },
    }


def _write(
    scenario: str, out: Path, *, frames: int | None, seed: int, traffic: float | None, w: int,
    cache_dir: Path, progress: bool, write_video: bool,
) -> PerceptionCache:
    """Render a clip; write its mp4 (unless ``write_video`` is False: ``out`` exists already) and its cache.

    One pass, streaming: frames go to the mp4 (under a private temporary
    name) and their ground truth to a :class:`CacheWriter` at a provisional
    directory. The video's hash, which names the cache, is known only once the
    mp4 is closed, so it is filled into the cache's metadata just before the
    writer commits; the committed cache is then renamed to its final place
    and, last, the mp4 is moved to ``out``. On any failure nothing is left.
    """
    sc, n, dens = resolve(scenario, frames, seed, traffic, w)
    config = perception_config(sc.name, n, seed, dens)
    out = Path(out)
    created = _make_dirs(out.parent) + _make_dirs(cache_dir)
    sweep_stale(out.parent)  # what generators killed before their cleanup left
    tmp_dir = make_scratch_dir(out.parent, out.stem, "synth")
    provisional = cache_dir / f".{out.stem}.synth-{os.getpid()}-{uuid.uuid4().hex[:12]}"
    sha = None if write_video else file_sha256(out)
    video = _video_meta(out, sha, n)
    stats = _stats(sc)
    target = provisional if write_video else cache_path(cache_dir, out.stem, sha, config, w)
    tmp_video = tmp_dir / out.name
    bar = _progress(n, f"synth {sc.name}") if progress else None
    ok = False
    try:
        with CacheWriter(target, w=w, video=video, perception=config, stats=stats) as writer:
            boxes = lanes = 0
            with VideoWriter(tmp_video, FPS, SOURCE_SIZE) if write_video else contextlib.nullcontext() as vw:
                for img, truth, _ in iter_clip(sc.name, frames=n, seed=seed, traffic=dens, w=w):
                    if vw is not None:
                        vw.write(img)
                    writer.add(truth.perception())
                    boxes, lanes = boxes + len(truth.boxes), lanes + len(truth.lanes)
                    if bar is not None:
                        bar.update(1)
            stats.update(mean_boxes=boxes / n, mean_lanes=lanes / n)
            if write_video:
                video["sha256"] = sha = file_sha256(tmp_video)
        path = cache_path(cache_dir, out.stem, sha, config, w)
        if write_video:
            _move_cache(provisional, path)
            os.replace(tmp_video, out)
        cache = PerceptionCache.open(path, video_sha=sha, perception=config, w=w)
        ok = True
        return cache
    finally:
        if bar is not None:
            bar.close()
        shutil.rmtree(tmp_dir, ignore_errors=True)
        shutil.rmtree(provisional, ignore_errors=True)
        if not ok:
            for d in reversed(created):  # folders this call made, deepest first, if still empty
                with contextlib.suppress(OSError):
                    d.rmdir()


def _make_dirs(path: Path) -> list[Path]:
    """Create ``path`` and its missing parents; returns the folders created, outermost first."""
    missing = [p for p in [path, *path.parents] if not p.exists()][::-1]
    path.mkdir(parents=True, exist_ok=True)
    return missing


def _move_cache(src: Path, dst: Path) -> None:
    """Rename a committed cache into place; if another process put the same cache there first, keep theirs."""
    try:
        os.rename(src, dst)
    except OSError:
        if not (dst / "meta.json").is_file():
            shutil.rmtree(dst, ignore_errors=True)  # a leftover without metadata: replace it
            os.rename(src, dst)


def _progress(total: int, desc: str):
    """A tqdm progress bar on stderr (None when tqdm is unavailable)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, desc=desc, unit="frame")


def generate(
    scenario: str,
    out: str | os.PathLike[str],
    *,
    frames: int | None = None,
    seed: int = 0,
    traffic: float | None = None,
    w: int = DEFAULT_W,
    cache_dir: str | os.PathLike[str] | None = None,
    progress: bool = False,
) -> PerceptionCache:
    """Render a synthetic clip to the mp4 ``out`` and cache its exact ground truth; returns the opened cache.

    :param scenario: one of :data:`SCENARIOS` ("straight-day", "curved-day", "curved-night").
    :param out: path of the mp4 to write (replaced atomically if it exists).
    :param frames: number of frames (default: the scenario's length).
    :param seed: seed of everything random (same seed → same clip).
    :param traffic: vehicles per lane per 100 m (default: the scenario's).
    :param w: size of the w×w working frame of the ground truth.
    :param cache_dir: where the cache goes (default :func:`~videodrive.envs.cache.default_cache_dir`).
    :param progress: show a progress bar.
    :raises ConfigError: unknown scenario or an argument out of range (nothing is written).
    """
    resolve(scenario, frames, seed, traffic, w)
    cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return _write(scenario, Path(out), frames=frames, seed=seed, traffic=traffic, w=w, cache_dir=cdir,
                  progress=progress, write_video=True)


def builtin_video_path(scenario: str, cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """Where the built-in clip of ``scenario`` lives: ``<cache_dir>/synthetic/<scenario>-s0-g<version>.mp4``."""
    sc = _scenario(scenario)
    cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return cdir / "synthetic" / f"{sc.name}-s0-g{GENERATOR_VERSION}.mp4"


def builtin(scenario: str, *, w: int = DEFAULT_W, cache_dir: str | os.PathLike[str] | None = None, progress: bool = False) -> PerceptionCache:
    """The built-in clip of ``scenario`` (default length, seed 0, default traffic), as an opened cache.

    Generated on first use into :func:`builtin_video_path` plus its cache, and
    simply opened afterwards. When the mp4 exists but has no cache at this
    ``w`` (or its cache is damaged), only the ground truth is recomputed.
    Safe against concurrent callers: each writes privately and renames.
    """
    sc, n, dens = resolve(scenario, None, 0, None, w)
    cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    video = builtin_video_path(sc.name, cdir)
    config = perception_config(sc.name, n, 0, dens)
    if video.is_file():
        sha = file_sha256(video)
        path = cache_path(cdir, video.stem, sha, config, w)
        try:
            return PerceptionCache.open(path, video_sha=sha, perception=config, w=w)
        except CacheError:
            if path.exists():
                shutil.rmtree(path, ignore_errors=True)
        return _write(sc.name, video, frames=n, seed=0, traffic=dens, w=w, cache_dir=cdir, progress=progress,
                      write_video=False)
    return _write(sc.name, video, frames=n, seed=0, traffic=dens, w=w, cache_dir=cdir, progress=progress,
                  write_video=True)
