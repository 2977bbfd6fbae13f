"""The highway-env adapters TorcsOval-v0 and HighwayMeta-v0: spaces, conventions, reward, episode end, agents."""

from __future__ import annotations

import hashlib
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

import videodrive  # noqa: F401  (registers every env)
from videodrive.agents import make_agent
from videodrive.envs.episode import play_episode
from videodrive.envs import layout
from videodrive.envs.errors import ActionError, ConfigError, ResetNeeded
from videodrive.envs.highway import HIGHWAY_META_ID, TORCS_OVAL_ID, geometry
from videodrive.envs.highway.birdseye import AREA, CONTINUOUS, STRIPED

IDS = (TORCS_OVAL_ID, HIGHWAY_META_ID)
COAST_STRAIGHT = np.array([1, 1])


@pytest.fixture(scope="module")
def torcs():
    env = gym.make(TORCS_OVAL_ID)
    yield env
    env.close()


# ------------------------------------------------------------------------------------ pure maths


def test_cross_section_counts_shared_boundaries_once():
    # the ego 1 m right of the centre of the middle of three 5 m lanes
    s = geometry.cross_section([(6.0, 5.0), (1.0, 5.0), (-4.0, 5.0)])
    assert s.left == pytest.approx(-8.5) and s.right == pytest.approx(6.5)
    assert s.lines == pytest.approx((-8.5, -3.5, 1.5, 6.5))
    x, left, right, lines = geometry.lateral_pixels(s, px_per_m=2.0, w=100)
    assert (left, right) == pytest.approx((35.0, 65.0))  # the road's centre at w/2
    assert x == pytest.approx(52.0) and lines == pytest.approx([35.0, 45.0, 55.0, 65.0])
    with pytest.raises(ValueError):
        geometry.cross_section([])


def test_angles_follow_the_video_envs_convention():
    assert geometry.relative_angle(0.3, 0.3) == pytest.approx(90.0)
    assert geometry.relative_angle(0.2, 0.0) < 90  # highway-env headings grow clockwise: a lane bending right
    assert geometry.relative_angle(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(90 + math.degrees(0.2))  # wraps
    assert geometry.steering_angle(math.radians(20)) == pytest.approx(70.0)  # steering right: θ < 90°
    assert geometry.unwrap_turn(math.pi - 0.1, -math.pi + 0.1) == pytest.approx(0.2)


# -------------------------------------------------------------------------------- spaces, render


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_and_sb3_check_env(env_id):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = gym.make(env_id)
    gym_check(env.unwrapped, skip_render_check=True)
    sb3_check(env.unwrapped, warn=True)
    assert env.action_space == layout.action_space(3, 3)
    assert env.observation_space == layout.observation_space(224, 224)


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_renders_headless_and_not_black(env_id, monkeypatch):
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)  # "dummy" makes highway-env draw black frames
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(COAST_STRAIGHT)
    frame = env.render()
    env.close()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.mean() > 40  # the grey ground, not black
    assert (frame.max(axis=2) > 200).mean() > 0.002  # white lane lines or bright vehicles drawn on it


# ------------------------------------------------------------------------------ the conventions


def test_scalars_at_a_straight_start(torcs):
    obs, info = torcs.reset(seed=3)
    env = torcs.unwrapped
    px = env.config["w"] / env.config["map_range"]
    lane_id = env.vehicle.lane_index[2]
    assert info["theta_lane"] == pytest.approx(90.0) and info["theta"] == pytest.approx(90.0)
    assert info["r_lane"] - info["l_lane"] == pytest.approx(15.0 * px)  # three 5 m lanes
    assert info["x"] - info["l_lane"] == pytest.approx((lane_id + 0.5) * 5.0 * px, abs=1e-6)
    assert info["l_prime"] == pytest.approx(info["x"])  # on its lane's centre line
    s = layout.decode_scalars(obs["scalars"], env.config["w"], env.speed_scale)
    assert s.x == pytest.approx(info["x"], abs=1e-3) and s.f == pytest.approx(10.0, abs=1e-4)  # the oval's 10 m/s


def test_angle_index_0_steers_right(torcs):
    _, info = torcs.reset(seed=3)
    x0 = info["x"]
    for _ in range(3):
        _, _, _, _, info = torcs.step(np.array([1, 0]))
    assert info["theta"] == pytest.approx(90.0 - torcs.unwrapped.config["steering_deg"])
    assert info["x"] > x0 + 1  # moved to the right across the road
    assert info["theta_lane"] > 90  # now heading right of the lane: the lane ahead lies to the left


def test_theta_lane_sees_the_left_turn_ahead(torcs):
    torcs.reset(seed=0)
    env = torcs.unwrapped
    lane = env.road.network.get_lane(("a", "b", 1))
    v = env.vehicle
    v.position, v.heading = lane.position(lane.length - 2.0, 0.0), lane.heading_at(0.0)
    v.on_state_update()
    obs = env.observation_type.observe()
    assert env._state.scalars.theta_lane > 100  # the oval turns left after the straight: θ_lane > 90°
    assert obs["scalars"][5] == pytest.approx(env._state.scalars.theta_lane / 180, abs=1e-6)


def test_map_shows_the_road_under_the_ego_and_nearer_vehicles_brighter():
    env = gym.make(TORCS_OVAL_ID, other_vehicles=1)
    env.reset(seed=0)
    u = env.unwrapped
    lane = u.road.network.get_lane(("a", "b", 1))
    ego = u.vehicle
    ego.position, ego.heading = lane.position(20.0, 0.0), lane.heading_at(20.0)
    ego.on_state_update()
    others = [v for v in u.road.vehicles if v is not ego]
    others[0].position, others[0].heading = lane.position(27.0, 0.0), lane.heading_at(27.0)  # 7 m ahead
    obs = u.observation_type.observe()
    m, w = obs["map"], u.config["w"]
    row, col = int(u._map.origin[1]), w // 2
    assert m[1, row, col] == AREA
    assert set(np.unique(m[1])) <= {0, AREA, STRIPED, CONTINUOUS} and (m[1] == CONTINUOUS).any()
    ahead = m[0, row - int(7 * u._map.px_per_m), col]
    assert ahead > 200  # 7 m ahead: near, bright
    assert u._state.m > 0.2  # inside the agent box stretched 10 m ahead: overlap
    others[0].position = lane.position(60.0, 0.0)  # 40 m ahead: dimmer, and outside the agent box
    obs = u.observation_type.observe()
    far = obs["map"][0, row - int(40 * u._map.px_per_m), col]
    assert 64 <= far < ahead and u._state.m == 0.0


# --------------------------------------------------------------------------- actions and rewards


def test_meta_applies_both_meta_actions_in_one_step():
    env = gym.make(HIGHWAY_META_ID, initial_lane_id=1, vehicles_count=0)
    env.reset(seed=0)
    v = env.unwrapped.vehicle
    lane, speed = v.target_lane_index[2], v.target_speed
    env.step(np.array([2, 2]))  # FASTER and LANE_LEFT together
    assert v.target_lane_index[2] == lane - 1 and v.target_speed > speed
    env.step(np.array([0, 0]))  # SLOWER and LANE_RIGHT together
    assert v.target_lane_index[2] == lane and v.target_speed == pytest.approx(speed)


def test_braking_stops_without_reversing_and_rests():
    env = gym.make(TORCS_OVAL_ID)
    env.reset(seed=0)
    speeds, info, done = [], {}, False
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([0, 1]))
        speeds.append(info["speed"])
        done = terminated or truncated
    assert min(speeds) >= 0.0 and info["termination"] == "rest"
    assert sum(s < env.unwrapped.config["rest_speed"] for s in speeds) == env.unwrapped.config["rest_limit"] + 1


def test_native_reward_charges_the_physical_action():
    env = gym.make(TORCS_OVAL_ID, reward="native")
    env.reset(seed=0)
    _, reward, _, _, info = env.step(COAST_STRAIGHT)  # coasting straight on the lane centre: no action cost
    assert reward == info["rewards"]["native"] > 0.97  # the stock index charge would cost 0.3·|[1, 1]| → ≈ 0.79
    _, reward, _, _, info = env.step(np.array([2, 0]))  # accelerate and steer: cost on |[1, 1]|
    assert reward < 0.85 and info["rewards"]["paper"] != reward


def test_paper_reward_is_the_video_envs_shape():
    env = gym.make(TORCS_OVAL_ID)
    env.reset(seed=0)
    _, r_coast, _, _, info = env.step(COAST_STRAIGHT)
    assert r_coast == info["rewards"]["paper"] == pytest.approx(1.0, abs=0.02)  # aligned, centred, same speed
    _, r_accel, _, _, _ = env.step(np.array([2, 1]))
    assert r_accel > r_coast  # + α (f′ − f) / f_max


def test_collision_ends_the_episode_with_its_reason():
    env = gym.make(HIGHWAY_META_ID)
    env.reset(seed=0)
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(np.array([2, 1]))  # full speed, no lane change
        done = terminated or truncated
    assert info["termination"] == "collision" and info["crashed"] and info["M_prime"] == 1.0


# ------------------------------------------------------------------------------------ bad input


@pytest.mark.parametrize(
    "config, match",
    [
        ({"colour": "red"}, r"unknown TorcsOval-v0 config key\(s\) \['colour'\]: neither the adapter nor highway-env"),
        ({"observation": {"type": "Kinematics"}}, r"\['observation'\] are set by the adapter"),
        ({"reward": "dense"}, r"reward='dense' is invalid: it must be one of \['paper', 'native'\]"),
        ({"steering_deg": 120}, r"steering_deg=120 is invalid"),
        ({"w": 8}, r"w=8 is invalid: it must be an integer ≥ 32"),
    ],
)
def test_bad_config_is_one_clear_error(config, match):
    with pytest.raises(ConfigError, match=match):
        gym.make(TORCS_OVAL_ID, **config)


def test_highway_env_keys_pass_through_and_unknown_ones_are_listed():
    env = gym.make(HIGHWAY_META_ID, lanes_count=4, duration=5)
    env.reset(seed=0)
    assert len(env.unwrapped.road.network.graph["0"]["1"]) == 4
    with pytest.raises(ConfigError, match="highway-env's are .*'lanes_count'"):
        gym.make(HIGHWAY_META_ID, lane_count=4)
    with pytest.raises(ConfigError, match="unknown HighwayMeta-v0 config key"):
        env.reset(options={"config": {"nope": 1}})


def test_map_size_is_a_config_key_fixed_for_the_envs_life():
    env = gym.make(HIGHWAY_META_ID, w=64, map_range=80.0)
    obs, _ = env.reset(seed=0)
    assert env.observation_space == layout.observation_space(64, 64) and env.observation_space.contains(obs)
    assert obs["map"][1].any()
    with pytest.raises(ConfigError, match="cannot change w"):
        env.reset(options={"config": {"w": 96}})


def test_bad_actions_and_stepping_after_the_end(torcs):
    torcs.reset(seed=0)
    for bad in ([3, 0], [1], [0.5, 1], "go", 4):
        with pytest.raises(ActionError, match="angle index 0 steers furthest right"):
            torcs.unwrapped.step(bad)
    torcs.unwrapped._done = True
    with pytest.raises(ResetNeeded):
        torcs.unwrapped.step(COAST_STRAIGHT)


# ------------------------------------------------------------------- determinism and processes


def trajectory_digest(env_id: str, seed: int, steps: int = 25) -> str:
    """A digest of ``steps`` random-agent steps (maps, scalars, rewards, reasons) from ``reset(seed)``."""
    env = gym.make(env_id)
    agent = make_agent("random", env.unwrapped, seed=seed)
    obs, _ = env.reset(seed=seed)
    h = hashlib.sha256()
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(agent.predict(obs))
        h.update(obs["map"].tobytes() + obs["scalars"].tobytes() + repr((reward, info["termination"])).encode())
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    return h.hexdigest()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory_in_process_and_across_processes(env_id):
    here = trajectory_digest(env_id, 7)
    assert trajectory_digest(env_id, 7) == here
    assert trajectory_digest(env_id, 8) != here
    code = f"from test_highway import trajectory_digest; print(trajectory_digest({env_id!r}, 7))"
    tests_dir = str(__import__("pathlib").Path(__file__).parent)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tests_dir, check=True)
    assert out.stdout.strip() == here


def test_subproc_vec_env_with_two_spawned_workers():
    from stable_baselines3.common.vec_env import SubprocVecEnv

    fns = [lambda: gym.make("videodrive.envs:videodrive/TorcsOval-v0"),
           lambda: gym.make("videodrive.envs:videodrive/HighwayMeta-v0")]
    vec = SubprocVecEnv(fns, start_method="spawn")  # fresh processes: the module-qualified ids register the envs
    try:
        vec.seed(0)
        obs = vec.reset()
        assert obs["map"].shape == (2, 2, 224, 224) and obs["scalars"].shape == (2, 6)
        for _ in range(5):
            obs, rewards, dones, infos = vec.step(np.array([[1, 1], [1, 1]]))
        assert np.isfinite(rewards).all() and all("termination" in i for i in infos)
    finally:
        vec.close()


# ------------------------------------------------------------------------------------- the agents


def laps_of(agent_name: str, seed: int, **config) -> tuple[int, float, str | None]:
    env = gym.make(TORCS_OVAL_ID, **config)
    agent = make_agent(agent_name, env.unwrapped, seed=seed)
    obs, _ = env.reset(seed=seed)
    total, done, info = 0.0, False, {}
    while not done:
        obs, reward, terminated, truncated, info = env.step(agent.predict(obs))
        total += reward
        done = terminated or truncated
    return info["laps"], total, info["termination"]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_intelligent_agent_laps_the_oval_and_random_does_not(seed):
    laps, reward, reason = laps_of("intelligent", seed, duration=50)  # one lap is ≈ 40 s at 10 m/s
    assert laps >= 1 and reason == "end_of_episode" and reward > 200
    laps, reward, _ = laps_of("random", seed, duration=50)
    assert laps == 0


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_intelligent_agent_drives_the_whole_default_episode(seed):
    laps, _, reason = laps_of("intelligent", seed)
    assert laps >= 2 and reason == "end_of_episode"


def test_the_harness_plays_adapters_by_name():
    from videodrive.bench.harness import make_env

    env = make_env("HighwayMeta-v0", "train", duration=3)
    episode = play_episode(env, make_agent("intelligent", env.unwrapped, seed=0).predict, seed=0)
    assert episode.steps == episode.frames >= 1 and episode.termination in ("collision", "end_of_episode")


def test_every_config_key_is_documented():
    from pathlib import Path

    from videodrive.envs.highway import meta, torcs

    doc = (Path(__file__).resolve().parents[1] / "docs" / "adapters.md").read_text()
    for key in {**torcs.DEFAULT_CONFIG, **meta.DEFAULT_CONFIG}:
        assert f"`{key}`" in doc, f"docs/adapters.md does not document the adapter key {key!r}"


def learner_names() -> list[str]:
    from videodrive.agents import AGENTS

    return [name for name in AGENTS if AGENTS[name].learns]


@pytest.mark.parametrize("name", learner_names())
def test_every_learner_trains_on_torcs_oval_unchanged(name):
    env = gym.make(TORCS_OVAL_ID, duration=2)  # 10 steps an episode
    agent = make_agent(name, env.unwrapped, seed=0, preset="fast")
    agent.learn(total_episodes=1)
    assert len(agent.training_records) == 1 and agent.training_records[0].length >= 1
    obs, _ = env.reset(seed=1)
    assert env.action_space.contains(agent.predict(obs))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("name", learner_names())
def test_every_learner_trains_on_both_adapters(name, env_id):
    env = gym.make(env_id, duration=4)
    agent = make_agent(name, env.unwrapped, seed=0, preset="fast")
    agent.learn(total_episodes=3)
    assert len(agent.training_records) == 3
    assert all(r.termination in ("collision", "off_road", "rest", "end_of_episode") for r in agent.training_records)
