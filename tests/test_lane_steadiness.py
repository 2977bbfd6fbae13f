"""The steadiness of the lane edges at the agent row and the config key ``lane_edges`` (``docs/design.md#lane-edges``).

The measures are checked on hand-built sequences; the steady filter holds a one-frame flip and a switch that reverts,
takes a switch that lasts, keeps the pair it holds when the frame sees both an ego lane and the whole road, and is
causal; ``lane_edges="raw"``, the default, gives the env the cache's lane extremes unchanged.
"""

from __future__ import annotations


import gymnasium as gym
import numpy as np
import pytest
from helpers.toy import STRAIGHT_LANES, write_toy_clip

import videodrive.envs  # noqa: F401  (registers the envs)
from videodrive.envs import VIDEO_DRIVE_ID
from videodrive.envs import lane_steadiness as ls
from videodrive.envs.config import DEFAULT_CONFIG, make_config

W = 224.0
STRAIGHT = 8  # angle index of 90°


# ------------------------------------------------------------------ the measures
def test_a_one_frame_flip_is_a_frame_far_from_both_neighbours_that_agree():
    values = [60, 61, -40, 62, 63, 63, 200, 64]  # frame 2 flips; frame 6 flips, the last frame never does
    assert ls.one_frame_flips(values, W).tolist() == [False, False, True, False, False, False, True, False]
    assert ls.flip_share(values, W) == pytest.approx(2 / 8)


def test_a_step_or_neighbours_that_disagree_are_not_flips():
    assert not ls.one_frame_flips([60, 60, 60, 160, 160, 160], W).any()  # a change that lasts
    assert not ls.one_frame_flips([60, 160, 260], W).any()  # the neighbours differ by more than 0.1·w
    assert not ls.one_frame_flips([0.0, 0.1 * W, 0.0], W).any()  # exactly 0.1·w away is within it
    assert ls.flip_share([], W) == 0.0 and ls.flip_share([5.0, 90.0], W) == 0.0


def test_width_jumps_count_consecutive_frames_whose_width_changes_by_more_than_a_fifth_of_w():
    left = [60, 60, -50, -50, 60, 60]
    right = [160, 160, 280, 280, 160, 200]  # widths 100, 100, 330, 330, 100, 140
    assert ls.width_jumps(left, right, W).tolist() == [False, True, False, True, False]
    assert ls.width_jump_share(left, right, W) == pytest.approx(2 / 5)
    assert ls.width_jump_share([60], [160], W) == 0.0


# ------------------------------------------------------------------ the steady filter
NARROW, WIDE = [64.0, 160.0], [-57.0, 64.0, 160.0, 284.0]  # the ego lane's lines; the road's with them


def edges(xs: list[list[float]]) -> tuple[list[float], list[float]]:
    """The raw lane extremes of per-frame lane x's, as the cache's lane table forms them."""
    left = [min([x for x in f if x < W / 2], default=0.2 * W) for f in xs]
    right = [max([x for x in f if x >= W / 2], default=0.8 * W) for f in xs]
    return left, right


def steady(xs: list[list[float]], hold: int = ls.HOLD_FRAMES) -> tuple[list[float], list[float]]:
    return ls.steady_edges(xs, *edges(xs), W, hold=hold)


def test_steady_removes_a_one_frame_flip():
    xs = [WIDE] * 5 + [NARROW] + [WIDE] * 5  # the road's outer lines missed on frame 5 alone
    raw_l, raw_r = edges(xs)
    assert ls.one_frame_flips(raw_r, W)[5] and ls.width_jump_share(raw_l, raw_r, W) > 0
    left, right = steady(xs)
    assert left == [-57.0] * 11 and right == [284.0] * 11
    assert ls.flip_share(left, W) == ls.flip_share(right, W) == ls.width_jump_share(left, right, W) == 0.0


def test_steady_holds_a_switch_that_reverts_within_the_hold():
    xs = [NARROW] * 3 + [[30.0, 130.0]] * (ls.HOLD_FRAMES - 1) + [NARROW] * 3  # a left/right pair far from the held one
    left, right = steady(xs)
    assert left == [64.0] * len(xs) and right == [160.0] * len(xs)


def test_steady_keeps_a_lane_change_that_persists_taking_it_late():
    new = [20.0, 120.0]  # the lines one lane over, 44 px to the left: another pair
    xs = [NARROW] * 4 + [new] * 12
    left, right = steady(xs)
    taken = 4 + ls.HOLD_FRAMES - 1  # the hold-th frame of the new pair
    assert left[:taken] == [64.0] * taken and right[:taken] == [160.0] * taken
    assert left[taken:] == [20.0] * (len(xs) - taken) and right[taken:] == [120.0] * (len(xs) - taken)
    assert int(ls.width_jumps(left, right, W).sum()) == 0  # the width stays 96–100 px


def test_steady_keeps_the_ego_lane_it_holds_when_the_road_lines_come_and_go():
    xs = [NARROW] * 3 + ([WIDE] * 6 + [NARROW] * 2) * 4  # the raw width switches between 96 and 341 px
    raw_l, raw_r = edges(xs)
    assert int(ls.width_jumps(raw_l, raw_r, W).sum()) == 8
    left, right = steady(xs)
    assert set(left) == {64.0} and set(right) == {160.0}


def test_steady_follows_lines_that_move_within_the_tolerance():
    xs = [[64.0 + 2 * i, 160.0 + 2 * i] for i in range(20)]  # a drift of 2 px a frame
    left, right = steady(xs)
    assert left == [x for x, _ in xs] and right == [x for _, x in xs]


def test_steady_is_causal_and_leaves_no_flip():
    rng = np.random.default_rng(3)
    pool = [NARROW, WIDE, [30.0, 130.0], [64.0, 284.0], [], [150.0], [10.0, 64.0, 200.0]]
    xs = [pool[int(k)] for k in rng.integers(len(pool), size=300)]
    left, right = steady(xs)
    for cut in (1, 17, 150, 299):
        head_l, head_r = steady(xs[:cut])
        assert head_l == left[:cut] and head_r == right[:cut]  # frame i depends on frames 0..i only
    for hold in (2, 3, ls.HOLD_FRAMES):
        hl, hr = steady(xs, hold)
        assert not ls.one_frame_flips(hl, W).any() and not ls.one_frame_flips(hr, W).any()


def test_a_frame_without_lines_on_a_side_offers_that_sides_fallback():
    xs = [[90.0, 130.0]] * 2 + [[]] * 8  # no lane from frame 2 on: (0.2w, 0.8w), 45 px away, taken after the hold
    left, right = steady(xs)
    assert left[2 + ls.HOLD_FRAMES - 2] == 90.0 and right[2 + ls.HOLD_FRAMES - 2] == 130.0
    assert left[2 + ls.HOLD_FRAMES - 1] == pytest.approx(0.2 * W) and right[-1] == pytest.approx(0.8 * W)


def test_raw_is_the_extremes_unchanged_and_an_unknown_mode_is_refused():
    xs = [WIDE, NARROW, WIDE]
    raw_l, raw_r = edges(xs)
    assert ls.lane_edges("raw", xs, raw_l, raw_r, W) == (raw_l, raw_r)
    with pytest.raises(ValueError, match="lane_edges='wobbly'"):
        ls.lane_edges("wobbly", xs, raw_l, raw_r, W)


# ------------------------------------------------------------------ the config key
def test_the_default_is_raw():
    assert ls.LANE_EDGES == ("raw", "steady")
    assert DEFAULT_CONFIG["lane_edges"] == "raw" and make_config()["lane_edges"] == "raw"
    assert make_config({"lane_edges": "steady"})["lane_edges"] == "steady"


# ------------------------------------------------------------------ in the env
def flipping_lanes(i: int) -> list[np.ndarray]:
    """The toy's ego lines at 62 and 162, with the road's outer lines at −40 and 280 except on frame 12."""
    outer = [np.array([[-40.0, 223.0], [-40.0, 120.0]]), np.array([[280.0, 223.0], [280.0, 120.0]])]
    return list(STRAIGHT_LANES) if i == 12 else [outer[0], *STRAIGHT_LANES, outer[1]]


def play(video, cache, actions, **config):
    """Step the toy clip's test episode; its per-step (reward, l_lane, r_lane, termination), the env's edge tables
    and the cache's lane extremes at the agent row."""
    env = gym.make(VIDEO_DRIVE_ID, video=str(video), cache_dir=cache, mode="test", **config)
    env.reset(seed=0)
    out = []
    for action in actions:
        _, r, terminated, truncated, info = env.step(action)
        out.append((r, info["l_lane"], info["r_lane"], info["termination"]))
        if terminated or truncated:
            break
    u = env.unwrapped
    table = u.cache.lane_table(u.y_agent)
    tables = (list(u._left), list(u._right), table.left.tolist(), table.right.tolist())
    env.close()
    return out, tables


#: From x = 120 (the middle of −40 and 280) right at 10°, 5.67 px a frame, to x = 182.4 on frame 11, then straight:
#: the box lies right of the ego lane's right line (162) and inside the road.
RIGHT_OF_THE_EGO_LANE = [[5, 0], [5, 0], [1, 0]] + [[1, STRAIGHT]] * 30


def test_raw_changes_nothing_in_the_env(tmp_path, tmp_cache):
    video = write_toy_clip(tmp_path, tmp_cache, lanes=flipping_lanes)
    actions = [[3, STRAIGHT], [1, 10], [5, 6], [0, STRAIGHT]] + [[2, 9]] * 20
    default, (dl, dr, cl, cr) = play(video, tmp_cache, actions)
    raw, (rl, rr, _, _) = play(video, tmp_cache, actions, lane_edges="raw")
    assert raw == default and (rl, rr) == (dl, dr) == (cl, cr)  # the cache's lane extremes, as they are
    assert (dl[12], dr[12], dl[11], dr[11]) == (62.0, 162.0, -40.0, 280.0)


def test_steady_holds_the_flip_and_the_agent_stays_on_the_road(tmp_path, tmp_cache):
    video = write_toy_clip(tmp_path, tmp_cache, lanes=flipping_lanes)
    raw, _ = play(video, tmp_cache, RIGHT_OF_THE_EGO_LANE)
    steady, (sl, sr, _, _) = play(video, tmp_cache, RIGHT_OF_THE_EGO_LANE, lane_edges="steady")
    assert len(raw) == 4 and raw[-1][1:] == (62.0, 162.0, "off_road")  # the flip frame 12 ends it
    assert steady[-1][3] == "end_of_chunk" and {(lo, hi) for _, lo, hi, _ in steady} == {(-40.0, 280.0)}
    assert set(sl) == {-40.0} and set(sr) == {280.0}
    env = gym.make(VIDEO_DRIVE_ID, video=str(video), cache_dir=tmp_cache, lane_edges="steady")
    assert env.unwrapped.config["lane_edges"] == "steady"  # the resolved config a run records
    env.close()


# ------------------------------------------------------------------ in the perception report
def test_the_perception_evaluation_reports_both_measures_per_clip(tmp_path, tmp_cache):
    from videodrive.envs.perception.evaluate import clip_lane_stats
    from videodrive.envs.sources import open_source

    video = write_toy_clip(tmp_path, tmp_cache, lanes=flipping_lanes)
    s = clip_lane_stats(open_source(str(video), "auto", w=224, cache_dir=tmp_cache))
    assert s["flip_rate"] == {"left": pytest.approx(1 / 40), "right": pytest.approx(1 / 40)}  # frame 12, of 40
    assert s["width_jump_rate"] == pytest.approx(2 / 39)  # into frame 12 and out of it
    # the edges the env plays with lane_edges="steady" hold the flip: neither measure finds it
    assert s["steady_flip_rate"] == {"left": 0.0, "right": 0.0} and s["steady_width_jump_rate"] == 0.0
