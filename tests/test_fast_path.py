"""The cheaper training path does the same maths as the path before it (issue 16).

The reference path is ``prepared_maps=False, batched_play=False``: every network converts and pools the map
itself, and a PG batch's episodes are played one after the other. From the same seed and the same episodes,
the first update of each of the paper's learners along the new path gives the same parameters (max abs
difference ≤ 1e-6), and playing a batch side by side trains like playing it in turn. The torso's
``forward_prepared`` (pool before ReLU, :func:`~videodrive.agents.network.max_pool_2x2`) gives the numbers of its
plain ``forward`` bit for bit, values and gradients; ``channels_last`` gives them within float tolerance.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch

import videodrive.envs  # noqa: F401
from videodrive.agents import make_agent, paper_learners
from videodrive.agents.base import episode_seed
from videodrive.agents.learner import Rollout
from videodrive.agents.network import NetworkConfig, Torso, max_pool_2x2, prepare_maps
from videodrive.agents.presets import FAST_NETWORK, LEAN_NETWORK
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.episode import play_episode, play_episodes

W = 96
OLD = {"prepared_maps": False}
NEW = {"prepared_maps": True}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def env(session_cache):
    return gym.make(VIDEO_DRIVE_ID, video="synthetic:curved-day", w=W, max_chunks=6, cache_dir=session_cache).unwrapped


@torch.no_grad()
def _max_param_diff(a, b) -> float:
    return max(float((p - q).abs().max()) for m in a.modules() for p, q in
               zip(a.modules()[m].parameters(), b.modules()[m].parameters()))


def _agents(name, env, **kw):
    extra = {"batched_play": False} if name != "dueling-dqn-sa" else {}
    old = make_agent(name, env, seed=11, preset="fast", **OLD, **extra, **kw)
    new = make_agent(name, env, seed=11, preset="fast", **NEW, **extra, **kw)
    assert _max_param_diff(old, new) == 0.0  # the same initial networks
    return old, new


@pytest.mark.parametrize("name", [n for n in paper_learners() if n != "dueling-dqn-sa"])
def test_first_on_policy_update_is_the_same(env, name):
    old, new = _agents(name, env)
    rollouts = [Rollout.from_episode(play_episode(env, old.act, seed=episode_seed(11, k), record=True)) for k in range(3)]
    old.update(rollouts)
    new.update(rollouts)
    diff = _max_param_diff(old, new)
    assert diff <= 1e-6, f"{name}: max abs parameter difference {diff:.3g} after the first update"
    fresh = make_agent(name, env, seed=11, preset="fast")
    with torch.no_grad():
        moved = max(float((p - q).abs().max()) for p, q in zip(old.policy.parameters(), fresh.policy.parameters()))
    assert moved > 1e-5  # the update did something


def test_first_dqn_update_is_the_same(env):
    old, new = _agents("dueling-dqn-sa", env, learning_starts=10**9, batch_size=32)
    for agent in (old, new):  # the same transitions into both memories (one is stored prepared)
        for k in range(3):
            agent.begin_episode()
            play_episode(env, lambda obs: np.array([k % 6, (3 * k) % 17]), seed=episode_seed(11, k), on_step=agent.on_step)
    assert old.memory.maps.dtype == np.uint8 and new.memory.maps.dtype == np.float32
    assert new.memory.maps.shape[2:] == (W // FAST_NETWORK.pool_input,) * 2  # stored as the network consumes it
    old.train_step()
    new.train_step()
    diff = _max_param_diff(old, new)
    assert diff <= 1e-6, f"dueling-dqn-sa: max abs parameter difference {diff:.3g} after the first update"


def test_side_by_side_episodes_are_the_episodes_one_after_the_other(env):
    """With a deterministic policy the K envs of a batch play exactly the episodes played in turn."""
    agent = make_agent("intelligent", env)
    seeds = [episode_seed(3, k) for k in range(4)]
    envs = [env] + [copy.deepcopy(env) for _ in range(3)]
    together = play_episodes(envs, lambda obs: [agent.predict(o) for o in obs], seeds, record=True)
    for seed, ep in zip(seeds, together):
        alone = play_episode(env, agent.predict, seed=seed, record=True)
        assert (alone.rewards, alone.step_frames, alone.termination) == (ep.rewards, ep.step_frames, ep.termination)
        assert all(np.array_equal(a["map"], b["map"]) for a, b in zip(alone.observations, ep.observations))


def test_batched_play_makes_the_same_number_of_updates_and_resumes(env, tmp_path):
    from videodrive.agents import load_agent

    agent = make_agent("pg-ma", env, seed=5, preset="fast", episodes_per_update=3).learn(total_episodes=7)
    assert agent.episodes_done == 7 and agent.updates_done == 3  # 3 + 3 + the partial batch of 1
    assert [r.episode for r in agent.training_records] == list(range(1, 8))
    straight = make_agent("pg-ma", env, seed=5, preset="fast", episodes_per_update=3).learn(total_episodes=9)
    first = make_agent("pg-ma", env, seed=5, preset="fast", episodes_per_update=3).learn(
        total_episodes=6, checkpoint_path=tmp_path / "ck.pt")
    resumed = load_agent("pg-ma", tmp_path / "ck.pt", env).learn(total_episodes=9)
    assert first.episodes_done == 6 and _max_param_diff(straight, resumed) == 0.0


def test_a_prepared_map_takes_no_more_memory_than_the_raw_one(env):
    raw = torch.zeros((1, 2, W, W), dtype=torch.uint8)
    assert prepare_maps(raw, 1) is raw
    pooled = prepare_maps(raw, 4)
    assert pooled.dtype == torch.float32 and pooled.element_size() * pooled.nelement() == raw.nelement() // 4


def test_batched_play_runs_on_a_simulator_adapter():
    """An adapter env is copied for side-by-side play too (highway-env's deep copy)."""
    sim = gym.make("videodrive/TorcsOval-v0", w=64, duration=5).unwrapped
    agent = make_agent("pg-ma", sim, seed=0, preset="fast", episodes_per_update=3).learn(total_episodes=3)
    assert agent.updates_done == 1 and len(agent._env_copies) == 2
    assert all(r.length >= 1 for r in agent.training_records)


def test_the_maps_played_are_the_maps_the_update_trains_on(env):
    """The prepared maps kept from play time equal the raw maps prepared again, bit for bit."""
    from videodrive.agents.learner import stack_rollouts

    agent = make_agent("pg-ma", env, seed=2, preset="fast")
    episode = play_episodes([env], agent.act_batch, [episode_seed(2, 0)], record=True)[0]
    agent.end_episode(episode)
    kept = agent.batch[-1]
    assert kept.prepared and not agent._played_maps  # every acted-on map was taken into the rollout
    again = stack_rollouts([Rollout.from_episode(episode)], agent.device, FAST_NETWORK.pool_input)["maps"]
    assert torch.equal(stack_rollouts([kept], agent.device)["maps"], again)


@pytest.mark.parametrize("shape", [(3, 4, 52, 52), (1, 8, 49, 49), (2, 3, 22, 23)])
def test_max_pool_2x2_is_max_pool2d_bit_for_bit(shape):
    """Values without and with a gradient, and the gradient itself, on maps with many tied maxima."""
    torch.manual_seed(0)
    x = torch.randn(shape)
    x = torch.where(torch.rand(shape) < 0.7, torch.full(shape, 0.25), x)  # constant regions: ties
    with torch.no_grad():
        assert torch.equal(max_pool_2x2(x), torch.nn.functional.max_pool2d(x, 2))
    a, b = x.clone().requires_grad_(), x.clone().requires_grad_()
    pa, pb = max_pool_2x2(a), torch.nn.functional.max_pool2d(b, 2)
    assert torch.equal(pa, pb)
    g = torch.randn(pa.shape)
    pa.backward(g)
    pb.backward(g)
    assert torch.equal(a.grad, b.grad)


@pytest.mark.parametrize("config, size", [(FAST_NETWORK, 224), (NetworkConfig(), 224),
                                          (NetworkConfig(conv_channels=(4, 8), pool_input=1, fc=(16,), out_features=8), 77)])
def test_forward_prepared_is_forward_bit_for_bit(config, size):
    """conv → max-pool → ReLU (``forward_prepared``) against conv → ReLU → max-pool (``forward``): the same
    features and the same parameter gradients, on sparse maps like the env's (mostly zero: tied maxima)."""
    torch.manual_seed(1)
    plain = Torso((2, size, size), config)
    prepared = copy.deepcopy(plain)
    maps = torch.zeros((3, 2, size, size), dtype=torch.uint8)
    maps[:, 0, :, size // 2: size // 2 + 4] = 255
    maps[:, 1, size // 2: size // 2 + 30, 10:50] = 255
    maps[1] = torch.randint(0, 256, (2, size, size), dtype=torch.uint8)
    scalars = torch.randn(3, 6)
    with torch.no_grad():
        assert torch.equal(plain(maps, scalars), prepared.forward_prepared(prepare_maps(maps, config.pool_input), scalars))
    plain(maps, scalars).square().sum().backward()
    prepared.forward_prepared(prepare_maps(maps, config.pool_input), scalars).square().sum().backward()
    assert all(torch.equal(p.grad, q.grad) for p, q in zip(plain.parameters(), prepared.parameters()))


@pytest.mark.parametrize("name", ["pg-ma", "a2c-ma", "dueling-dqn-sa"])
def test_channels_last_trains_the_same_within_float_tolerance_and_resumes_exactly(env, name, tmp_path):
    """The first update with the conv weights channels-last is the default's within 1e-6; the option is in the
    agent's config (so a store records it) and survives a checkpoint, which resumes exactly."""
    from videodrive.agents import load_agent

    dqn = name == "dueling-dqn-sa"
    first = {"learning_starts": 10**9, "batch_size": 32} if dqn else {}  # DQN: one update, by hand
    default = make_agent(name, env, seed=4, preset="fast", **first)
    layout = make_agent(name, env, seed=4, preset="fast", channels_last=True, **first)
    conv = next(m for net in layout.modules().values() for m in net.modules() if isinstance(m, torch.nn.Conv2d))
    assert conv.weight.is_contiguous(memory_format=torch.channels_last) and layout.config.channels_last
    if dqn:
        for agent in (default, layout):  # the same transitions into both memories, then one update
            for k in range(3):
                agent.begin_episode()
                play_episode(env, lambda obs: np.array([k % 6, (3 * k) % 17]), seed=episode_seed(4, k), on_step=agent.on_step)
            agent.train_step()
    else:
        rollouts = [Rollout.from_episode(play_episode(env, default.act, seed=episode_seed(4, k), record=True)) for k in range(2)]
        default.update(rollouts)
        layout.update(rollouts)
    diff = _max_param_diff(default, layout)
    assert diff <= 1e-6, f"{name}: max abs parameter difference {diff:.3g} after the first update with channels_last"

    kw = {"learning_starts": 16, "batch_size": 16, "train_freq": 4} if dqn else {}
    straight = make_agent(name, env, seed=4, preset="fast", channels_last=True, **kw).learn(total_episodes=10)
    make_agent(name, env, seed=4, preset="fast", channels_last=True, **kw).learn(  # 5: after a PG batch
        total_episodes=5, checkpoint_path=tmp_path / "ck.pt")
    resumed = load_agent(name, tmp_path / "ck.pt", env)
    assert resumed.config.channels_last
    assert _max_param_diff(straight, resumed.learn(total_episodes=10)) == 0.0


@pytest.mark.parametrize("config", [FAST_NETWORK, NetworkConfig(fc=(32,), out_features=16), LEAN_NETWORK])
def test_sb3_extractor_gives_the_plain_torso_numbers_bit_for_bit(config):
    """SB3 hands its extractor float maps in [0, 1]; the extractor's prepared path gives the plain ``Torso.forward``'s
    features and parameter gradients exactly."""
    from gymnasium import spaces

    from videodrive.agents.sb3 import TorsoExtractor

    torch.manual_seed(2)
    space = spaces.Dict({"map": spaces.Box(0, 255, (2, 96, 96), np.uint8), "scalars": spaces.Box(-1, 1, (6,), np.float32)})
    extractor = TorsoExtractor(space, config)
    plain = copy.deepcopy(extractor.torso)
    maps = torch.zeros((4, 2, 96, 96))
    maps[:, 0, :, 40:44] = 1.0
    maps[2] = torch.randint(0, 256, (2, 96, 96)) / 255.0
    obs = {"map": maps, "scalars": torch.randn(4, 6)}
    with torch.no_grad():
        assert torch.equal(extractor(obs), plain(obs["map"], obs["scalars"]))
    extractor(obs).square().sum().backward()
    plain(obs["map"], obs["scalars"]).square().sum().backward()
    assert all(torch.equal(p.grad, q.grad) for p, q in zip(extractor.torso.parameters(), plain.parameters()))


def test_sb3_dqn_trains_the_same_with_the_prepared_extractor(env, monkeypatch):
    """From the same seed, SB3's DQN past its first updates ends with the same parameters whether its extractor
    runs the torso's prepared path or the plain one (the path before it)."""
    from helpers.sb3_plain import use_plain_sb3_path

    def trained():
        agent = make_agent("sb3-dqn", env, seed=3, preset="fast", algo={"buffer_size": 2000, "learning_starts": 32, "train_freq": 4, "batch_size": 16})
        agent.learn(total_episodes=6)
        assert agent.model.num_timesteps > 64  # several updates
        return [p.detach().clone() for p in agent.model.policy.parameters()]

    new = trained()
    use_plain_sb3_path(monkeypatch)
    old = trained()
    assert all(torch.equal(a, b) for a, b in zip(new, old))


@pytest.mark.parametrize("name, algo", [
    ("sb3-dqn", {"buffer_size": 2000, "learning_starts": 32, "train_freq": 4, "batch_size": 16}),
    ("sb3-ppo", {"n_steps": 64, "batch_size": 32, "n_epochs": 2}),
    ("sb3-a2c", {}),
])
def test_sb3_trains_the_same_with_maps_prepared_in_the_env(env, monkeypatch, name, algo):
    """From the same seed, an SB3 reference past several updates ends with the same parameters, bit for bit,
    whether SB3 sees the maps pooled once by :class:`~videodrive.agents.sb3.PreparedMap` (its buffers holding them)
    or the full uint8 maps, scaled by SB3 and pooled by the extractor in every batch (the path before it)."""
    from videodrive.agents import sb3

    def trained():
        agent = make_agent(name, env, seed=3, preset="fast", algo=algo)
        agent.learn(total_episodes=6)
        assert agent.model.num_timesteps > 64  # several updates
        return agent, [p.detach().clone() for p in agent.model.policy.parameters()]

    new_agent, new = trained()
    assert new_agent.model.observation_space["map"].shape == (2, W // 4, W // 4)  # SB3 holds the pooled map
    monkeypatch.setattr(sb3.SB3Agent, "maps_prepared_in_env", False)
    old_agent, old = trained()
    assert old_agent.model.observation_space["map"].shape == (2, W, W)
    assert all(torch.equal(a, b) for a, b in zip(new, old))
    obs, _ = env.reset(seed=5)
    assert np.array_equal(new_agent.predict(obs, deterministic=True), old_agent.predict(obs, deterministic=True))
