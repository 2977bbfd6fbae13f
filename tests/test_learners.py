"""The paper's learners and the SB3 references: the maths, the network, checkpoints, resume, bad input."""

from __future__ import annotations

import copy
import csv
import functools
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

import videodrive.envs  # noqa: F401
from videodrive.agents import AGENTS, load_agent, make_agent, paper_learners
from videodrive.agents.base import episode_seed
from videodrive.agents.learner import Rollout, resolve_device
from videodrive.agents.network import NetworkConfig, ScalarAttention, Torso, map_shape, min_map_size, obs_to_tensors
from videodrive.agents.network_config import conv_output_size
from videodrive.agents.policy import ActorSet
from videodrive.agents.presets import FAST_NETWORK, LEAN_NETWORK
from videodrive.agents.returns import discounted_returns, dueling_q, next_values, td_advantages, td_targets
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs.episode import play_episode
from videodrive.envs.errors import CheckpointError, ConfigError, SpaceError
from videodrive.envs.wrappers import FlattenAction

#: A small four-block torso for the network tests on 96² maps (96 → 64·2·2 = 256 conv features).
TINY = NetworkConfig(fc=(32,), out_features=16)
W = 96  # the learners run the `fast` preset on 96² maps here
LEARNERS = tuple(paper_learners())
SB3 = tuple(n for n in AGENTS if AGENTS[n].learns and not AGENTS[n].paper_learner)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def env(session_cache):
    e = gym.make(VIDEO_DRIVE_ID, video="synthetic:straight-day", w=W, cache_dir=session_cache).unwrapped
    yield e
    e.close()


def tiny(name: str, env, seed: int = 0, **kw):
    return make_agent(name, env, seed=seed, preset="fast", **kw)


def params(agent) -> dict[str, torch.Tensor]:
    return {f"{m}.{k}": v.detach().clone() for m, mod in agent.modules().items() for k, v in mod.state_dict().items()}


# ---------------------------------------------------------------- the maths
def test_discounted_returns_three_steps():
    g = discounted_returns(np.array([1.0, 2.0, 3.0]), 0.5)
    np.testing.assert_allclose(g, [1 + 0.5 * 2 + 0.25 * 3, 2 + 0.5 * 3, 3])


def test_a2c_advantage_three_steps():
    r = torch.tensor([1.0, 2.0, 3.0])
    v = torch.tensor([0.5, 1.0, 1.5])
    v_next = next_values(v, torch.tensor([4.0]), [3])
    np.testing.assert_allclose(v_next, [1.0, 1.5, 4.0])
    gamma = 0.9
    terminated = torch.tensor([0.0, 0.0, 1.0])  # ends in a terminal state: no bootstrap on the last step
    np.testing.assert_allclose(td_advantages(r, v, v_next, terminated, gamma), [1 + 0.9 * 1.0 - 0.5, 2 + 0.9 * 1.5 - 1.0, 3 - 1.5], rtol=1e-6)
    truncated = torch.zeros(3)  # cut at the end of its chunk: the last step bootstraps from V(s_3) = 4
    np.testing.assert_allclose(td_targets(r, v_next, truncated, gamma), [1 + 0.9, 2 + 0.9 * 1.5, 3 + 0.9 * 4.0], rtol=1e-6)


def test_next_values_keeps_episodes_apart():
    v = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0])
    np.testing.assert_allclose(next_values(v, torch.tensor([10.0, 20.0]), [2, 3]), [2, 10, 4, 5, 20])


def test_dueling_advantages_have_zero_mean(env):
    agent = tiny("dueling-dqn-sa", env)
    obs, _ = env.reset(seed=0)
    maps, scalars = obs_to_tensors(obs)
    value, adv = agent.q.streams(maps, scalars)
    q = agent.q(maps, scalars)
    assert q.shape == (1, agent.n_speeds * agent.n_angles)
    centred = (q - value).detach()
    assert abs(float(centred.mean())) < 1e-6 and float(centred.abs().max()) > 0
    torch.testing.assert_close(dueling_q(value, adv), q)


def test_attention_weights_sum_to_one():
    att = ScalarAttention(6, 10, 10)
    emb, w = att.weights(torch.rand(5, 6))
    assert emb.shape == (5, 6, 10) and w.shape == (5, 6)
    torch.testing.assert_close(w.sum(dim=1), torch.ones(5))
    assert float(w.detach().std()) > 0  # the scores differ between scalars
    assert att(torch.rand(5, 6)).shape == (5, 60)


def test_ma_log_prob_is_the_sum_of_its_heads():
    torch.manual_seed(0)
    policy = ActorSet((2, W, W), 6, 17, factored=True, config=TINY)
    assert set(policy.actors) == {"speed", "angle"}
    maps = torch.randint(0, 255, (4, 2, W, W), dtype=torch.uint8)
    scalars = torch.rand(4, 6)
    actions = torch.tensor([[0, 3], [5, 16], [2, 8], [1, 0]])
    speed = torch.log_softmax(policy.actors["speed"](maps, scalars), 1).gather(1, actions[:, :1]).squeeze(1)
    angle = torch.log_softmax(policy.actors["angle"](maps, scalars), 1).gather(1, actions[:, 1:]).squeeze(1)
    targets = policy.targets(actions)
    joint = sum(policy.distribution(name, maps, scalars).log_prob(targets[name]) for name in policy.actors)
    torch.testing.assert_close(joint, speed + angle)


def test_sa_joint_action_is_speed_major():
    policy = ActorSet((2, W, W), 6, 17, factored=False, config=TINY)
    assert policy.targets(torch.tensor([[2, 5]]))["joint"].item() == 2 * 17 + 5


def _rollouts(agent, n: int) -> list[Rollout]:
    """``n`` training episodes of ``agent`` as its updates see them (episode k reset with the run's k-th seed)."""
    return [Rollout.from_episode(play_episode(agent.env, agent.act, seed=episode_seed(agent.seed, k), record=True))
            for k in range(n)]


@pytest.mark.parametrize("name", ["pg-ma", "a2c-ma"])
def test_ma_update_of_one_actor_leaves_the_other_unchanged(env, name):
    agent = tiny(name, env)
    batch = _rollouts(agent, 2)
    before = params(agent)
    for updated, kept in (("speed", "angle"), ("angle", "speed")):
        a = copy.deepcopy(agent)
        a.update(batch, actors=(updated,))
        after = params(a)
        assert all(torch.equal(after[k], before[k]) for k in before if k.startswith(kept + "."))
        assert any(not torch.equal(after[k], before[k]) for k in before if k.startswith(updated + "."))
    # the joint update moves each actor exactly as its own update does (the appendix's decomposition)
    both, alone = copy.deepcopy(agent), copy.deepcopy(agent)
    both.update(batch)
    alone.update(batch, actors=("speed",))
    pb, pa = params(both), params(alone)
    assert all(torch.equal(pb[k], pa[k]) for k in pb if k.startswith("speed."))


# -------------------------------------------------------------- the network
def test_paper_torso_shapes():
    torso = Torso((2, 224, 224))
    fc = [m for m in torso.cnn if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in fc] == [(6400, 2000), (2000, 500)]
    assert [m.out_channels for m in torso.cnn if isinstance(m, torch.nn.Conv2d)] == [8, 16, 32, 64]
    assert torso.head[0].in_features == 500 + 60
    out = torso(torch.randint(0, 255, (3, 2, 224, 224), dtype=torch.uint8), torch.rand(3, 6))
    assert out.shape == (3, 100)


@pytest.mark.parametrize("size", [min_map_size(NetworkConfig()), 96, 130])
def test_torso_takes_any_map_size_the_layers_allow(size):
    torso = Torso((2, size, size), TINY)
    maps = torch.randint(0, 255, (2, 2, size, size), dtype=torch.uint8)
    assert torso(maps, torch.rand(2, 6)).shape == (2, TINY.out_features)
    # a uint8 map is scaled to [0, 1] inside: the same map as floats in [0, 1] gives the same features
    torch.testing.assert_close(torso(maps, torch.zeros(2, 6)), torso(maps.float() / 255, torch.zeros(2, 6)))


def test_map_too_small_is_a_clear_error():
    small = spaces.Dict({"map": spaces.Box(0, 255, (2, 60, 60), np.uint8), "scalars": spaces.Box(0, 1, (6,), np.float32)})
    with pytest.raises(SpaceError, match=r"too small .*H, W ≥ 76"):
        map_shape(small, NetworkConfig())


#: Strided convs in place of conv + max-pool (the ``lean`` preset's way of halving a side).
STRIDED = NetworkConfig(conv_channels=(8, 16), pool_input=4, fc=(64,), out_features=32, conv_stride=2, max_pool=False)


@functools.cache
def conv_stack(config: NetworkConfig) -> torch.nn.Module:
    """The torso's layers for ``config``, built once (the paper network's FC at 512² alone is 10⁸ weights)."""
    return Torso((2, 512, 512), config).cnn


def conv_features(config: NetworkConfig, size: int) -> int:
    """How many features the torso's conv stack (pools, convs, ReLUs, flatten) really gives a size² map; 0 where
    torch refuses a map that small."""
    layers = conv_stack(config)
    x = torch.zeros(1, 2, size, size)
    try:
        for layer in layers:
            if isinstance(layer, torch.nn.Linear):
                break
            x = layer(x)
    except RuntimeError:
        return 0
    return x.shape[-1]


@pytest.mark.parametrize("config", [NetworkConfig(), FAST_NETWORK, STRIDED, TINY])
def test_min_map_size_is_the_smallest_side_the_layers_take(config):
    """Against the layers themselves: the smallest side gives features and one less gives none, and
    conv_output_size is the side the layers give, for every size up to well beyond it."""
    smallest = min_map_size(config)
    assert conv_features(config, smallest) > 0 and conv_features(config, smallest - 1) == 0
    for size in range(smallest, smallest + 40):
        assert conv_features(config, size) == config.conv_channels[-1] * conv_output_size(size, config) ** 2


def test_strided_torso_halves_each_side_like_conv_and_pool():
    """224² through the strided network: 56 → 26 → 11 (16·11·11 = 1936), as through the fast one; no max-pool."""
    fast, strided = Torso((2, 224, 224), FAST_NETWORK), Torso((2, 224, 224), STRIDED)
    assert fast.fcs[0].in_features == strided.fcs[0].in_features == 16 * 11 * 11
    assert not any(isinstance(m, torch.nn.MaxPool2d) for m in strided.cnn)
    assert all(m.stride == (2, 2) for m in strided.convs)
    maps = torch.randint(0, 255, (3, 2, 224, 224), dtype=torch.uint8)
    scalars = torch.rand(3, 6)
    from videodrive.agents.network import prepare_maps

    with torch.no_grad():
        assert torch.equal(strided(maps, scalars), strided.forward_prepared(prepare_maps(maps, 4), scalars))


def test_a_checkpoint_saved_before_the_stride_fields_still_loads(env, tmp_path):
    """A checkpoint whose recorded network lacks ``conv_stride`` and ``max_pool`` (saved before they existed)
    loads: it had stride 1 and max-pooling in effect, the defaults. With another stride it is refused."""
    from videodrive.agents import checkpoint

    agent = tiny("pg-ma", env)
    path = agent.save(tmp_path / "pg.pt")
    data = torch.load(path, weights_only=True)
    for key in ("conv_stride", "max_pool"):
        del data["spaces"]["network"][key]
        del data["config"]["config"]["network"][key]
    torch.save(data, path)
    loaded = load_agent("pg-ma", path, env)
    assert loaded.config.network == agent.config.network
    assert checkpoint.saved_spaces(data) == agent.spaces()
    with pytest.raises(CheckpointError, match=r"network"):
        load_agent("pg-ma", path, env, network=STRIDED)


def test_wrong_observation_space_is_a_clear_error(env):
    wrong = gym.wrappers.TransformObservation(env, lambda o: o["map"], env.observation_space["map"])
    with pytest.raises(SpaceError, match=r"observation space .* expected Dict\(map="):
        tiny("pg-ma", wrong)


@pytest.mark.parametrize("name", ["pg-ma", "dueling-dqn-sa", "intelligent", "sb3-ppo"])
def test_wrong_action_space_is_a_clear_error(env, name):
    with pytest.raises(SpaceError, match=r"MultiDiscrete\(\[n_speeds, n_angles\]\)"):
        make_agent(name, FlattenAction(env), seed=0)


def test_action_sizes_come_from_the_env(session_cache):
    e = gym.make(VIDEO_DRIVE_ID, video="synthetic:straight-day", w=W, f_max=3, cache_dir=session_cache).unwrapped
    agent = tiny("pg-ma", e)
    assert agent.policy.actors["speed"].logits.out_features == 4
    assert agent.policy.actors["angle"].logits.out_features == 17
    dqn = tiny("dueling-dqn-sa", e)
    assert dqn.q.advantage.out_features == 4 * 17


# ----------------------------------------------------- registry and presets
def test_registry_has_every_name():
    assert set(AGENTS) == {"pg-ma", "pg-sa", "a2c-ma", "a2c-sa", "dueling-dqn-sa", "random", "intelligent", "sb3-ppo", "sb3-a2c", "sb3-dqn"}
    assert all(AGENTS[n].name == n for n in AGENTS)


def test_unknown_names_list_the_valid_ones(env):
    with pytest.raises(ConfigError, match=r"unknown agent 'pg-xx'; choose one of \['a2c-ma'"):
        make_agent("pg-xx", env)
    with pytest.raises(ConfigError, match=r"unknown preset 'huge'; choose one of \['fast', 'lean', 'paper', 'tuned'\]"):
        make_agent("pg-ma", env, preset="huge")
    with pytest.raises(ConfigError, match=r"unknown pg-ma setting\(s\) \['lrr'\]; valid settings are"):
        make_agent("pg-ma", env, lrr=1.0)


def test_presets_are_recorded(env):
    assert make_agent("pg-ma", env, seed=0).config.lr == 5e-6  # paper
    fast = tiny("pg-ma", env)
    assert fast.preset == "fast" and fast.config.lr == 1e-3 and fast.config.episodes_per_update == 5
    assert fast.config.network == FAST_NETWORK
    tuned = make_agent("a2c-ma", env, seed=0, preset="tuned", network=TINY)
    assert tuned.config.lr == 1e-4 and make_agent("sb3-a2c", env, seed=0, preset="tuned", network=TINY).config.lr == 7e-4
    lean = make_agent("dueling-dqn-sa", env, seed=0, preset="lean")  # fast's settings, fast's network strided
    assert lean.config.network == LEAN_NETWORK and lean.config == replace(
        make_agent("dueling-dqn-sa", env, seed=0, preset="fast").config, network=LEAN_NETWORK)
    assert LEAN_NETWORK == replace(FAST_NETWORK, conv_stride=2, max_pool=False)


def test_device_auto_picks_cuda_only_when_torch_sees_it():
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    assert resolve_device("cpu").type == "cpu"


# ------------------------------------------- training, logs, checkpoints
@pytest.mark.parametrize("name", LEARNERS + SB3)
def test_learn_log_predict_save_load(env, name, tmp_path):
    agent = tiny(name, env)
    log = tmp_path / "log.csv"
    agent.learn(total_episodes=6, log_path=log)
    rows = list(csv.DictReader(log.open()))
    assert [int(r["episode"]) for r in rows] == list(range(1, 7))
    assert set(rows[0]) >= {"reward", "length", "termination", "wall_time"}
    assert all(int(r["length"]) > 0 for r in rows) and float(rows[-1]["wall_time"]) >= float(rows[0]["wall_time"])
    obs, _ = env.reset(seed=3)
    assert env.action_space.contains(agent.predict(obs))
    path = agent.save(tmp_path / "agent.pt")
    again = load_agent(name, path, env)
    assert again.episodes_done == 6
    assert np.array_equal(again.predict(obs, deterministic=True), agent.predict(obs, deterministic=True))


@pytest.mark.parametrize("name", ["pg-ma", "a2c-sa", "dueling-dqn-sa"])
def test_resume_gives_the_same_parameters(env, name, tmp_path):
    kw = {"episodes_per_update": 2} if name != "dueling-dqn-sa" else {"learning_starts": 20, "train_freq": 4, "batch_size": 16, "target_update": 2}
    straight = tiny(name, env, seed=7, **kw).learn(total_episodes=8)
    first = tiny(name, env, seed=7, **kw).learn(total_episodes=4, checkpoint_path=tmp_path / "ck.pt")
    resumed = load_agent(name, tmp_path / "ck.pt", env).learn(total_episodes=8)
    assert first.updates_done > 0 and resumed.updates_done == straight.updates_done
    a, b = params(straight), params(resumed)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert [r.reward for r in straight.training_records[4:]] == [r.reward for r in resumed.training_records]


def test_callback_stops_training(env):
    agent = tiny("pg-ma", env)
    agent.learn(total_episodes=50, callback=lambda a, rec: rec.episode < 3)
    assert agent.episodes_done == 3


def test_learn_by_steps(env):
    agent = tiny("pg-sa", env).learn(total_steps=30)
    assert agent.steps_done >= 30


def test_checkpoint_of_another_agent_or_shape_fails_clearly(env, session_cache, tmp_path):
    path = tiny("pg-ma", env).save(tmp_path / "pg.pt")
    with pytest.raises(CheckpointError, match=r"checkpoint of agent 'pg-ma', not 'a2c-ma'"):
        load_agent("a2c-ma", path, env)
    other = gym.make(VIDEO_DRIVE_ID, video="synthetic:straight-day", w=W, f_max=3, cache_dir=session_cache).unwrapped
    with pytest.raises(CheckpointError, match=r"other spaces or another network shape.*n_speeds"):
        load_agent("pg-ma", path, other)
    with pytest.raises(CheckpointError, match=r"network"):
        load_agent("pg-ma", path, env, network=TINY)
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a readable videodrive checkpoint"):
        load_agent("pg-ma", bad, env)
    with pytest.raises(CheckpointError, match="no checkpoint at"):
        load_agent("pg-ma", tmp_path / "missing.pt", env)


@pytest.mark.parametrize("name", ["random", "intelligent"])
def test_baselines_share_the_interface(env, name, tmp_path):
    agent = make_agent(name, env, seed=4)
    assert agent.learn(total_episodes=5) is agent  # baselines play and log, and do not train
    assert agent.episodes_done == 5 and len(agent.training_records) == 5
    path = agent.save(tmp_path / f"{name}.pt")
    again = load_agent(name, path, env)
    obs, _ = env.reset(seed=0)
    assert all(np.array_equal(agent.predict(obs), again.predict(obs)) for _ in range(10))
    with pytest.raises(CheckpointError, match=f"checkpoint of agent '{name}'"):
        load_agent("pg-ma", path, env)


def test_save_without_replay_memory_still_acts(env, tmp_path):
    agent = tiny("dueling-dqn-sa", env, learning_starts=20, train_freq=4, batch_size=16).learn(total_episodes=4)
    full, small = agent.save(tmp_path / "full.pt"), agent.save(tmp_path / "small.pt", resumable=False)
    assert small.stat().st_size < full.stat().st_size / 2
    again = load_agent("dueling-dqn-sa", small, env)
    assert len(again.memory) == 0 and len(load_agent("dueling-dqn-sa", full, env).memory) == len(agent.memory) > 0
    obs, _ = env.reset(seed=1)
    assert np.array_equal(again.predict(obs), agent.predict(obs))


def test_a2c_critic_update_is_the_same_in_one_pass_or_in_minibatches(env):
    agent = tiny("a2c-sa", env, minibatch=512)
    batch = _rollouts(agent, 2)
    one, chunked = copy.deepcopy(agent), copy.deepcopy(agent)
    chunked.config = type(agent.config)(**{**vars(agent.config), "minibatch": 7})
    assert sum(len(r.rewards) for r in batch) + 2 > 7
    one.update(batch)
    chunked.update(batch)
    a, b = params(one), params(chunked)
    assert all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)
    assert any(not torch.equal(a[k], params(agent)[k]) for k in a if k.startswith("critic."))


@pytest.mark.parametrize("name, kw", [
    ("pg-ma", {"episodes_per_update": 2}),  # updates at an episode's end (every second one)
    ("dueling-dqn-sa", {"learning_starts": 20, "train_freq": 4, "batch_size": 16, "target_update": 2}),  # while it plays
])
def test_interrupted_training_resumes_from_its_last_checkpoint(env, tmp_path, name, kw):
    """Killed in the middle of a run, a learner has a checkpoint of its last update point, and resumed from it
    ends with the parameters of an uninterrupted run, bit for bit; an off-policy learner, which updates while an
    episode plays rather than after it, is checkpointed too."""
    def crash(agent, record):
        if record.episode == 5:
            raise KeyboardInterrupt

    straight = tiny(name, env, seed=3, **kw).learn(total_episodes=8)
    with pytest.raises(KeyboardInterrupt):
        tiny(name, env, seed=3, **kw).learn(total_episodes=8, callback=crash, checkpoint_path=tmp_path / "ck.pt",
                                            checkpoint_every=2)
    resumed = load_agent(name, tmp_path / "ck.pt", env)
    assert resumed.episodes_done == 4 and resumed.updates_done > 0  # the checkpoint after episode 4's update(s)
    resumed.learn(total_episodes=8)
    assert resumed.updates_done == straight.updates_done
    a, b = params(straight), params(resumed)
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("name", ["pg-ma", "a2c-sa", "dueling-dqn-sa", "sb3-ppo"])
def test_learners_run_on_a_highway_adapter(name):
    from videodrive.envs.highway import TORCS_OVAL_ID

    e = gym.make(TORCS_OVAL_ID, w=W).unwrapped  # MultiDiscrete([3, 3])
    try:
        agent = make_agent(name, e, seed=0, preset="fast").learn(total_steps=20)
        assert (agent.n_speeds, agent.n_angles) == (3, 3) and agent.steps_done >= 20
        obs, _ = e.reset(seed=0)
        assert e.action_space.contains(agent.predict(obs))
    finally:
        e.close()


def test_a_checkpoint_written_mid_batch_resumes_exactly(env, tmp_path):
    """With a batch's episodes played one after the other (batched_play=False). Played side by side, a batch cut
    by a mid-batch checkpoint is played in two rounds, so its sampling differs (tests/test_fast_path.py resumes
    from the checkpoints the bench writes, after updates, exactly)."""
    straight = tiny("pg-sa", env, seed=5, episodes_per_update=3, batched_play=False).learn(total_episodes=6)
    first = tiny("pg-sa", env, seed=5, episodes_per_update=3, batched_play=False)
    first.learn(total_episodes=4, callback=lambda a, rec: a.save(tmp_path / "mid.pt") if rec.episode == 4 else None)
    resumed = load_agent("pg-sa", tmp_path / "mid.pt", env)  # saved with one episode of the second batch pending
    assert resumed.episodes_done == 4 and len(resumed.batch) == 1
    resumed.learn(total_episodes=6)
    a, b = params(straight), params(resumed)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_tensorboard_is_optional(env, tmp_path):
    agent = tiny("pg-ma", env)
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        with pytest.warns(UserWarning, match="tensorboard is not installed"):
            agent.learn(total_episodes=1, tensorboard_dir=tmp_path / "tb")
    else:
        agent.learn(total_episodes=1, tensorboard_dir=tmp_path / "tb")
        assert any((tmp_path / "tb").iterdir())
    assert agent.episodes_done == 1


# ------------------------------------------------- the actors' head at initialisation
@pytest.mark.parametrize("name", ["pg-ma", "a2c-sa"])
def test_a_small_actor_head_starts_the_policy_near_uniform_and_leaves_the_rest_as_it_was(env, name):
    """``actor_head_scale``: the logits layer scaled at initialisation, its bias zeroed, so every state's policy is
    near uniform; the other layers (and the critic) are the default initialisation's, unchanged."""
    plain, small = tiny(name, env), tiny(name, env, actor_head_scale=0.01)
    obs, _ = env.reset(seed=0)
    for actor in small.policy.actors:
        with torch.no_grad():
            p = small.policy.distribution(actor, *small.tensors(obs), small.prepared).probs
            q = plain.policy.distribution(actor, *plain.tensors(obs), plain.prepared).probs
        assert float(p.max() - p.min()) < 0.02 and float(small.policy.actors[actor].logits.bias.abs().max()) == 0.0
        assert float(q.max() - q.min()) > float(p.max() - p.min())
    a, b = params(plain), params(small)
    assert a.keys() == b.keys()
    for k in a:
        if ".logits." in k:
            assert torch.equal(b[k], a[k] * 0.01) if k.endswith("weight") else not b[k].any(), k
        else:
            assert torch.equal(a[k], b[k]), k


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), "small"])
def test_a_bad_actor_head_scale_is_one_clear_error(env, value):
    with pytest.raises(ConfigError, match="actor_head_scale"):
        tiny("a2c-ma", env, actor_head_scale=value)
