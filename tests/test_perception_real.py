"""Perception on the real clips, stills and models of ../shared/data (skipped when it is absent).

The caches of the four clips are built once for the module (YOLO-Fastest-320
+ Hough lanes + ground-plane depth, two workers, ≈ 30 s) and shared by the tests.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from videodrive.envs import mdp
from videodrive.envs.perception import build_cache
from videodrive.envs.perception.base import make_backend
from videodrive.envs.perception.evaluate import Models, bend_agreement, near_car_frames, real_config, scenery_shifts
from videodrive.envs.perception.metrics import has_both_sides

pytestmark = pytest.mark.shared
W = 224
CLIPS = ["solidWhiteRight", "desert", "night", "udacity_test_video"]


@pytest.fixture(scope="module")
def models(shared_data) -> Models:
    return Models.find(shared_data)


@pytest.fixture(scope="module")
def built(shared_data, models, tmp_path_factory):
    """Each clip's cache and the cache directory."""
    root = tmp_path_factory.mktemp("real-caches")
    config = real_config(models, "hough")
    return {name: build_cache(shared_data / "videos" / f"{name}.mp4", config, cache_dir=root, workers=2) for name in CLIPS}, root


def cache_of(built, clip):
    return built[0][clip]


@pytest.mark.parametrize("clip", CLIPS)
def test_videodrive_runs_on_every_clip(clip, built, models, shared_data):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    import videodrive.envs  # noqa: F401

    cache = cache_of(built, clip)
    env = gym.make(
        "videodrive/VideoDrive-v0", video=str(shared_data / "videos" / f"{clip}.mp4"), perception=real_config(models, "hough"), cache_dir=built[1]
    )
    assert env.unwrapped.cache.path == cache.path  # the env reads the cache perception built
    gym_check_env(env.unwrapped)
    sb3_check_env(env.unwrapped)
    env.reset(seed=0)
    for _ in range(10):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()


def test_night_finds_both_ego_lines_on_most_frames(built):
    cache = cache_of(built, "night")
    y = float(cache.meta["y_agent"])
    both = np.mean([has_both_sides(cache.lanes(i), y, W) for i in range(cache.n_frames)])
    assert both >= 0.8, f"both ego-lane lines on {both:.1%} of night.mp4's frames"


def test_desert_theta_lane_follows_the_bends(built, shared_data):
    cache = cache_of(built, "desert")
    theta = cache.lane_table(float(cache.meta["y_agent"])).theta
    bends = bend_agreement(theta, scenery_shifts(shared_data / "videos" / "desert.mp4"))
    assert bends["right_bend_frames"] > 100  # the clip is mostly right-hand bends
    assert bends["agree_rate"] >= 0.75, bends
    assert bends["theta_right_bends"] < 85.0 < 90.0 < bends["theta_left_bends"], bends


def test_near_cars_of_the_udacity_clip_are_detected(built):
    near = near_car_frames(cache_of(built, "udacity_test_video"))
    assert near["two"] >= 0.9 * near["frames"], near  # two cars ahead-right in every frame


def test_near_cars_of_the_udacity_stills_are_detected(shared_data, models):
    det = make_backend("objects", {"name": "yolo", "model": str(models.main_detector)}, W)
    for image in sorted((shared_data / "images").glob("*.jpg")):
        found = det.detect(cv2.imread(str(image)))
        cars = found.scores[np.isin(found.classes, [2, 7])]
        assert cars.size and cars.max() >= 0.7, f"{image.name}: {found}"


def test_every_shared_detector_loads(models):
    assert len(models.detectors) == 4
    for path in models.detectors.values():
        make_backend("objects", {"name": "yolo", "model": str(path)}, W)


def test_twinlitenet_finds_the_ego_lines(shared_data, models):
    lanes = make_backend("lanes", {"name": "twinlitenet", "model": str(models.twinlitenet)}, W)
    cap = cv2.VideoCapture(str(shared_data / "videos" / "solidWhiteRight.mp4"))
    ok, frame = cap.read()
    cap.release()
    assert ok and has_both_sides(lanes.find(frame), mdp.agent_row(W, 40), W)
