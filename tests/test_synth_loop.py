"""SynthLoop-v0: the closed loop over the synthetic world (envs/loop/).

Its spaces are VideoDrive-v0's and both env checkers pass; the same seed plays the same episode; the view follows
the agent (the property that tells the closed loop from the open one); the traffic modes differ once the agent
changes lanes; the config refuses what it does not know; the ground truth it reads is the one the synthetic clips
are made of; and the bench plays it like any registered env.
"""

from __future__ import annotations

import copy
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.bench import cli
from videodrive.bench.env_factory import make_env
from videodrive.bench.store import ResultStore
from videodrive.envs import SYNTH_LOOP_ID, layout, mdp, registry, synth
from videodrive.envs.camera import Camera
from videodrive.envs.errors import ConfigError
from videodrive.envs.loop import pose
from videodrive.envs.loop.config import DEFAULT_CONFIG, TRAFFIC_MODES, make_config
from videodrive.envs.loop.env import SynthLoopEnv
from videodrive.envs.synth.clips import clip_world
from videodrive.envs.synth.scenarios import CAMERA, EGO_LANE, LANE_WIDTH_M, SCENARIOS

STRAIGHT = layout.STRAIGHT_INDEX  # θ = 90°
LEFT = layout.angle_index(130.0)  # θ > 90°: the motion formula moves the agent left (x decreases)


def make(**config) -> SynthLoopEnv:
    return gym.make(SYNTH_LOOP_ID, **config).unwrapped


@pytest.fixture(scope="module")
def test_env() -> SynthLoopEnv:
    """SynthLoop-v0 on straight-day in test mode: the fixed initialisation, x in the middle of the road."""
    return make(mode="test")


def play(env: gym.Env, actions, seed: int | None = None):
    """Reset from ``seed`` and step ``actions`` until they or the episode end: [(obs, reward, info)], the reset's first."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, info))
        if terminated or truncated:
            break
    return out


# ------------------------------------------------------------------ spaces and checkers
def test_its_spaces_are_video_drives_at_the_same_config():
    env = make(w=96, f_max=4)
    assert env.action_space == layout.action_space(5) == gym.spaces.MultiDiscrete([5, 17])
    assert env.observation_space == layout.observation_space(96, 96)
    assert registry.layout_differences(env.observation_space, env.action_space) == []
    obs, _ = env.reset(seed=0)
    assert obs["map"].dtype == np.uint8 and obs["map"].shape == (2, 96, 96)
    assert obs["scalars"].dtype == np.float32 and obs["scalars"].shape == (6,)
    assert env.observation_space.contains(obs)


def test_gymnasium_and_sb3_env_checkers_pass():
    env = make(w=64, max_chunks=3)
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(make(w=64, max_chunks=3), warn=True)


def test_it_is_a_builtin_env_name_the_bench_resolves():
    assert registry.resolve("SynthLoop-v0") == SYNTH_LOOP_ID
    assert "SynthLoop-v0" in [e.name for e in registry.entries() if e.refused is None]
    env = make_env("SynthLoop-v0", "test", w=64, max_chunks=2)
    assert env.unwrapped.config["mode"] == "test" and env.unwrapped.config["w"] == 64


# ------------------------------------------------------------------ determinism
def test_the_same_seed_plays_the_same_episode_and_another_seed_another():
    actions = [[3, STRAIGHT], [2, LEFT], [4, 10], [1, 6], [5, STRAIGHT], [3, 9]] * 3
    a, b = make(), make()
    first = play(a, actions, seed=7)
    again = play(a, actions, seed=7)  # the same env, its recorded states now kept
    other_env = play(b, actions, seed=7)  # another env, none kept yet
    for run in (again, other_env):
        assert len(run) == len(first)
        for (o1, r1, i1), (o2, r2, i2) in zip(first, run):
            assert np.array_equal(o1["map"], o2["map"]) and np.array_equal(o1["scalars"], o2["scalars"])
            assert r1 == r2 and i1 == i2
    other_seed = play(a, actions, seed=8)
    assert [i["frame"] for _, _, i in other_seed] != [i["frame"] for _, _, i in first] or not all(
        np.array_equal(o1["map"], o2["map"]) for (o1, _, _), (o2, _, _) in zip(first, other_seed))


def test_a_copy_plays_on_its_own_in_the_same_scene():
    """What a learner playing episodes side by side makes (``copy.deepcopy``): its own world, the scene shared."""
    env = make()
    env.reset(seed=3)
    twin = copy.deepcopy(env)
    assert twin._scene is env._scene and twin._world is not env._world
    for a in [[3, LEFT], [2, STRAIGHT], [4, 12]]:
        o1, r1, te1, tr1, i1 = env.step(a)
        o2, r2, te2, tr2, i2 = twin.step(a)
        assert np.array_equal(o1["map"], o2["map"]) and (r1, te1, tr1, i1) == (r2, te2, tr2, i2)
        if te1 or tr1:
            break


# ------------------------------------------------------------------ the closed loop
def test_holding_the_lane_keeps_the_lanes_in_place(test_env):
    """θ = 90° at a constant speed on straight-day: the lane edges at the agent row stay within a few px."""
    steps = play(test_env, [[3, STRAIGHT]] * 30)
    assert len(steps) == 31 and steps[-1][2]["termination"] is None
    left = np.array([i["l_lane"] for _, _, i in steps])
    right = np.array([i["r_lane"] for _, _, i in steps])
    assert np.abs(np.diff(left)).max() < 3.0 and np.abs(np.diff(right)).max() < 3.0
    assert len({i["x"] for _, _, i in steps}) == 1  # the agent keeps its place in the image: the camera moves with it


def test_drifting_left_moves_the_lanes_right_and_the_agent_towards_the_left_edge(test_env):
    """θ > 90° moves the agent left (mdp.move_consistent): the camera goes with it, so the lanes move right in the
    map and the agent's x nears l_lane — where the open loop would move x and leave the lanes where they are."""
    steps = play(test_env, [[3, LEFT]] * 8)
    infos = [i for _, _, i in steps]
    assert mdp.move_consistent(100.0, 3, 130.0, 90.0) < 100.0
    left = np.array([i["l_lane"] for i in infos])
    right = np.array([i["r_lane"] for i in infos])
    assert np.all(np.diff(left) > 1.0) and np.all(np.diff(right) > 1.0)  # each step moves them right
    gap = np.array([i["x"] - i["l_lane"] for i in infos])
    assert np.all(np.diff(gap) < -1.0)
    assert infos[-1]["x_cam"] < infos[0]["x_cam"] - 1.0  # the camera went left, in metres
    maps = [o["map"][0] for o, _, _ in steps]  # the inverse depth of a car or the road moves too
    assert not np.array_equal(maps[0], maps[-1])


def test_driving_off_the_road_ends_the_episode_off_road():
    steps = play(make(mode="test"), [[3, layout.N_ANGLES - 1]] * 40)  # θ = 170°: hard left
    assert steps[-1][2]["termination"] == mdp.OFF_ROAD and len(steps) < 40
    # the paper's edges split at the image centre: an agent in its middle never has its whole box past an edge
    raw = play(make(mode="test", lane_edges="raw"), [[3, layout.N_ANGLES - 1]] * 20)
    assert raw[-1][2]["termination"] is None and len(raw) == 21


def test_the_lane_edges_are_the_lines_of_the_lane_the_episode_started_in():
    """lane_edges="lane" (the default): l_lane and r_lane are where the start lane's two lines cross the agent row,
    the same lines the rendered lanes show; leaving that lane for the next ends the episode off the road, which
    lane_edges="road" (the carriageway) allows."""
    env = make(mode="test")
    assert env.config["lane_edges"] == "lane"
    _, info = env.reset()
    xs = env._view.xs
    assert min(abs(x - info["l_lane"]) for x in xs) < 0.5 and min(abs(x - info["r_lane"]) for x in xs) < 0.5
    assert info["l_lane"] < info["x"] < info["r_lane"] and 40 < info["r_lane"] - info["l_lane"] < 120
    steps = change_lane_left(make(mode="test"), 40)
    assert steps[-1][1]["termination"] == mdp.OFF_ROAD and len(steps) < 12
    assert steps[-1][1]["x_cam"] < -LANE_WIDTH_M / 2  # it had left the start lane
    road = change_lane_left(make(mode="test", lane_edges="road"), 40)
    assert len(road) == 41 and road[-1][1]["termination"] is None


def held_heading(angle: float, steps: int, **config) -> list[float]:
    """x_cam after each of ``steps`` steps at speed 3 holding θ′ = ``angle`` on straight-day's test episode, until
    it ends."""
    env = make(mode="test", **config)
    env.reset()
    out = []
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step([3, layout.angle_index(angle)])
        out.append(info["x_cam"])
        if terminated or truncated:
            break
    return out


def test_a_heading_along_the_road_keeps_its_place_and_one_off_it_leaves_the_lane():
    """heading_reference="road" (the default): θ′ is measured against the road's direction, so 90° on a straight
    road keeps the lateral place and 100° drifts steadily left until the box leaves the start lane; measured against
    the view's own θ_lane ("view") the lanes lean as the camera drifts, and the same 100° settles about a metre left."""
    along = held_heading(90.0, 200)
    assert len(along) == 200 and max(abs(v) for v in along) < 0.3
    off = held_heading(100.0, 200)
    assert len(off) < 150 and off[-1] < -LANE_WIDTH_M / 2 and np.all(np.diff(off) < 0)
    view = held_heading(100.0, 200, heading_reference="view")
    assert len(view) == 200 and -LANE_WIDTH_M / 2 < view[-1] < -0.5
    assert abs(view[-1] - view[-20]) < 0.05  # settled


def test_the_motion_formulas_pixels_become_metres_through_the_camera_at_the_agent_row():
    w, y = 224, mdp.agent_row(224, 40.0)
    mpp = pose.metres_per_pixel(CAMERA, w, y)
    z = float(CAMERA.ground_depth(np.array([y * CAMERA.height / w]))[0])  # the road's depth at the agent row
    u0, _ = CAMERA.project(np.array([0.0]), np.array([z]))
    u1, _ = CAMERA.project(np.array([1.0]), np.array([z]))
    pixels_per_metre = float(u1[0] - u0[0]) * w / CAMERA.width
    assert mpp == pytest.approx(1.0 / pixels_per_metre, rel=1e-9)
    assert pose.metres_per_pixel(Camera(mount_height_m=2.0), w, y) != pytest.approx(mpp)
    with pytest.raises(ValueError, match="horizon"):
        pose.metres_per_pixel(CAMERA, w, 10.0)
    assert pose.occupied_lanes(0.0, 1.85) == (EGO_LANE, EGO_LANE)
    assert pose.occupied_lanes(-LANE_WIDTH_M / 2, 1.85) == (EGO_LANE - 1, EGO_LANE)
    assert pose.occupied_lanes(-30.0, 1.85) == (0, 0)


def test_road_extremes_keep_the_outermost_lane_where_one_side_has_none():
    assert mdp.road_extremes([30.0, 80.0, 150.0, 200.0], 224) == mdp.lane_extremes([30.0, 80.0, 150.0, 200.0], 224)
    assert mdp.road_extremes([150.0, 200.0], 224) == (150.0, 200.0)
    assert mdp.lane_extremes([150.0, 200.0], 224) == (pytest.approx(0.2 * 224), 200.0)
    assert mdp.road_extremes([], 224) == mdp.lane_extremes([], 224)


# ------------------------------------------------------------------ the world and its traffic
def test_the_first_frame_is_the_clips_first_frame():
    """At the reset the camera is where the scenario's clip puts it, so the observation is the clip's ground truth."""
    env = make(mode="test", w=96)
    obs, info = env.reset()
    _, truth, _ = next(synth.iter_clip("straight-day", frames=1, w=96))
    assert np.array_equal(obs["map"], truth.perception().maps())
    assert info["frame"] == 0 and info["clip"] == "synthetic:straight-day"


def test_the_ground_truth_needs_no_drawing():
    sc = SCENARIOS["curved-day"]
    world, renderer = clip_world(sc, 30, 0, sc.traffic, 96)
    for i in range(30):
        rf = world.road_frame()
        _, drawn = renderer.render(rf, world.s_cam, world.vehicles, i)
        alone = renderer.truth(rf, world.s_cam, world.vehicles)
        for key in ("boxes", "classes", "ids", "distances", "inv_depth", "seg"):
            assert np.array_equal(getattr(drawn, key), getattr(alone, key)), key
        assert all(np.array_equal(a, b) for a, b in zip(drawn.lanes, alone.lanes)) and drawn.lane_kinds == alone.lane_kinds
        world.step()


def change_lane_left(env: SynthLoopEnv, steps: int):
    """Steer hard left for 3 steps (into the left lane), then along the road (θ′ = the θ_lane it is measured
    against): [(obs, info)]."""
    obs, info = env.reset()
    out = [(obs, info)]
    for k in range(steps):
        angle = layout.N_ANGLES - 1 if k < 3 else layout.angle_index(info["theta_reference"])
        obs, _, terminated, truncated, info = env.step([3, angle])
        out.append((obs, info))
        if terminated or truncated:
            break
    return out


def test_the_traffic_reacts_to_the_ego_car_in_another_lane_and_replays_otherwise():
    """Holding the ego lane, both modes play the clip's traffic; in the left lane the reacting traffic follows the
    ego car, and the ego car the car ahead there, so the episodes part."""
    hold = [[3, STRAIGHT]] * 20
    react, replay = play(make(mode="test", traffic="react"), hold), play(make(mode="test", traffic="replay"), hold)
    assert all(np.array_equal(a["map"], b["map"]) for (a, _, _), (b, _, _) in zip(react, replay))
    # lane_edges="road": only leaving the carriageway ends the episode, so the agent may change lanes
    react, replay = change_lane_left(make(mode="test", traffic="react", lane_edges="road"), 40), change_lane_left(
        make(mode="test", traffic="replay", lane_edges="road"), 40)
    assert len(react) == len(replay) == 41
    assert all(i["x_cam"] < -LANE_WIDTH_M / 2 for _, i in react[5:])  # in the left lane from the 5th step on
    # the same steering (θ_lane differs by a hair where the road bends), in another world
    assert [i["x_cam"] for _, i in react] == pytest.approx([i["x_cam"] for _, i in replay], abs=0.05)
    assert not all(np.array_equal(a["map"], b["map"]) for (a, _), (b, _) in zip(react, replay))


# ------------------------------------------------------------------ config
@pytest.mark.parametrize("value", ["reacts", "Replay", "", None, 1])
def test_an_unknown_traffic_mode_is_refused_naming_the_valid_ones(value):
    message = f"config traffic={value!r} is invalid: it must be one of ['react', 'replay']"
    assert list(TRAFFIC_MODES) == ["react", "replay"]
    with pytest.raises(ConfigError, match=f"^{re.escape(message)}$"):
        make_config({"traffic": value})
    with pytest.raises(ConfigError, match=re.escape(message)):
        gym.make(SYNTH_LOOP_ID, traffic=value)


def test_unknown_keys_and_video_drives_bad_values_are_refused():
    with pytest.raises(ConfigError, match=r"unknown SynthLoop-v0 config key\(s\) \['video'\]"):
        make_config({"video": "synthetic:straight-day"})
    with pytest.raises(ConfigError, match=re.escape("config scenario='desert' is invalid: it must be one of")):
        make_config({"scenario": "desert"})
    with pytest.raises(ConfigError, match=re.escape("config reward='nope' is invalid")):
        make_config({"reward": "nope"})
    assert make_config() == DEFAULT_CONFIG


# ------------------------------------------------------------------ the bench
def test_the_bench_plays_it_like_any_registered_env(tmp_path):
    results, reports = tmp_path / "results", tmp_path / "reports"
    code = cli.main(["bench", "--profile", "smoke", "--envs", "SynthLoop-v0", "--agents", "random", "intelligent",
                     "--seeds", "1", "--episodes", "2", "--results", str(results), "--reports", str(reports), "--no-progress"])
    assert code == 0
    runs = ResultStore(results).runs()
    assert sorted(r.key.agent for r in runs) == ["intelligent", "random"]
    for run in runs:
        config = run.config()
        assert config["env_spec"] == "SynthLoop-v0" and config["env_config"]["traffic"] == "react"
        assert config["env_config"]["mode"] == "train"
    table = (reports / "driving_test.md").read_text()
    assert "| SynthLoop |" in table and "frames/step" in table
