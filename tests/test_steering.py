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


def hold_straight(env: gym.Env, steps: int) -> list[dict]:
    """The info of the reset and of each step of ``env`` held at speed 3 and angle 90° (until the episode ends)."""
    _, info = env.reset(seed=0)
    infos = [info]
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(np.array([3, layout.STRAIGHT_INDEX]))
        infos.append(info)
        if terminated or truncated:
            break
    env.close()
    return infos


def test_holding_ninety_degrees_follows_the_lane_only_when_read_from_the_lane(session_cache):
    """On the bends of curved-day, a held 90° keeps x when it is read from the lane (the consistent motion keeps an
    agent heading along the lane) and drifts with the bends when it is a heading in the image."""
    def drive(steering: str) -> tuple[list[float], list[float]]:
        infos = hold_straight(gym.make(VIDEO_DRIVE_ID, video=CLIP, cache_dir=str(session_cache), mode="test",
                                       steering=steering), 60)
        return [i["x"] for i in infos], [i["theta"] for i in infos[1:]]

    lane_x, lane_theta = drive("lane")
    image_x, image_theta = drive("image")
    assert max(lane_x) - min(lane_x) < 1e-9 and len(set(np.round(lane_theta, 6))) > 1  # θ′ turns with the road
    assert max(image_x) - min(image_x) > 5 and set(image_theta) == {90.0}


def test_the_closed_loop_reads_the_angle_as_the_clip_does():
    """SynthLoop-v0 shares the key: with ``lane`` a held 90° heads along the θ_lane it measures the heading against."""
    infos = hold_straight(gym.make("videodrive/SynthLoop-v0", scenario="curved-day", mode="test", steering="lane"), 40)
    headings = [i["theta"] for i in infos[1:]]
    references = [i["theta_reference"] for i in infos[:-1]]  # the θ_lane of the frame each step starts on
    assert np.allclose(headings, references) and len(set(np.round(headings, 6))) > 1
