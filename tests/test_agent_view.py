"""The config key ``view`` of VideoDrive-v0: whose view the observation, the reward and the ending read.

``recorded`` (the default, the paper's) is the recorded camera's and plays what it always played; ``agent``
re-projects each frame to the recorded camera moved across the road with the agent (envs/agent_view.py), so that,
as in SynthLoop-v0, the agent's box keeps its place in the image and drifting left moves the lanes right.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from helpers.toy import write_toy_clip

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.bench.compare import ADDED_LATER
from videodrive.envs import VIDEO_DRIVE_ID, layout, mdp, view
from videodrive.envs.agent_view import clip_camera
from videodrive.envs.config import DEFAULT_CONFIG, VIEWS, make_config
from videodrive.envs.synth.scenarios import CAMERA

STRAIGHT = layout.STRAIGHT_INDEX
LEFT = layout.angle_index(130.0)  # θ > 90°: the motion formula moves the agent left (x decreases)
SYNTHETIC = "synthetic:straight-day"


def make(cache, video=SYNTHETIC, **config):
    return gym.make(VIDEO_DRIVE_ID, video=str(video), cache_dir=str(cache), **config)


def play(env, actions, seed=None):
    """Reset from ``seed`` and step ``actions`` until they or the episode end: [(obs, reward, info)]."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, info))
        if terminated or truncated:
            break
    return out


def test_the_default_is_recorded_and_old_records_read_as_it():
    assert DEFAULT_CONFIG["view"] == make_config()["view"] == "recorded" == VIEWS[0]
    assert ADDED_LATER["env_config.view"] == "recorded"


def test_recorded_plays_the_same_episode_bytes_as_without_the_key(session_cache):
    actions = [[3, STRAIGHT], [5, LEFT], [0, LEFT], [2, layout.angle_index(60.0)]] * 6
    for mode, seed in (("test", None), ("train", 3)):
        without = play(make(session_cache, mode=mode), actions, seed)
        given = play(make(session_cache, mode=mode, view="recorded"), actions, seed)
        assert len(without) == len(given)
        for (o1, r1, i1), (o2, r2, i2) in zip(without, given):
            assert o1["map"].tobytes() == o2["map"].tobytes() and o1["scalars"].tobytes() == o2["scalars"].tobytes()
            assert r1 == r2 and i1 == i2 and "x_cam" not in i1


def test_the_agent_view_starts_as_the_recorded_one(session_cache):
    recorded = play(make(session_cache, mode="test"), [])[0]
    agent = play(make(session_cache, mode="test", view="agent"), [])[0]
    assert np.array_equal(recorded[0]["map"], agent[0]["map"]) and np.array_equal(recorded[0]["scalars"], agent[0]["scalars"])
    assert agent[2]["x_cam"] == 0.0 and agent[2]["theta_reference"] == recorded[2]["theta_lane"]
    assert {k: v for k, v in agent[2].items() if k not in ("x_cam", "theta_reference")} == recorded[2]


def test_drifting_left_moves_the_lanes_right_and_the_agent_keeps_its_place(session_cache):
    """θ > 90° moves the agent left: in the agent's view the camera goes with it, so the lanes move right in the
    observation and the agent's x nears l_lane while its x stays x0 (as SynthLoop-v0's does)."""
    env = make(session_cache, mode="test", view="agent")
    steps = play(env, [[3, LEFT]] * 8)
    infos = [i for _, _, i in steps]
    left = np.array([i["l_lane"] for i in infos])
    right = np.array([i["r_lane"] for i in infos])
    assert np.all(np.diff(left) > 1.0) and np.all(np.diff(right) > 1.0)  # each step moves them right
    assert len({i["x"] for i in infos}) == 1  # the box keeps its place: x0
    assert len({o["scalars"][0] for o, _, _ in steps}) == 1
    assert np.all(np.diff([i["x_cam"] for i in infos]) < 0)  # the camera went left, in metres
    maps = [o["map"] for o, _, _ in steps]
    assert not np.array_equal(maps[0][0], maps[-1][0])
    # moving left reveals a strip of road at the left of the frame the recorded camera did not see: unknown there
    # (the sky, infinitely far, does not move)
    assert (maps[-1][1][-60:, :3] == view.UNKNOWN_SEG).all() and not (maps[0][1] == view.UNKNOWN_SEG).any()
    assert not (maps[-1][1][:20] == view.UNKNOWN_SEG).any()
    # in the recorded view the same actions move x and leave the lanes where the recording has them
    recorded = [i for _, _, i in play(make(session_cache, mode="test"), [[3, LEFT]] * 8)]
    assert recorded[-1]["x"] < recorded[0]["x"] - 1.0
    assert abs(recorded[-1]["l_lane"] - recorded[0]["l_lane"]) < 1.0


def test_the_edges_are_the_recorded_lines_moved_by_the_agents_pixels(session_cache):
    """At the agent row the road moves by exactly −(x − x0): l_lane and r_lane are the recorded frame's moved so,
    and the agent ends off the road where its box in the recorded frame would."""
    env = make(session_cache, mode="test", view="agent")
    u = env.unwrapped
    for _, _, info in play(env, [[3, layout.N_ANGLES - 1]] * 40):  # θ = 170°: hard left
        moved = info["x_cam"] / u._clip_view.metres_per_pixel  # x − x0, pixels
        assert info["l_lane"] == pytest.approx(u._left[info["frame"]] - moved)
        assert info["r_lane"] == pytest.approx(u._right[info["frame"]] - moved)
    assert info["termination"] == mdp.OFF_ROAD


def test_the_agent_view_passes_the_env_checker_and_plays_a_clip_that_is_not_synthetic(tmp_path, tmp_cache, session_cache):
    check_env(make(session_cache, view="agent").unwrapped, skip_render_check=True)
    video = write_toy_clip(tmp_path, tmp_cache, n_frames=20, boxes=lambda i: [(100.0, 150.0, 130.0, 180.0)])
    env = make(tmp_cache, video, mode="test", view="agent")
    steps = play(env, [[2, LEFT]] * 5)
    assert steps[-1][2]["l_lane"] > 62.0 + 1.0  # the toy's lines (x = 62, 162) moved right
    cam = clip_camera(env.unwrapped.cache.meta, 224)  # no ground-plane config: the backend's default camera
    assert (cam.camera.width, cam.camera.height, cam.camera.horizon, cam.camera.mount_height_m) == (224, 224, 0.5, 1.4)
    assert clip_camera(make(session_cache).unwrapped.cache.meta, 224).camera == CAMERA  # a synthetic clip's own


def test_the_heading_is_measured_against_the_road_so_the_agent_drives_where_it_would_in_the_recording(session_cache):
    """The motion formula and the lane reward read θ′ against the recorded frame's θ_lane (the road's direction),
    not the view's leaning lanes: the same actions take the agent to the same place x in the recorded frame in
    either view, while the observation shows the moved view's θ_lane."""
    actions = [[3, LEFT]] * 6 + [[2, layout.angle_index(70.0)]] * 6
    agent = make(session_cache, mode="test", view="agent")
    u = agent.unwrapped
    moved = play(agent, actions)
    recorded = play(make(session_cache, mode="test"), actions)
    assert len(moved) == len(recorded)
    for (_, _, a), (_, _, r) in zip(moved, recorded):
        assert a["frame"] == r["frame"] and a["theta_reference"] == r["theta_lane"]
        assert a["x"] + a["x_cam"] / u._clip_view.metres_per_pixel == pytest.approx(r["x"])
    assert any(abs(a["theta_lane"] - r["theta_lane"]) > 0.5 for (_, _, a), (_, _, r) in zip(moved, recorded))


def test_render_draws_either_view_and_the_agents_one_follows_the_agent(session_cache):
    """``render_view``: at the reset both views show the same picture below the text; after drifting left the
    agent's view shows, at its bottom left, what the recorded camera never saw; ``render``
    draws the env's own view; a name that is not a view is refused naming the valid ones."""
    from videodrive.envs.config import ConfigError
    from videodrive.envs.render import UNSEEN_COLOUR

    env = gym.make(VIDEO_DRIVE_ID, video=SYNTHETIC, cache_dir=str(session_cache), mode="test", render_mode="rgb_array")
    env.reset()
    u = env.unwrapped
    band = 96  # rows of the two text lines (scale 3)
    recorded, agent = u.render_view("recorded"), u.render_view("agent")
    assert recorded.shape == agent.shape and np.array_equal(recorded[band:], agent[band:])
    assert np.array_equal(env.render(), recorded)
    for _ in range(8):
        env.step(np.array([3, LEFT]))
    assert u._x < u._x0 - 5
    recorded, agent = u.render_view("recorded"), u.render_view("agent")
    unseen = np.all(agent == np.array(UNSEEN_COLOUR, np.uint8), axis=-1)
    # Moved left, the camera sees the road move right: at the bottom, nearest, the left edge is what the recorded
    # camera never saw, by more than the agent's own pixels there (3 drawn pixels each).
    assert unseen[-20:, : int(3 * (u._x0 - u._x))].all()
    assert not np.all(recorded == np.array(UNSEEN_COLOUR, np.uint8), axis=-1).any()
    assert not np.array_equal(recorded[band:], agent[band:])
    agent_env = gym.make(VIDEO_DRIVE_ID, video=SYNTHETIC, cache_dir=str(session_cache), mode="test",
                         render_mode="rgb_array", view="agent")
    agent_env.reset()
    for _ in range(8):
        agent_env.step(np.array([3, LEFT]))
    assert np.array_equal(agent_env.render(), agent)  # the agent-view env draws its own view: the same picture
    with pytest.raises(ConfigError, match="recorded"):
        u.render_view("bird")
