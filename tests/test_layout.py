"""The shared observation/action layout and the flattening wrapper."""

import gymnasium as gym
import numpy as np
import pytest

from videodrive.envs import layout
from videodrive.envs.errors import ActionError
from videodrive.envs.wrappers import FlattenAction


def test_angles_are_the_papers_17():
    assert layout.ANGLES_DEG == (10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 110, 120, 130, 140, 150, 160, 170)
    assert layout.ANGLES_DEG[layout.STRAIGHT_INDEX] == 90
    assert [layout.angle_index(a) for a in (10, 50, 90, 130, 170, 0, 200)] == [0, 4, 8, 12, 16, 0, 16]


def test_flatten_order_is_speed_major_and_round_trips():
    assert layout.flatten_action(0, 0) == 0
    assert layout.flatten_action(0, 16) == 16
    assert layout.flatten_action(1, 0) == 17
    assert layout.flatten_action(5, 16) == 101
    assert layout.unflatten_action(17) == (1, 0)
    assert layout.unflatten_action(101) == (5, 16)
    for i in range(6 * 17):
        assert layout.flatten_action(*layout.unflatten_action(i)) == i


def test_scalars_normalise_and_decode():
    s = layout.Scalars(x=112.0, f=3, theta=90.0, l_lane=44.8, r_lane=179.2, theta_lane=80.0)
    v = layout.encode_scalars(s, 224, 5)
    assert v.dtype == np.float32
    assert v == pytest.approx([0.5, 0.6, 0.5, 0.2, 0.8, 80 / 180])
    assert layout.decode_scalars(v, 224, 5) == pytest.approx(tuple(s), abs=1e-4)
    out = layout.encode_scalars(layout.Scalars(112, 3, 90, -30, 300, 80), 224, 5)
    assert out[3] == 0.0 and out[4] == 1.0  # clipped into the observation space


def test_steer_index_for_coarse_steering():
    assert [layout.steer_index(a, 3) for a in (50, 90, 130)] == [0, 1, 2]
    assert layout.steer_index(50) == 4


class _Echo(gym.Env):
    """Records the action it is given."""

    action_space = layout.action_space(6)
    observation_space = layout.observation_space(8, 8)

    def reset(self, *, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        self.last = action
        return self.observation_space.sample(), 0.0, False, False, {}


def test_flatten_wrapper_both_ways():
    env = FlattenAction(_Echo())
    assert env.action_space == gym.spaces.Discrete(102)
    env.reset()
    for i in (0, 16, 17, 50, 101):
        env.step(i)
        f, a = env.unwrapped.last
        assert (f, a) == layout.unflatten_action(i)
        assert env.reverse_action(env.unwrapped.last) == i
    with pytest.raises(ActionError, match="out of range 0..101"):
        env.step(102)
