"""Acting on one map with numpy gives torch's logits within rounding, and a learner the same training bit for bit.

:mod:`videodrive.agents.numpy_acting` computes the networks' outputs for acting in numpy on views of the torch
parameters; :func:`videodrive.agents.sampling.pick_approximate` decides from them, and from torch's near a tie.
Checked here: the logits of the fast, lean and paper networks (joint and factored actors, fresh and after Adam
steps and a loaded state, which the views follow in place); where numpy acts and where torch does; and that A2C-MA,
A2C-SA, PG-MA and Dueling DQN trained with it end with the parameters, rewards, torch generator and numpy RNG
states of the same runs acted in torch.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import videodrive.envs  # noqa: F401
from videodrive.agents import make_agent, numpy_acting
from videodrive.agents.dqn import DuelingQNetwork
from videodrive.agents.network import NetworkConfig, prepare_maps
from videodrive.agents.numpy_acting import MAX_COLUMNS, NumpyActing, first_columns_size, im2col_index
from videodrive.agents.policy import ActorSet
from videodrive.agents.presets import FAST_NETWORK, LEAN_NETWORK
from videodrive.agents.returns import dueling_q
from videodrive.envs import VIDEO_DRIVE_ID

pytestmark = pytest.mark.usefixtures("one_torch_thread")

NETWORKS = {"fast": FAST_NETWORK, "lean": LEAN_NETWORK, "paper": NetworkConfig()}


def _observations(config: NetworkConfig, batch: int, side: int = 224, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    maps = torch.randint(0, 256, (batch, 2, side, side), dtype=torch.uint8, generator=g)
    return prepare_maps(maps, config.pool_input), torch.randn(batch, 6, generator=g) * 3


def _assert_logits_close(actors: ActorSet, prepared: torch.Tensor, scalars: torch.Tensor) -> None:
    fast = numpy_acting.NumpyActors(actors.numpy_acting.heads, tuple(prepared.shape[1:]))
    approximate = fast.logits(prepared.numpy(), scalars.numpy())
    with torch.no_grad():
        for name in actors.actors:
            exact = actors.logits(name, prepared, scalars, prepared=True).numpy()
            assert approximate[name].shape == exact.shape
            np.testing.assert_allclose(approximate[name], exact, rtol=1e-5, atol=1e-5, err_msg=name)


def test_im2col_index_gives_torch_convolution():
    x = torch.randn(3, 11, 13)
    conv = torch.nn.Conv2d(3, 4, 5, stride=2)
    index, oh, ow = im2col_index(3, 11, 13, 5, 2)
    columns = x.numpy().reshape(-1)[index]
    out = conv.weight.detach().numpy().reshape(4, -1) @ columns + conv.bias.detach().numpy()[:, None]
    np.testing.assert_allclose(out.reshape(4, oh, ow), conv(x[None])[0].detach().numpy(), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("factored", [True, False], ids=["factored", "joint"])
@pytest.mark.parametrize("network", list(NETWORKS))
def test_numpy_logits_are_torch_logits(network, factored):
    config = NETWORKS[network]
    torch.manual_seed(3)
    actors = ActorSet((2, 224, 224), 3, 5, factored, config)
    for batch in (1, 3):
        _assert_logits_close(actors, *_observations(config, batch, seed=batch))


@pytest.mark.parametrize("network", ["fast", "lean"])
def test_numpy_q_values_are_torchs(network):
    config = NETWORKS[network]
    torch.manual_seed(6)
    q = DuelingQNetwork((2, 224, 224), 15, config)
    prepared, scalars = _observations(config, 1, seed=7)
    fast = NumpyActing({"value": (q.torso, q.value), "advantage": (q.torso, q.advantage)}).for_maps(prepared)
    assert fast is not None and len(fast.torsos) == 1  # the two streams share the torso's features
    streams = fast.logits(prepared.numpy(), scalars.numpy())
    approximate = dueling_q(torch.from_numpy(streams["value"]), torch.from_numpy(streams["advantage"]))
    with torch.no_grad():
        np.testing.assert_allclose(approximate.numpy(), q.forward_prepared(prepared, scalars).numpy(), rtol=1e-5, atol=1e-5)


def test_the_views_follow_adam_steps_and_a_loaded_state():
    torch.manual_seed(4)
    actors = ActorSet((2, 96, 96), 3, 5, True, LEAN_NETWORK)
    prepared, scalars = _observations(LEAN_NETWORK, 1, side=96)
    kept = actors.numpy_acting.for_maps(prepared)
    assert kept is not None
    before = kept.logits(prepared.numpy(), scalars.numpy())["speed"].copy()
    optimiser = torch.optim.Adam(actors.parameters(), lr=1e-2, fused=True)
    for _ in range(3):
        optimiser.zero_grad()
        sum(actors.logits(n, prepared, scalars, prepared=True).pow(2).sum() for n in actors.actors).backward()
        optimiser.step()
    assert actors.numpy_acting.for_maps(prepared) is kept  # the same views, updated in place
    assert not np.allclose(kept.logits(prepared.numpy(), scalars.numpy())["speed"], before)  # the steps moved them
    _assert_logits_close(actors, prepared, scalars)
    other = ActorSet((2, 96, 96), 3, 5, True, LEAN_NETWORK)
    actors.load_state_dict(other.state_dict())
    assert actors.numpy_acting.for_maps(prepared) is kept
    np.testing.assert_allclose(kept.logits(prepared.numpy(), scalars.numpy())["speed"],
                               other.logits("speed", prepared, scalars, prepared=True).detach().numpy(), rtol=1e-5, atol=1e-6)


def test_where_numpy_acts():
    lean = ActorSet((2, 224, 224), 3, 5, True, LEAN_NETWORK)
    one, _ = _observations(LEAN_NETWORK, 1)
    assert lean.numpy_acting.for_maps(one) is not None
    assert lean.numpy_acting.for_maps(torch.cat([one, one])) is None  # a batch: torch's convolutions are cheaper
    paper = ActorSet((2, 224, 224), 3, 5, True, NetworkConfig())
    full, _ = _observations(NetworkConfig(), 1)
    assert first_columns_size(paper.actors["speed"].torso, tuple(full.shape[1:])) > MAX_COLUMNS
    assert paper.numpy_acting.for_maps(full) is None
    fast = ActorSet((2, 224, 224), 3, 5, True, FAST_NETWORK)
    assert fast.numpy_acting.for_maps(_observations(FAST_NETWORK, 1)[0]) is not None
    lean.to(memory_format=torch.channels_last)  # conv weights without a numpy view
    assert lean.numpy_acting.for_maps(one) is None


def _train(name: str, env, episodes: int, numpy_acts: bool, monkeypatch, **overrides) -> tuple:
    calls = []
    real = NumpyActing.for_maps

    def counted(self, prepared):
        found = real(self, prepared) if numpy_acts else None
        calls.append(found is not None)
        return found

    with monkeypatch.context() as patch:
        patch.setattr(NumpyActing, "for_maps", counted)
        agent = make_agent(name, env, seed=5, preset="fast", network=LEAN_NETWORK, **overrides)
        agent.learn(total_episodes=episodes)
    parameters = [p.detach().clone() for m in agent.modules().values() for p in m.parameters()]
    return (parameters, [(r.reward, r.steps) for r in agent.training_records], agent.generator.get_state(), sum(calls),
            agent.rng.bit_generator.state)


#: (learner, episodes, the fewest steps numpy must act on, overrides): PG-MA plays its first batch of 5 side by side
#: (torch acts on a batch) and its sixth episode alone; Dueling DQN acts greedily (ε falls fast here) and updates
#: from its second episode on.
RUNS = [("a2c-ma", 12, 100, {}), ("a2c-sa", 8, 50, {}), ("pg-ma", 6, 5, {}),
        ("dueling-dqn-sa", 12, 100, {"eps_decay_steps": 100, "learning_starts": 50, "train_freq": 4, "batch_size": 16})]


@pytest.mark.parametrize("name, episodes, numpy_steps, overrides", RUNS, ids=[run[0] for run in RUNS])
def test_training_with_numpy_acting_is_torchs_bit_for_bit(name, episodes, numpy_steps, overrides, session_cache,
                                                          monkeypatch):
    env = gym.make(VIDEO_DRIVE_ID, video="synthetic:curved-day", w=96, max_chunks=6, cache_dir=session_cache).unwrapped
    torch_run = _train(name, env, episodes, False, monkeypatch, **overrides)
    numpy_run = _train(name, env, episodes, True, monkeypatch, **overrides)
    assert torch_run[3] == 0 and numpy_run[3] >= numpy_steps  # numpy acted
    assert numpy_run[1] == torch_run[1]
    assert torch.equal(numpy_run[2], torch_run[2]) and numpy_run[4] == torch_run[4]
    assert all(torch.equal(a, b) for a, b in zip(numpy_run[0], torch_run[0]))
