"""One VideoDrive-v0 env over several clips (issue 17): sampling, splits, cache reuse and bad input."""

from __future__ import annotations

import copy
import warnings
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import videodrive.envs  # noqa: F401
from videodrive.envs import VIDEO_DRIVE_ID, collection, sources
from videodrive.envs.errors import ConfigError, VideoError, VideoNotFoundError
from videodrive.envs.perception import PerceptionWarning
from helpers.perception_clips import write_road
from helpers.toy import write_toy_clip

#: Three toy clips of different lengths; with chunk_size 20 they have 10, 5 and 3 chunks.
LENGTHS = {"a": 200, "b": 100, "c": 60}
SIZE = 20


@pytest.fixture
def clips(tmp_path: Path, tmp_cache: Path) -> tuple[Path, Path]:
    """A folder holding the three toy clips (each with its cache in ``tmp_cache``), and the cache dir."""
    folder = tmp_path / "clips"
    folder.mkdir()
    for name, n in LENGTHS.items():
        write_toy_clip(folder, tmp_cache, n_frames=n, name=name)
    (folder / "notes.txt").write_text("not a video")
    return folder, tmp_cache


def make(video, cache_dir, **config) -> gym.Env:
    return gym.make(VIDEO_DRIVE_ID, video=video, cache_dir=cache_dir, chunk_size=SIZE, chunk_stride=SIZE, **config)


def no_perception(monkeypatch) -> None:
    """Make any perception run fail the test (open_source builds a cache only through build_cache)."""

    def fail(video, *args, **kwargs):
        raise AssertionError(f"perception ran on {video}")

    monkeypatch.setattr(sources, "build_cache", fail)


# ------------------------------------------------------------------ the collection
def test_a_folder_and_a_list_make_the_same_collection(clips):
    folder, cache = clips
    by_folder = make(str(folder), cache).unwrapped
    by_list = make([str(folder / f"{n}.mp4") for n in LENGTHS], cache).unwrapped
    assert by_folder.clip_names == by_list.clip_names == list(LENGTHS)
    assert by_folder.chunks == by_list.chunks and len(by_folder.chunks) == 10 + 5 + 3
    assert by_folder.train_chunks == by_list.train_chunks


def test_the_collection_passes_gymnasium_and_sb3_check_env(clips):
    env = make(str(clips[0]), clips[1])
    gym_check_env(env.unwrapped)
    sb3_check_env(env.unwrapped)


def test_chunks_are_each_clips_own_and_split_as_a_single_clip_env_splits_them(clips):
    folder, cache = clips
    env = make(str(folder), cache).unwrapped
    for c, name in enumerate(LENGTHS):
        single = make(str(folder / f"{name}.mp4"), cache).unwrapped
        own = env._index.of_clip(c)
        assert [env.chunks[k] for k in own] == single.chunks
        assert [own.index(k) for k in env.train_chunks if k in own] == single.train_chunks
        assert [own.index(k) for k in env.test_chunks if k in own] == single.test_chunks


def test_a_one_clip_list_plays_the_same_episodes_as_the_single_clip_env(clips):
    folder, cache = clips
    video = str(folder / "a.mp4")

    def trajectory(env: gym.Env) -> list:
        rng = np.random.default_rng(3)
        out = [env.reset(seed=11)[1]["frame"]]
        for a in rng.integers([0, 0], [6, 17], size=(300, 2)):
            obs, r, te, tr, info = env.step(a)
            out.append((info["frame"], round(info["x"], 9), round(r, 9), info["chunk"]))
            if te or tr:
                out.append(env.reset()[1]["frame"])
        return out

    assert trajectory(make([video], cache)) == trajectory(make(video, cache))


def assert_visits_in_proportion(env: gym.Env, steps: int = 10_000) -> None:
    """Over ``steps`` random steps, each clip starts a share of the episodes within 20 % of its share of the
    training chunks, and no frame lies past its clip's end."""
    u = env.unwrapped
    train_of = Counter(u.clip_names[u.chunk_clip[k]] for k in u.train_chunks)
    frames = {name: t.cache.n_frames for name, t in zip(u.clip_names, u._clips)}
    visits: Counter[str] = Counter()
    _, info = env.reset(seed=0)
    visits[info["clip"]] += 1
    rng = np.random.default_rng(0)
    for a in rng.integers([0, 0], [6, 17], size=(steps, 2)):
        _, _, te, tr, info = env.step(a)
        assert info["frame"] < frames[info["clip"]]
        if te or tr:
            _, info = env.reset()
            visits[info["clip"]] += 1
    episodes = sum(visits.values())
    for name in u.clip_names:
        expected = episodes * train_of[name] / len(u.train_chunks)
        assert abs(visits[name] - expected) <= 0.2 * expected, (name, visits, expected)


def test_training_resets_visit_every_clip_in_proportion_to_its_chunks(clips):
    assert_visits_in_proportion(make(str(clips[0]), clips[1]))


def test_clip_weights_draw_a_clip_by_weight_then_one_of_its_chunks(clips):
    env = make(str(clips[0]), clips[1], clip_weights={"a": 0, "b": 3}).unwrapped  # c weighs 1
    rng = np.random.default_rng(0)
    draws = [collection.draw_train_chunk(rng, env._index, env._clip_p) for _ in range(8000)]
    clips_drawn = Counter(env.clip_names[env._index.clip_of[k]] for k in draws)
    assert clips_drawn["a"] == 0
    assert clips_drawn["b"] / len(draws) == pytest.approx(0.75, abs=0.02)
    assert set(draws) <= set(env.train_chunks)
    assert {k for k in draws if env._index.clip_of[k] == 1} == {k for k in env.train_chunks if env._index.clip_of[k] == 1}


def test_split_by_clip_holds_whole_clips_out_and_test_mode_plays_them_whole(clips):
    folder, cache = clips
    train = make(str(folder), cache, split="clip", test_clips=["c", "b.mp4"]).unwrapped
    assert {train._index.clip_of[k] for k in train.train_chunks} == {0}
    assert {train._index.clip_of[k] for k in train.test_chunks} == {1, 2}
    for _ in range(50):
        assert train.reset()[1]["clip"] == "a"

    test = make(str(folder), cache, split="clip", test_clips=["c", "b"], mode="test").unwrapped
    assert test.test_clips == ["c", "b"]
    _, info = test.reset()
    assert (info["clip"], info["frame"], info["chunk"], info["theta"]) == ("c", 0, None, 90.0)
    assert info["x"] == pytest.approx(0.5 * (info["l_lane"] + info["r_lane"]))
    done, info = False, None
    while not done:
        _, _, te, tr, info = test.step([5, 8])
        done = te or tr
    assert (info["frame"], info["termination"]) == (LENGTHS["c"] - 1, "end_of_chunk")
    _, info = test.reset(options={"clip": "b"})
    assert (info["clip"], info["frame"], test.n_frames) == ("b", 0, LENGTHS["b"])


def test_a_copy_shares_the_caches_and_plays_its_own_episodes(clips):
    env = make(str(clips[0]), clips[1]).unwrapped
    env.reset(options={"clip": "a"})
    twin = copy.deepcopy(env)
    assert all(a.cache is b.cache for a, b in zip(env._clips, twin._clips))
    _, info = twin.reset(options={"clip": "b"})
    assert info["clip"] == "b" and twin.cache is env._clips[1].cache
    assert env.step([1, 8])[4]["clip"] == "a" and env.cache is env._clips[0].cache


# ------------------------------------------------------------------ caches: built once, shared
def test_a_cache_made_by_perceive_is_reused_and_a_second_build_perceives_nothing(tmp_path, tmp_cache, monkeypatch):
    from videodrive.bench import cli

    folder = tmp_path / "clips"
    folder.mkdir()
    road = write_road(folder / "road.mp4", n=24)
    write_toy_clip(folder, tmp_cache, n_frames=40, name="toy")
    assert cli.main(["perceive", str(road), "--w", "224", "--cache-dir", str(tmp_cache), "--no-progress", "--workers", "1"]) == 0
    perceived = sorted(p.name for p in tmp_cache.iterdir())
    no_perception(monkeypatch)
    first = make(str(folder), tmp_cache).unwrapped
    second = make(str(folder), tmp_cache).unwrapped
    assert sorted(p.name for p in tmp_cache.iterdir()) == perceived
    single = gym.make(VIDEO_DRIVE_ID, video=str(road), cache_dir=tmp_cache).unwrapped
    assert first._clips[0].cache.path == second._clips[0].cache.path == single.cache.path


def test_a_clip_without_a_cache_is_perceived_once(tmp_path, tmp_cache, monkeypatch):
    folder = tmp_path / "clips"
    folder.mkdir()
    write_road(folder / "road.mp4", n=24)
    write_toy_clip(folder, tmp_cache, n_frames=40, name="toy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PerceptionWarning)
        make(str(folder), tmp_cache)
    no_perception(monkeypatch)
    env = make(str(folder), tmp_cache).unwrapped
    assert env.clip_names == ["road", "toy"]


def test_one_progress_bar_over_the_clips_that_are_perceived(tmp_path, tmp_cache, capsys):
    """Two clips without a cache and one with: one bar, over the two clips' frames, advanced by both; a second
    build (every cache there) shows none."""
    folder = tmp_path / "clips"
    folder.mkdir()
    write_road(folder / "road.mp4", n=12)
    write_road(folder / "road2.mp4", n=8)
    write_toy_clip(folder, tmp_cache, n_frames=40, name="toy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PerceptionWarning)
        make(str(folder), tmp_cache)
    err = capsys.readouterr().err
    assert err.count("perceive 2 of 3 clips") >= 1 and "20/20" in err, err
    assert "perceive road.mp4" not in err and "perceive road2.mp4" not in err  # no bar of each clip's own
    make(str(folder), tmp_cache)
    assert "perceive" not in capsys.readouterr().err


# ------------------------------------------------------------------ bad input, before any perception
def test_a_folder_with_no_video(tmp_path, tmp_cache, monkeypatch):
    (tmp_path / "readme.txt").write_text("x")
    no_perception(monkeypatch)
    with pytest.raises(VideoNotFoundError, match=f"folder {tmp_path} holds no video"):
        make(str(tmp_path), tmp_cache)


def test_a_list_naming_a_missing_file(clips, monkeypatch):
    folder, cache = clips
    write_road(folder / "uncached.mp4", n=10)
    no_perception(monkeypatch)
    with pytest.raises(VideoNotFoundError, match="nope.mp4 in the collection does not exist"):
        make([str(folder / "uncached.mp4"), str(folder / "a.mp4"), str(folder / "nope.mp4")], cache)


@pytest.mark.parametrize("damage", ["garbage", "truncated"])
def test_a_corrupt_clip_among_good_ones(clips, monkeypatch, damage):
    folder, cache = clips
    write_road(folder / "uncached.mp4", n=10)  # a good clip with no cache, before the bad one: not perceived
    bad = folder / "z_bad.mp4"
    if damage == "garbage":
        bad.write_bytes(b"\x00not a video\x00" * 100)
    else:
        good = (folder / "a.mp4").read_bytes()
        bad.write_bytes(good[: len(good) // 2])
    no_perception(monkeypatch)
    with pytest.raises(VideoError, match="z_bad.mp4"):
        make(str(folder), cache)


def test_test_clips_naming_a_clip_not_in_the_collection(clips, monkeypatch):
    no_perception(monkeypatch)
    with pytest.raises(ConfigError, match=r"test_clips names 'rainy'.*its clips are \['a', 'b', 'c'\]"):
        make(str(clips[0]), clips[1], split="clip", test_clips=["rainy"])


@pytest.mark.parametrize(
    "config, match",
    [
        ({"split": "clip", "test_clips": ["a", "b", "c"]}, "leaves no training chunk"),
        ({"split": "clip", "test_clips": ["a"], "clip_weights": {"b": 0, "c": 0}}, "clip_weights=.*leaves no training chunk"),
        ({"clip_weights": {"a": 0, "b": 0, "c": 0}}, "clip_weights=.*leaves no training chunk"),
        ({"clip_weights": {"x": 1}}, "clip_weights names 'x'"),
        ({"split": "clip"}, "split='clip' needs test_clips"),
        ({"test_clips": ["a"]}, "test_clips is only read with split='clip'"),
        ({"split": "clips"}, "split='clips' is invalid"),
        ({"clip_weights": {"a": -1}}, "clip_weights=.* is invalid"),
        ({"split": "clip", "test_clips": []}, "test_clips=\\[\\] is invalid"),
    ],
)
def test_bad_collection_config(clips, monkeypatch, config, match):
    no_perception(monkeypatch)
    with pytest.raises(ConfigError, match=match):
        make(str(clips[0]), clips[1], **config)


def test_two_clips_with_one_name(clips, tmp_path, monkeypatch):
    other = tmp_path / "other"
    other.mkdir()
    write_road(other / "a.mp4", n=10)
    no_perception(monkeypatch)
    with pytest.raises(ConfigError, match="two clips in the collection have the name 'a'"):
        make([str(clips[0] / "a.mp4"), str(other / "a.mp4")], clips[1])


# ------------------------------------------------------------------ the built-in synthetic clips
@pytest.mark.slow
def test_the_three_synthetic_clips_as_one_env_pass_check_env(session_cache):
    from videodrive.envs.synth import SCENARIOS

    env = gym.make(VIDEO_DRIVE_ID, video=[f"synthetic:{s}" for s in SCENARIOS], cache_dir=session_cache, w=64)
    gym_check_env(env.unwrapped)
    sb3_check_env(env.unwrapped)
    assert env.unwrapped.clip_names == [f"synthetic:{s}" for s in SCENARIOS]


def test_render_draws_the_clip_being_played(clips):
    env = gym.make(VIDEO_DRIVE_ID, video=str(clips[0]), cache_dir=clips[1], render_mode="rgb_array").unwrapped
    env.reset(options={"clip": "a"})
    first = env.render()
    env.reset(options={"clip": "b"})
    second = env.render()
    assert first.shape == second.shape and env._renderer.cache is env._clips[1].cache


@pytest.mark.slow
@pytest.mark.shared
def test_the_seven_shared_clips_as_one_env(shared_data, session_cache):
    """Perceives every shared clip that has no cache yet in ``session_cache`` (minutes each on a loaded machine)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PerceptionWarning)
        env = gym.make(VIDEO_DRIVE_ID, video=str(shared_data / "videos"), cache_dir=session_cache)
    assert len(env.unwrapped.clip_names) == 7
    gym_check_env(env.unwrapped)
    sb3_check_env(env.unwrapped)
    assert_visits_in_proportion(env)
