"""The config key ``steering`` of VideoDrive-v0: whether the angle of an action is a heading in the image (the
paper's, the default) or is read from the lane's direction (``lane``: 90° holds the lane)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.envs import VIDEO_DRIVE_ID, layout, mdp
from videodrive.envs.config import DEFAULT_CONFIG, STEERINGS, make_config
from videodrive.envs.errors import ConfigError

CLIP = "synthetic:curved-day"


def test_the_default_reads_the_angle_in_the_image_and_lane_reads_it_from_the_lane():
    assert DEFAULT_CONFIG["steering"] == make_config()["steering"] == "image" == STEERINGS[0]
    assert mdp.heading_in_image(80.0, 97.0, 10.0, 170.0) == 80.0
    assert mdp.heading_from_lane(90.0, 97.0, 10.0, 170.0) == 97.0
    assert mdp.heading_from_lane(80.0, 97.0, 10.0, 170.0) == 87.0
    assert mdp.heading_from_lane(10.0, 70.0, 10.0, 170.0) == 10.0  # kept within the action's range
    assert mdp.heading_from_lane(170.0, 110.0, 10.0, 170.0) == 170.0


@pytest.mark.parametrize("value", ["road", 1, None])
def test_a_bad_value_names_the_key_and_the_valid_ones(value):
    with pytest.raises(ConfigError, match=r"steering.*image.*lane"):
        make_config({"steering": value})


def test_holding_ninety_degrees_follows_the_lane_only_when_read_from_the_lane(session_cache):
    """On the bends of curved-day, a held 90° keeps x when it is read from the lane (the consistent motion keeps an
    agent heading along the lane) and drifts with the bends when it is a heading in the image, and the lane reward
    then pays full alignment."""
    def drive(steering: str) -> tuple[list[float], list[float]]:
        env = gym.make(VIDEO_DRIVE_ID, video=CLIP, cache_dir=str(session_cache), mode="test", steering=steering)
        _, info = env.reset()
        xs, thetas = [info["x"]], []
        for _ in range(60):
            _, _, terminated, truncated, info = env.step(np.array([3, layout.STRAIGHT_INDEX]))
            xs.append(info["x"])
            thetas.append(info["theta"])
            if terminated or truncated:
                break
        env.close()
        return xs, thetas

    lane_x, lane_theta = drive("lane")
    image_x, image_theta = drive("image")
    assert max(lane_x) - min(lane_x) < 1e-9 and len(set(np.round(lane_theta, 6))) > 1  # θ′ turns with the road
    assert max(image_x) - min(image_x) > 5 and set(image_theta) == {90.0}


def test_the_closed_loop_reads_the_angle_as_the_clip_does():
    """SynthLoop-v0 shares the key: with ``lane`` a held 90° heads along the θ_lane it measures the heading against."""
    env = gym.make("videodrive/SynthLoop-v0", scenario="curved-day", mode="test", steering="lane")
    _, info = env.reset(seed=0)
    references, headings = [info["theta_reference"]], []
    for _ in range(40):
        _, _, terminated, truncated, info = env.step(np.array([3, layout.STRAIGHT_INDEX]))
        headings.append(info["theta"])
        references.append(info["theta_reference"])
        if terminated or truncated:
            break
    env.close()
    assert np.allclose(headings, references[:len(headings)]) and len(set(np.round(headings, 6))) > 1
