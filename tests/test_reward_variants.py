"""The config key ``reward`` of VideoDrive-v0: the paper's reward and the variants that pay for road covered.

Each variant is checked against its formula (``docs/design.md#reward-variants``) on plain numbers and on the toy
clip; ``paper`` is the default and gives the rewards of :func:`mdp.step_reward`; an unknown name or another type is
one :class:`ConfigError`; a run records the key in its config.json, and ``videodrive report --compare`` names it.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import gymnasium as gym
import pytest
from helpers.sealed_store import PROFILE, SEEDS, add_run, make_store
from helpers.toy import write_toy_clip

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.bench import cli
from videodrive.bench.compare import compare_stores, markdown
from videodrive.bench.store import ResultStore
from videodrive.envs import VIDEO_DRIVE_ID, driving, layout, mdp
from videodrive.envs.config import DEFAULT_CONFIG, REWARDS, make_config

RW = mdp.RewardWeights()
STRAIGHT = 8  # angle index of 90°
V_REF = driving.video_reference_speed(5)  # 3 frames a step


def call(name: str, *, m=0.0, m_next=0.0, f=0, f_next=3, lane=1.0, advanced=None, available=99, termination=None,
         rw=RW) -> float:
    advanced = f_next if advanced is None else advanced
    return mdp.REWARDS[name](m, m_next, f, f_next, 5, lane, advanced, available, V_REF, termination, rw)


# ------------------------------------------------------------------ the formulas
def test_the_rewards_by_name_and_the_default():
    assert tuple(mdp.REWARDS) == REWARDS == ("paper", "frames", "progress")
    assert DEFAULT_CONFIG["reward"] == "paper" and make_config()["reward"] == "paper"


@pytest.mark.parametrize("m, m_next, f, f_next, lane", [(0.1, 0.3, 1, 3, 0.5), (0.3, 0.3, 1, 3, 0.5),
                                                        (0.0, 0.4, 0, 5, 0.8), (0.0, 0.0, 4, 0, -0.3)])
def test_paper_is_the_papers_step_reward(m, m_next, f, f_next, lane):
    assert call("paper", m=m, m_next=m_next, f=f, f_next=f_next, lane=lane, termination=mdp.COLLISION) == \
        mdp.step_reward(m, m_next, f, f_next, 5, lane, RW)


def test_frames_weights_the_lane_term_by_the_frames_advanced_over_the_reference_speed():
    # below the threshold: α(f′ − f)/f_max + β·lane·a/v_ref − δ·M′
    assert call("frames", m=0.1, m_next=0.3, f=1, f_next=3, lane=0.5) == pytest.approx(2 / 5 + 0.5 - 0.03)
    assert call("frames", f=3, f_next=1, lane=0.9) == pytest.approx(-2 / 5 + 0.9 / 3)
    assert call("frames", f=0, f_next=0, lane=0.9, m_next=0.1) == pytest.approx(-0.01)  # no advance, no lane reward
    # on the chunk's last frame the step advances fewer frames than f′: the lane term pays for those
    assert call("frames", f=3, f_next=5, advanced=2, lane=0.6) == pytest.approx(2 / 5 + 0.6 * 2 / 3)
    # at or above the threshold the speed and lane terms change sign, as in the paper's
    assert call("frames", m=0.3, m_next=0.3, f=1, f_next=3, lane=0.5) == pytest.approx(-2 / 5 - 0.5 - 0.03)
    # at the reference speed it is the paper's reward
    assert call("frames", m=0.05, m_next=0.1, f=2, f_next=3, lane=0.7) == pytest.approx(
        mdp.step_reward(0.05, 0.1, 2, 3, 5, 0.7, RW))


def test_frames_pays_a_chunk_of_road_the_same_lane_reward_at_any_speed():
    """Crossing 99 frames in the lane's middle: the lane reward sums to 33 at 1, 3 or 5 frames a step (the paper's
    sums to the number of steps, 99 at a crawl against 33 at the rule's speed)."""
    def crossing(name: str, speed: int) -> float:
        steps, total, f = math.ceil(99 / speed), 0.0, speed  # already at speed: no speed-change term
        for k in range(steps):
            total += call(name, f=f, f_next=speed, advanced=min(speed, 99 - k * speed), lane=1.0)
        return total

    assert [round(crossing("frames", v), 9) for v in (1, 3, 5)] == [33.0, 33.0, 33.0]
    assert [crossing("paper", v) for v in (1, 3, 5)] == [99.0, 33.0, 20.0]


def test_progress_is_route_gained_times_lane_times_clearance():
    assert call("progress", f_next=3, available=99, lane=0.8, m_next=0.25) == pytest.approx(3 / 99 * 0.8 * 0.75)
    assert call("progress", lane=-0.4) == 0.0  # a lane factor below 0 pays nothing, takes nothing
    assert call("progress", lane=1.5, rw=mdp.RewardWeights(mu=2.0)) == pytest.approx(3 / 99)  # the factor is ≤ 1
    # no speed term, no sign flip at a high intersection, no δ·M′ term: only the clearance factor
    assert call("progress", m=0.9, m_next=0.3, f=5, f_next=3) == pytest.approx(3 / 99 * 0.7)
    assert call("progress", f_next=0) == 0.0 and call("progress", available=0) == 0.0  # nothing gained
    for ending in (mdp.COLLISION, mdp.OFF_ROAD, mdp.REST):
        assert call("progress", termination=ending) == pytest.approx(3 / 99 - mdp.INFRACTION_PENALTY)
    assert call("progress", termination=mdp.END_OF_CHUNK) == pytest.approx(3 / 99)


def test_progress_over_a_whole_route_sums_to_its_completion():
    """A route driven to its end in the lane's middle, clear of everything, pays 1 at any speed."""
    for speed in (1, 3, 5):
        total, done = 0.0, 0
        while done < 99:
            a = min(speed, 99 - done)
            total += call("progress", f_next=speed, advanced=a, available=99)
            done += a
        assert total == pytest.approx(1.0)


# ------------------------------------------------------------------ the config rule


@pytest.mark.parametrize("name", REWARDS)
def test_a_valid_reward_is_passed_on(name):
    assert make_config({"reward": name})["reward"] == name


# ------------------------------------------------------------------ in the env
@pytest.fixture
def toy(tmp_path, tmp_cache):
    return write_toy_clip(tmp_path, tmp_cache), tmp_cache  # 40 frames, straight lanes at 62 and 162, no objects


def play(toy, reward: str | None, actions, **config):
    video, cache = toy
    extra = {} if reward is None else {"reward": reward}
    env = gym.make(VIDEO_DRIVE_ID, video=str(video), cache_dir=cache, mode="test", **extra, **config)
    env.reset(seed=0)
    out = []
    for action in actions:
        _, r, terminated, truncated, info = env.step(action)
        out.append((r, info))
        if terminated or truncated:
            break
    env.close()
    return out


ACTIONS = [[3, STRAIGHT], [1, STRAIGHT], [5, layout.angle_index(80)], [0, STRAIGHT], [4, STRAIGHT]] + [[5, STRAIGHT]] * 8


def test_the_default_is_the_paper_reward_bit_for_bit(toy):
    default, paper = play(toy, None, ACTIONS), play(toy, "paper", ACTIONS)
    assert [r for r, _ in default] == [r for r, _ in paper]
    assert default[0][0] == pytest.approx(1.6)  # (3 − 0)/5 + 1, as tests/test_env.py has it


def test_the_env_pays_each_variant_by_its_formula(toy):
    frames, progress = play(toy, "frames", ACTIONS), play(toy, "progress", ACTIONS)
    assert frames[0][0] == pytest.approx(3 / 5 + 1.0)  # at the reference speed: the paper's 1.6
    assert frames[1][0] == pytest.approx(-2 / 5 + 1 / 3)  # slowing to 1: a third of the lane term
    assert frames[3][0] == pytest.approx(-5 / 5 + 0.0)  # standing still: no lane term
    available = 39  # the test plays the whole 40-frame clip from frame 0
    assert progress[0][0] == pytest.approx(3 / available)
    assert progress[1][0] == pytest.approx(1 / available)
    assert progress[3][0] == 0.0
    assert sum(r for r, _ in progress) == pytest.approx(progress[-1][1]["driving"]["route_completion"], abs=0.05)
    assert progress[-1][1]["termination"] == mdp.END_OF_CHUNK


def test_the_progress_reward_charges_an_infraction_ending(toy):
    """Standing still past the rest limit ends the episode with the fixed penalty."""
    out = play(toy, "progress", [[0, STRAIGHT]] * 10)
    assert out[-1][1]["termination"] == mdp.REST and len(out) == 6
    assert [r for r, _ in out] == [0.0] * 5 + [-mdp.INFRACTION_PENALTY]


# ------------------------------------------------------------------ recorded and compared
SMOKE = Path(__file__).resolve().parents[1] / "bench" / "profiles" / "smoke.toml"


def smoke_store(tmp_path: Path, reward: str, cache: Path) -> Path:
    """`videodrive bench --profile smoke --envs synthetic:straight-day --agents pg-ma --seeds 1 --episodes 5` with
    ``reward`` set in the profile's env_config (a copy of smoke.toml, under its name)."""
    folder = tmp_path / f"profile-{reward}"
    folder.mkdir()
    text = SMOKE.read_text().replace("env_config = { w = 64, max_chunks = 4 }",
                                     f'env_config = {{ w = 64, max_chunks = 4, reward = "{reward}" }}')
    assert f'reward = "{reward}"' in text
    (folder / "smoke.toml").write_text(text)
    results = tmp_path / f"results-{reward}"
    code = cli.main(["bench", "--profile", str(folder / "smoke.toml"), "--envs", "synthetic:straight-day", "--agents",
                     "pg-ma", "--seeds", "1", "--episodes", "5", "--results", str(results), "--reports",
                     str(tmp_path / f"reports-{reward}"), "--cache-dir", str(cache), "--no-progress"])
    assert code == 0
    return results


def test_a_run_records_the_reward_and_the_comparison_names_it(tmp_path, session_cache):
    paper, frames = smoke_store(tmp_path, "paper", session_cache), smoke_store(tmp_path, "frames", session_cache)
    (run_a,), (run_b,) = ResultStore(paper).runs(), ResultStore(frames).runs()
    assert run_a.config()["env_config"]["reward"] == "paper" and run_b.config()["env_config"]["reward"] == "frames"
    c = compare_stores(paper, frames)
    (pair,) = c.pairs
    differing, _expected = pair.config_differences()
    assert differing == {"env_config.reward": ("paper", "frames"), "profile.env_config.reward": ("paper", "frames")}
    assert not pair.bitwise  # another reward: other rewards
    text = markdown(c)
    assert "| `env_config.reward` | `paper` | `frames` | 1: " in text and "1 differ in config" in text


@pytest.mark.parametrize("recorded, differs", [("paper", False), ("progress", True)])
def test_a_record_made_before_the_key_reads_as_the_paper_reward(tmp_path, recorded, differs):
    """Runs recorded before ``reward`` existed were paid the paper's reward: a record of ``paper`` pairs with them,
    another variant differs, named."""
    a = make_store(tmp_path / "a", envs=("synthetic:straight-day",))
    shutil.copytree(a.root, tmp_path / "b")
    b = ResultStore(tmp_path / "b")
    for seed in SEEDS:
        add_run(b, "synthetic:straight-day", "pg-ma", seed,
                config={"env_config": {"w": 64, "reward": recorded}, "profile": PROFILE})
    learner = [p.config_differences()[0] for p in compare_stores(a.root, b.root).pairs if p.a.key.agent == "pg-ma"]
    assert len(learner) == 3
    assert all(d == ({"env_config.reward": ("(absent)", recorded)} if differs else {}) for d in learner)
