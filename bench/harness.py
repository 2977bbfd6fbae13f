"""The bench harness: the grid of env × agent × seed that a profile names, run by an executor into the store.

``videodrive bench`` is :func:`plan` (the profile → one :class:`~videodrive.bench.runner.RunSpec` per run, every
name checked before anything runs) and :func:`run_grid` (an executor runs them into the
:class:`~videodrive.bench.store.ResultStore`, with one progress display over the grid), then the report.

Envs are named as the profile names them: a real clip's stem in the data folder's ``videos/`` (perceived with
the profile's detector and lane backend, cached), a video path, ``synthetic:<scenario>``, its closed loop
``loop:<scenario>`` (SynthLoop-v0 with the profile's ``env_config`` keys it shares), or a registered env
name (``TorcsOval-v0``, ``HighwayMeta-v0``, an installed adapter's), or a clip collection (``clips:<folder>`` or
listed clips, with its split: :mod:`videodrive.bench.env_specs`), one env over several clips. When the data folder
or a named clip is missing, the profile's ``fallback_envs`` (the embedded synthetic clips) stand in, and the bench
says so.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from contextlib import closing
from dataclasses import dataclass, field
from fnmatch import fnmatch
from pathlib import Path
from typing import Any

from tqdm import tqdm

import videodrive.envs  # noqa: F401  (registers the env ids)
from videodrive.agents import AGENTS, check_agent_name, check_preset_name, config_keys
from videodrive.bench.compare import ADDED_LATER, EXPECTED, flatten
from videodrive.bench.env_factory import check_env_spec, make_env
from videodrive.bench.env_specs import loop_spec, parse_env_spec
from videodrive.bench.executors import check_retries, make_executor
from videodrive.bench.machine_speed import SpeedReading, measure_machine_speed
from videodrive.bench.profiles import Profile
from videodrive.bench.provenance import git_revision
from videodrive.bench.runner import CLAIMED, FAILED, SKIPPED, RunSpec
from videodrive.bench.slices import begin_slice, end_slice
from videodrive.bench.store import DISK_FAULTS, NO_PRESET, ResultStore, RunKey
from videodrive.envs import collection as envs_collection
from videodrive.envs.config import make_config
from videodrive.envs.errors import ConfigError
from videodrive.envs.loop.config import make_config as loop_make_config
from videodrive.envs.loop.config import shared_config
from videodrive.envs.paths import Found

#: The closed loop's registered name, whose ``adapter_config`` entry a ``loop:<scenario>`` env takes.
SYNTH_LOOP_NAME = "SynthLoop-v0"
#: The three built-in synthetic clips, the stand-ins for the paper's V1, V2, V3.
SYNTHETIC_ENVS = ("synthetic:straight-day", "synthetic:curved-day", "synthetic:curved-night")


# ----------------------------------------------------------------- the grid
def real_perception(data: Path, profile: Profile) -> dict[str, Any]:
    """The perception config of a real clip: the profile's detector (inside ``models/``), lanes, ground-plane depth."""
    model = data / "models" / profile.detector
    if not model.is_file():
        raise ConfigError(f"the profile's detector {profile.detector} is not in {data / 'models'}; set `detector` in the "
                          "profile to a model file there (see docs/perception.md#models)")
    return {"objects": {"name": "yolo", "model": str(model)}, "lanes": profile.lanes, "depth": "ground-plane"}


def resolve_envs(profile: Profile, data: Found | None) -> tuple[list[tuple[str, str, dict[str, Any]]], list[str]]:
    """``(name, env_spec, env_config)`` for each env of the profile, and notes on what stood in for what.

    Raises :class:`ConfigError` for an unknown or refused env name before anything runs.
    """
    out, notes, missing = [], [], []
    for spec in profile.envs:
        if parse_env_spec(spec).kind == "collection":
            resolved = resolve_collection(spec, profile, data)
            if resolved is None:
                missing.append(spec)
            else:
                out.append((spec, *resolved))
        elif parse_env_spec(spec).kind == "clip":
            video = data.path / "videos" / f"{spec}.mp4" if data is not None else None
            if video is None or not video.is_file():
                missing.append(spec)
                continue
            out.append((spec, str(video), {**profile.env_config, "perception": real_perception(data.path, profile)}))
        elif parse_env_spec(spec).kind == "loop":
            out.append((spec, spec, loop_config(profile, parse_env_spec(spec).scenario)))
        elif check_env_spec(spec) is not None:  # a registered env name (an unknown or refused one raises)
            out.append((spec, spec, dict(profile.adapter_config.get(spec, {}))))
        else:
            out.append((spec, spec, dict(profile.env_config)))
    if missing:
        where = f"in {data.path / 'videos'}" if data is not None else "(no data folder: give --data DIR or $VIDEODRIVE_DATA)"
        stand_ins = [e for e in profile.fallback_envs if e not in {name for name, _, _ in out}]
        notes.append(f"clip(s) {missing} not found {where}; " + (f"playing {stand_ins} instead" if stand_ins else "skipped"))
        for spec in stand_ins:
            out.append((spec, spec, dict(profile.env_config)))
    if not out:
        raise ConfigError(f"profile {profile.name!r} has no env that can be played here: {'; '.join(notes)}")
    return out, notes


def loop_config(profile: Profile, scenario: str) -> dict[str, Any]:
    """The config of the closed loop over ``scenario``'s world (``loop:<scenario>``): the keys of the profile's
    ``env_config`` that SynthLoop-v0 shares with VideoDrive-v0 (so it plays the MDP the clip is played with), then
    its ``adapter_config["SynthLoop-v0"]``; checked here, before anything runs.

    :raises ConfigError: an unknown scenario (the valid ones listed) or a value SynthLoop-v0 refuses.
    """
    config = {**shared_config(profile.env_config), **profile.adapter_config.get(SYNTH_LOOP_NAME, {})}
    loop_make_config({**config, "scenario": scenario})
    return config


def resolve_collection(spec: str, profile: Profile, data: Found | None) -> tuple[str, dict[str, Any]] | None:
    """``(env_spec, env_config)`` of a clip collection: its clips as paths (a folder that is not a path here, and
    clip stems, taken from the data folder) and its config (the profile's; real clips of the data folder perceived
    as the profile says). None when its folder or a clip needs a data folder there is none of, or a clip stem is
    not in it. Every check the env makes before perception is made here, before anything runs.

    :raises ConfigError: a folder found nowhere, a collection mixing synthetic clips with the data folder's real
        ones, or what :mod:`videodrive.envs.collection` refuses (a folder with no video, a missing file, test
        clips not in the collection, a split with no training chunk).
    """
    collection = parse_env_spec(spec).collection
    videos = data.path / "videos" if data is not None else None
    sources, from_data = [], False
    for item in collection.sources:
        kind = "folder" if collection.folder else parse_env_spec(item).kind
        if kind == "clip" or (kind == "folder" and not Path(item).is_dir()):
            if data is None:
                return None
            path = videos / f"{item}.mp4" if kind == "clip" else data.path / item
            if kind == "clip" and not path.is_file():
                return None
            if kind == "folder" and not path.is_dir():
                raise ConfigError(f"the collection {spec} names the folder {item!r}, which is neither a folder here "
                                  f"nor one of the data folder {data.path}; give a folder of videos")
            item, from_data = str(path), True
        sources.append(item)
    if from_data and any(parse_env_spec(s).kind == "synthetic" for s in sources):
        raise ConfigError(f"the collection {spec} mixes synthetic clips (ground truth) with real clips of the data "
                          "folder (perceived with the profile's detector): make them two collections")
    resolved = collection.with_sources(sources)
    config = {**profile.env_config, **resolved.options()}
    if from_data:
        config["perception"] = real_perception(data.path, profile)
    clips = envs_collection.resolve_clips(resolved.video)  # a folder with no video, a missing file: one error each
    envs_collection.config_of(clips, make_config(config))  # test clips not in the collection, no training chunk
    envs_collection.probe_clips(clips)  # a corrupt clip among good ones
    return resolved.text, {k: v for k, v in config.items() if k not in ("split", "test_clips")}


def plan(profile: Profile, data: Found | None = None, cache_dir: str | os.PathLike[str] | None = None) -> tuple[list[RunSpec], list[str]]:
    """Every run of ``profile`` (env × agent × seed) and the notes of :func:`resolve_envs`; names checked first."""
    for agent in profile.agents:
        check_agent_name(agent)
    check_preset_name(profile.preset)
    options = agent_options(profile, profile.agent_options)
    on_clips = agent_options(profile, profile.clip_agent_options, "clip_agent_options")
    envs, notes = resolve_envs(profile, data)
    specs = []
    for name, env_spec, env_config in envs:
        parsed = parse_env_spec(env_spec)
        scenario = parsed.scenario if parsed.kind == "synthetic" else None
        closed = loop_spec(scenario) if profile.closed_loop_test and scenario is not None else None
        closed_config = loop_config(profile, scenario) if closed is not None else {}
        for agent in profile.agents:
            preset = profile.preset if AGENTS[agent].learns else NO_PRESET
            for seed in range(profile.seeds):
                specs.append(RunSpec(RunKey(name, agent, preset, seed), env_spec, env_config, profile.episodes,
                                     profile.test, profile.to_dict(), None if cache_dir is None else str(cache_dir),
                                     {**options[agent], **(on_clips[agent] if parsed.is_clip else {})}, closed, closed_config))
    return specs, notes


def agent_options(profile: Profile, table: dict[str, Any], key: str = "agent_options") -> dict[str, dict[str, Any]]:
    """Each agent's share of ``table``, the profile's ``agent_options`` (or ``clip_agent_options``, named by ``key``):
    the keys its config has, then the entries of the table under its own name on top (``agent_options = {
    actor_head_scale = 0.01, "pg-ma" = { gamma = 0.9 } }``). A shared key that no agent of the profile has, a table
    under a name that is not one of its agents, or a key of such a table that agent's config lacks is a
    :class:`ConfigError` naming the valid ones."""
    have = {agent: config_keys(agent) for agent in profile.agents}
    valid = set().union(*have.values())
    own = {k: v for k, v in table.items() if isinstance(v, dict) and k not in valid}
    shared = {k: v for k, v in table.items() if k not in own}
    unknown = sorted(set(shared) - valid)
    if unknown:
        raise ConfigError(f"profile {profile.name!r}: {key} {unknown} is a setting of none of its agents "
                          f"{list(profile.agents)}; their settings are {sorted(valid)}")
    for agent, theirs in own.items():
        if agent not in have:
            raise ConfigError(f"profile {profile.name!r}: {key} has a table for {agent!r}, which is not one of "
                              f"its agents {list(profile.agents)}")
        wrong = sorted(set(theirs) - have[agent])
        if wrong:
            raise ConfigError(f"profile {profile.name!r}: {key}.{agent} {wrong} is not a setting of {agent}; "
                              f"its settings are {sorted(have[agent])}")
    return {agent: {**{k: v for k, v in shared.items() if k in keys}, **own.get(agent, {})}
            for agent, keys in have.items()}


def prepare_envs(specs: Sequence[RunSpec], progress: bool = True) -> None:
    """Make each distinct env of ``specs`` once, here, so that its perception cache is built before the runs start
    (runs in parallel workers would otherwise perceive the same clip side by side). An env that cannot be made is
    left to its runs, which record the error as failed."""
    seen = set()
    for spec in specs:
        key = (spec.env_spec, repr(sorted(spec.env_config.items())), spec.cache_dir)
        if key in seen:
            continue
        seen.add(key)
        if progress:
            print(f"preparing {spec.key.env} ...", file=sys.stderr, flush=True)
        try:
            make_env(spec.env_spec, "train", spec.cache_dir, **spec.env_config).close()
        except Exception:  # noqa: BLE001 - the run itself fails on it again and is recorded as failed
            continue


@dataclass
class GridResult:
    """What a grid run did."""

    ran: int  # runs trained by this command (finished or failed here)
    skipped: int  # finished before (resume)
    failed: list[RunKey]
    seconds: float
    claimed: list[RunKey] = field(default_factory=list)  # left to another live writer that held them
    elsewhere: list[RunKey] = field(default_factory=list)  # finished or started by another writer meanwhile


def run_grid(
    specs: Sequence[RunSpec],
    store: ResultStore,
    executor: str = "local",
    workers: int = 1,
    resume: bool = False,
    progress: bool = True,
    speed_check_s: float = 0.0,
    retries: int = 1,
) -> GridResult:
    """Run ``specs`` into ``store``. With ``resume`` finished runs are skipped and unfinished ones continue from their
    checkpoints; without it the store must hold none of these runs yet (say --resume, or use a new --results).

    The slice is logged in the store (:mod:`videodrive.bench.slices`); with ``speed_check_s`` > 0 the machine's
    speed is measured for that many seconds before the first run and after the last
    (:func:`~videodrive.bench.machine_speed.measure_machine_speed`) and logged with it.

    Each run is claimed before it trains (:mod:`videodrive.bench.run_claim`): a run another live writer holds, or
    finished meanwhile, is left to it and listed in the result. A run whose worker process died is retried
    ``retries`` times from its last checkpoint. A full or unwritable store raises
    :class:`~videodrive.bench.store.StoreWriteError` and ends the slice."""
    check_retries(retries)
    store.create()
    status = {s.key: store.run(s.key).status()["status"] for s in specs}
    done = [s for s in specs if status[s.key] == "finished"]
    todo = [s for s in specs if status[s.key] != "finished"]
    held = sum(st != "pending" for st in status.values())
    if not resume and held:
        raise ConfigError(f"the result store {store.root} already holds {held} of these runs; "
                          "rerun with --resume to continue it, or give a new --results directory")
    check_finished_runs_match(done, store)
    runner = make_executor(executor, workers)
    runner.retries = retries
    prepare_envs(todo, progress)
    profile = next((s.profile.get("name") for s in specs if s.profile.get("name")), None)
    slice_index = begin_slice(store.root, profile=profile, executor=executor, workers=workers, runs=len(specs),
                              todo=len(todo), revision=git_revision(), reading=_speed_reading(speed_check_s))
    t0 = time.time()
    failed: list[RunKey] = []
    episodes_total = sum(s.episodes for s in specs)
    episodes_done = sum(s.episodes for s in done)
    bar = tqdm(total=len(specs), initial=len(done), unit="run", desc="bench", disable=not progress, file=sys.stderr,
               dynamic_ncols=True)
    ran = 0
    claimed: list[RunKey] = []
    elsewhere: list[RunKey] = []
    runs = runner.run(todo, str(store.root), resume)
    try:
        with bar, closing(runs):  # closed at once when the grid stops: the executor ends its workers
            def status() -> None:
                bar.set_postfix_str(f"running {runner.started()}, failed {len(failed)}, episodes {episodes_done}/{episodes_total}")

            status()
            for spec, result in runs:
                if result == CLAIMED:
                    claimed.append(spec.key)
                elif result == SKIPPED:
                    elsewhere.append(spec.key)
                else:
                    ran += 1
                if result == FAILED:
                    failed.append(spec.key)
                elif result != CLAIMED:
                    episodes_done += spec.episodes
                bar.update(1)
                status()
    except BaseException:  # Ctrl-C and the like: the slice ends here, with what it finished, and no reading
        try:
            end_slice(store.root, slice_index, ran=ran, failed=len(failed), reading=None, interrupted=True)
        except OSError as exc:  # a full disk takes no slice record either; the error that ended the grid is raised
            if exc.errno not in DISK_FAULTS:
                raise
        raise
    seconds = time.time() - t0
    end_slice(store.root, slice_index, ran=ran, failed=len(failed), reading=_speed_reading(speed_check_s))
    return GridResult(ran, len(done), failed, seconds, claimed, elsewhere)


def changed_options(spec: RunSpec, recorded: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """What a finished run's ``config.json`` (``recorded``) records differently from what ``spec`` asks for:
    dotted field → (recorded, asked), over the episodes, the env options the run was given and the profile's
    agent options (not ``device``: where a network runs does not change what it learns). A field the record does
    not hold reads as :data:`~videodrive.bench.compare.ADDED_LATER` says the code read such a record; the fields
    :data:`~videodrive.bench.compare.EXPECTED` to differ between machines (a model's path, the cache directory) are
    not compared."""
    asked = {"episodes": spec.episodes,
             **flatten({"env_config": spec.env_config}),
             **flatten({"agent_config": {k: v for k, v in spec.agent_options.items() if k != "device"}})}
    have = flatten(recorded)
    changed = {}
    for key, value in asked.items():
        if value == {} or any(fnmatch(key, pattern) for pattern in EXPECTED):
            continue
        held = have.get(key, ADDED_LATER.get(key, "(absent)"))
        if _as_recorded(held) != _as_recorded(value):
            changed[key] = (held, value)
    return changed


def _as_recorded(value: Any) -> Any:
    """``value`` as a ``config.json`` holds it (tuples as lists, non-JSON values as their repr)."""
    if isinstance(value, (tuple, list)):
        return [_as_recorded(v) for v in value]
    return value if isinstance(value, (int, float, str, bool, type(None), dict)) else repr(value)


def check_finished_runs_match(finished: Sequence[RunSpec], store: ResultStore) -> None:
    """A :class:`ConfigError` when a finished run of the store was made with other options than its spec asks for
    (a profile changed since the store was made): resuming would keep it as it is, and the store would mix two
    configurations. The line names how many, one run and its first difference, and the fix."""
    stale = [(spec, changes) for spec in finished
             if (changes := changed_options(spec, store.run(spec.key).config()))]
    if stale:
        spec, changes = stale[0]
        key, (held, asked) = next(iter(changes.items()))
        raise ConfigError(
            f"the result store {store.root} holds {len(stale)} finished run(s) made with other options than these "
            f"(e.g. {spec.key}: {key} = {held!r}, asked {asked!r}); give a new --results "
            "directory, or delete those runs and rerun with --resume")


def _speed_reading(seconds: float) -> SpeedReading | None:
    """A machine-speed reading of ``seconds`` (said on stderr), None for 0."""
    if seconds <= 0:
        return None
    reading = measure_machine_speed(seconds)
    print(f"machine speed: {reading}", file=sys.stderr, flush=True)
    return reading
