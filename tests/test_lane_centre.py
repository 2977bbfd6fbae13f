"""The config key ``lane_centre`` of VideoDrive-v0: which lane the reward's centring term pulls the agent to.

``nearest`` (the default, the paper's) centres the agent between the nearest lines left and right of it, with the
fallbacks beyond the outermost lines; ``ego`` centres it between l_lane and r_lane, the edges the off-road rule keeps
it between (``docs/design.md#lane-centre``).
"""

from __future__ import annotations


import gymnasium as gym
import pytest
from helpers.toy import write_toy_clip

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.bench.compare import ADDED_LATER
from videodrive.envs import VIDEO_DRIVE_ID, layout, mdp
from videodrive.envs.config import DEFAULT_CONFIG, make_config

W = 224
LINES = [62.0, 162.0]  # the toy clip's two lines at the agent row


# ------------------------------------------------------------------ the formulas
def test_ego_is_the_middle_of_the_lane_edges():
    assert mdp.ego_lane_centre(62.0, 162.0) == 112.0
    assert mdp.ego_lane_centre(-40.0, 280.0) == 120.0


def test_nearest_centres_an_agent_past_the_outermost_line_on_the_fallback_beyond_it():
    inside = mdp.lane_centre(LINES, 100.0, W)
    past = mdp.lane_centre(LINES, 175.0, W)
    assert inside == mdp.ego_lane_centre(*LINES) == 112.0  # inside the ego lane the two agree
    assert past == pytest.approx((162.0 + mdp.FALLBACK_RIGHT * W) / 2)  # 170.6: a lane between the line and 0.8·w


# ------------------------------------------------------------------ the config rule
def test_the_default_is_nearest_and_old_records_read_as_it():
    assert DEFAULT_CONFIG["lane_centre"] == make_config()["lane_centre"] == "nearest" == mdp.LANE_CENTRES[0]
    assert ADDED_LATER["env_config.lane_centre"] == "nearest"  # a store made before the key compares as nearest


# ------------------------------------------------------------------ in the env
#: From the test's start in the middle (x = 112) right at 10° for 10 frames (5.67 px a frame), then straight: the
#: agent crosses the right line (162) to x ≈ 169 and drives on beside it, its box still over the line.
ACTIONS = [[5, layout.angle_index(10)]] * 2 + [[2, layout.angle_index(90)]] * 10


def play(video, cache, **config):
    env = gym.make(VIDEO_DRIVE_ID, video=str(video), cache_dir=cache, mode="test", **config)
    env.reset(seed=0)
    out = []
    for action in ACTIONS:
        _, r, terminated, truncated, info = env.step(action)
        out.append((r, info))
        if terminated or truncated:
            break
    assert env.unwrapped.config["lane_centre"] == config.get("lane_centre", "nearest")  # what a run records
    env.close()
    return out


def test_the_centring_term_pulls_to_the_lane_centre_named(tmp_path, tmp_cache):
    video = write_toy_clip(tmp_path, tmp_cache)
    nearest, ego = play(video, tmp_cache), play(video, tmp_cache, lane_centre="ego")
    assert [i["x"] for _, i in nearest] == [i["x"] for _, i in ego]  # the key changes the reward, not the motion
    assert max(i["x"] for _, i in ego) > 162.0 and all(i["termination"] != mdp.OFF_ROAD for _, i in ego)
    rw = mdp.RewardWeights()
    for (r_near, i_near), (r_ego, i_ego) in zip(nearest, ego):
        x = i_ego["x"]
        assert i_ego["l_prime"] == 112.0
        assert i_near["l_prime"] == mdp.lane_centre(LINES, x, W)
        # the paper's reward with M = 0: the two differ by β·ν·(|l′_nearest − x| − |l′_ego − x|)/w
        assert r_near - r_ego == pytest.approx(rw.beta * rw.nu * (abs(112.0 - x) - abs(i_near["l_prime"] - x)) / W)
    past = [(r_near, r_ego) for (r_near, i), (r_ego, _) in zip(nearest, ego) if i["x"] > 162.0]
    assert past and all(r_ego < r_near for r_near, r_ego in past)  # past the line, ego pays less for being there
