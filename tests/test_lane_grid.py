"""The lane grid (envs/perception/lane_grid.py) on lines drawn from the flat-road model itself."""

from __future__ import annotations

import numpy as np
import pytest

from videodrive.envs import mdp
from videodrive.envs.perception.lane_grid import LaneGrid, fill_gaps, grid_spacing, line_between, symmetric_set

W = 224
V0 = 123.2  # horizon row
ROWS = np.linspace(215.0, 140.0, 8)  # near to far


def road_line(b: float, *, a: float = 112.0, c: float = 0.0, rows: np.ndarray = ROWS) -> np.ndarray:
    """A line of a flat road, u = A + B·d + C/d (d = rows below the horizon), as a K×2 polyline."""
    d = rows - V0
    return np.stack([a + b * d + c / d, rows], 1).astype(np.float32)


#: A three-lane road bending left (C < 0), the car in the middle lane: four lines, ego pair in the middle.
#: At the grid row (0.9·w) they sit about 52 px apart, as on the synthetic clips.
B_LINES = (-0.99, -0.33, 0.33, 0.99)
BEND = -400.0


def lines(*which: int, c: float = BEND) -> list[np.ndarray]:
    return [road_line(B_LINES[i], c=c) for i in which]


def x_at(lane: np.ndarray, y: float = 0.9 * W) -> float:
    return mdp.lane_x_at_row(lane, y)


def trained_grid(**kw) -> LaneGrid:
    grid = LaneGrid(W, **kw)
    for _ in range(12):
        grid(lines(0, 1, 2, 3))
    return grid


def test_the_line_between_two_road_lines_is_the_road_line_between_them():
    middle = line_between(road_line(-0.98, c=BEND), road_line(0.98, c=BEND), 0.5)
    np.testing.assert_allclose(middle, road_line(0.0, c=BEND), atol=1e-3)
    third = line_between(road_line(-0.99, c=BEND), road_line(0.99, c=BEND), 1 / 3)
    np.testing.assert_allclose(third[:, 0], road_line(-0.33, c=BEND)[:, 0], atol=1e-3)


def test_line_between_lanes_of_different_extent_covers_the_shorter_rows():
    long, short = road_line(-0.5), road_line(0.5, rows=np.linspace(210.0, 170.0, 8))
    out = line_between(long, short, 0.5)
    assert out[0, 1] == pytest.approx(215.0) and out[-1, 1] == pytest.approx(170.0)
    np.testing.assert_allclose(out[:, 0], road_line(0.0, rows=out[:, 1])[:, 0], atol=1e-3)  # straight: exact


def test_spacing_is_the_single_lane_gap_among_double_ones():
    assert grid_spacing([52, 51, 104, 53, 156, 52, 105]) == pytest.approx(52.0)


def test_fill_adds_the_missed_line_of_a_double_gap_and_nothing_outside():
    found = lines(0, 1, 3)  # the ego lane's right line missed
    xs = np.array([x_at(l) for l in found])
    spacing = float(np.diff([x_at(l) for l in lines(0, 1, 2, 3)]).mean())
    out, out_x = fill_gaps(found, xs, spacing, W / 2)
    assert len(out) == 4
    np.testing.assert_allclose(out[2], lines(2)[0], atol=0.05)
    assert out_x.min() == pytest.approx(xs.min()) and out_x.max() == pytest.approx(xs.max())


def test_fill_leaves_a_gap_that_is_not_a_whole_number_of_spacings():
    found = [road_line(-0.33), road_line(0.33 + 0.33)]  # 1.5 spacings apart
    xs = np.array([x_at(l) for l in found])
    spacing = x_at(road_line(0.33)) - x_at(road_line(-0.33))
    out, _ = fill_gaps(found, xs, spacing, W / 2)
    assert len(out) == 2


def test_fill_adds_no_line_under_the_car():
    # Two lines a double gap apart around the centre: the line between them would run under the car.
    found = [road_line(-0.66), road_line(0.66)]
    xs = np.array([x_at(l) for l in found])
    spacing = (xs[1] - xs[0]) / 2
    assert abs((xs[0] + xs[1]) / 2 - W / 2) < 0.25 * spacing
    out, _ = fill_gaps(found, xs, spacing, W / 2)
    assert len(out) == 2


def test_symmetric_set_keeps_mirrored_pairs_and_drops_lines_off_the_grid():
    s = 52.0
    ego_left, ego_right = 86.0, 138.0
    assert symmetric_set(np.array([34.0, ego_left, ego_right, 190.0]), W / 2, s, 4) == [0, 1, 2, 3]
    # The left road edge, the ego lane's left line, the right road edge: the ego pair is incomplete, the outer pair is not.
    assert symmetric_set(np.array([34.0, ego_left, 190.0]), W / 2, s, 4) == [0, 2]
    # A shoulder's edge 15 px outside the left road edge is off the grid.
    assert symmetric_set(np.array([19.0, 34.0, ego_left, ego_right, 190.0]), W / 2, s, 4) == [1, 2, 3, 4]
    # max_lanes bounds the pairs, nearest first.
    assert symmetric_set(np.array([34.0, ego_left, ego_right, 190.0]), W / 2, s, 2) == [1, 2]
    # All lines on one side: no pair.
    assert symmetric_set(np.array([34.0, ego_left]), W / 2, s, 4) is None


def test_grid_passes_lanes_unchanged_until_it_has_learned_the_spacing():
    grid = LaneGrid(W, min_gaps=10)
    first = lines(0, 1, 3)
    assert grid(first) == sorted(first, key=x_at)  # 2 gaps seen: too few
    assert grid.spacing is None


def test_grid_recovers_the_four_lines_theta_lane_of_a_lopsided_frame_on_a_curve():
    truth = mdp.frame_lane_angle(lines(0, 1, 2, 3))
    lopsided = lines(1, 3)  # the ego lane's left line and the right road edge: a typical night frame
    assert abs(mdp.frame_lane_angle(lopsided) - truth) > 5.0  # what the env would get without the grid
    grid = trained_grid()
    assert grid.spacing == pytest.approx(x_at(lines(2)[0]) - x_at(lines(1)[0]), rel=1e-3)
    out = grid(lopsided)  # the right ego line is filled in; the lone right edge then has no mirror and goes
    assert len(out) == 2
    np.testing.assert_allclose(out[1], lines(2)[0], atol=0.05)
    assert abs(mdp.frame_lane_angle(out) - truth) < abs(mdp.frame_lane_angle(lopsided) - truth) / 3


def test_grid_drops_a_shoulder_edge_and_keeps_the_road_lines():
    grid = trained_grid()
    shoulder = road_line(B_LINES[0] - 0.3, c=BEND)  # 0.45 spacings outside the left edge
    out = grid([shoulder, *lines(0, 1, 2, 3)])
    assert len(out) == 4
    for got, want in zip(out, lines(0, 1, 2, 3)):
        np.testing.assert_allclose(got, want)


def test_grid_steps_can_be_switched_off():
    found = lines(1, 3)
    grid = trained_grid(fill=False, symmetric=False)
    assert [x_at(l) for l in grid(found)] == [x_at(l) for l in found]


def test_the_lane_backends_take_the_grid_options_and_reject_non_booleans():
    from videodrive.envs.errors import ConfigError
    from videodrive.envs.perception.base import Backends

    lanes = Backends.build({"lanes": {"name": "hough", "grid_fill": False}}, W).lanes
    assert lanes.options["grid_fill"] is False and lanes.options["grid_symmetric"] is True
    with pytest.raises(ConfigError, match="grid_symmetric"):
        Backends.build({"lanes": {"name": "hough", "grid_symmetric": "no"}}, W)
