"""The re-projection of a frame's perception to a camera moved across the road (envs/view.py), checked against the
pinhole formula Δu = −f·d/Z and against the synthetic world rendered at the moved pose (bench/view_check.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from videodrive.bench import cli, view_check
from videodrive.envs import mdp, view
from videodrive.envs.camera import normalised_inverse_depth
from videodrive.envs.loop import pose
from videodrive.envs.loop.scene import Scene
from videodrive.envs.synth.scenarios import CAMERA, LANE_WIDTH_M, SCENARIOS

W = 224
Y_AGENT = mdp.agent_row(W, 40.0)
Z_NEAR = view.bottom_row_depth(CAMERA, W)


@pytest.fixture(scope="module")
def truth():
    """One frame of straight-day's ground truth with vehicles in it, and its scene and world."""
    scene = Scene(SCENARIOS["straight-day"], 0, W, [0])
    world = scene.recorded(0)
    frame = scene.truth(world, world.x_cam)
    assert len(frame.boxes) > 0 and frame.seg.any()
    return scene, world, frame


def test_at_zero_offset_the_reprojection_is_the_identity(truth):
    _, _, frame = truth
    maps = frame.perception().maps()
    shifts = view.map_shifts(maps[0], CAMERA, W, Z_NEAR, 0.0)
    warped, known = view.warp_maps(maps, shifts)
    assert not shifts.any() and known.all()
    assert warped.dtype == np.uint8 and np.array_equal(warped, maps)
    assert np.array_equal(view.shift_boxes(frame.boxes, CAMERA, W, 0.0), frame.boxes.astype(np.float64))
    for a, b in zip(view.shift_lanes(frame.lanes, CAMERA, W, 0.0), frame.lanes):
        assert np.array_equal(a, b)
    assert view.shift_xs([10.0, 100.0], CAMERA, W, Y_AGENT, 0.0).tolist() == [10.0, 100.0]


def test_a_ground_point_moves_by_minus_f_d_over_z():
    """A road point at lateral X, depth Z projects to u = cx + f·X/Z; the camera moved d to the right sees it at
    cx + f·(X − d)/Z: the shift the functions give, in w×w pixels."""
    d, x_m, z_m = 1.3, -2.0, 17.0
    u, v = CAMERA.project(np.array([x_m]), np.array([z_m]))
    u_moved, v_moved = CAMERA.project(np.array([x_m - d]), np.array([z_m]))
    assert v_moved == v
    expected = (u_moved - u)[0] * W / CAMERA.width
    assert expected == pytest.approx(-CAMERA.focal_px * d / z_m * W / CAMERA.width)
    y = v[0] * W / CAMERA.height  # its row in the w×w frame, where the road is at depth Z
    assert float(view.row_depth(CAMERA, W, y)) == pytest.approx(z_m)
    assert float(view.image_shift(CAMERA, W, z_m, d)) == pytest.approx(expected)
    assert view.shift_xs([50.0], CAMERA, W, y, d)[0] == pytest.approx(50.0 + expected)
    lane = np.array([[60.0, y], [70.0, 150.0]])
    assert view.shift_lanes([lane], CAMERA, W, d)[0][0, 0] == pytest.approx(60.0 + expected)
    box = np.array([[40.0, y - 20.0, 80.0, y]])  # standing on the road at that row
    moved = view.shift_boxes(box, CAMERA, W, d)[0]
    assert moved[[0, 2]] == pytest.approx([40.0 + expected, 80.0 + expected]) and list(moved[[1, 3]]) == [y - 20.0, y]
    # the map's pixel of that depth moves by the same amount (up to the uint8 code's rounding)
    code = normalised_inverse_depth(np.array([z_m]), Z_NEAR)
    assert float(view.map_shifts(code, CAMERA, W, Z_NEAR, d)[0]) == pytest.approx(expected, abs=0.05)
    # the horizon and the sky do not move
    assert float(view.image_shift(CAMERA, W, math.inf, d)) == 0.0
    assert float(view.map_shifts(np.array([0], np.uint8), CAMERA, W, Z_NEAR, d)[0]) == 0.0


def test_at_the_agent_row_the_road_moves_by_the_agents_own_pixels():
    """d = Δx·metres_per_pixel at the agent row, so the road there moves by exactly −Δx: the agent's box kept in
    place stands where it stood in the recorded frame."""
    dx = -17.0
    d = dx * pose.metres_per_pixel(CAMERA, W, Y_AGENT)
    assert view.shift_xs([80.0], CAMERA, W, Y_AGENT, d)[0] == pytest.approx(80.0 - dx)


def test_the_warp_moves_near_pixels_more_lets_the_nearer_win_and_marks_what_nothing_reaches():
    maps = np.zeros((2, 4, 8), np.uint8)
    maps[0, 0] = [10, 10, 10, 10, 10, 10, 10, 10]  # far
    maps[0, 0, 2] = 200  # a near pixel of object 7
    maps[1, 0, 2] = 7
    shifts = np.zeros((4, 8))
    shifts[0, 2] = 3.0  # lands on the far pixel at column 5
    warped, known = view.warp_maps(maps, shifts)
    assert warped[0, 0, 5] == 200 and warped[1, 0, 5] == 7  # the nearer one wins
    assert not known[0, 2] and warped[0, 0, 2] == view.UNKNOWN_INV_DEPTH and warped[1, 0, 2] == view.UNKNOWN_SEG
    assert known.sum() == maps[0].size - 1
    off = np.full((4, 8), -2.0)  # everything moves left by 2: the right two columns are unknown
    warped, known = view.warp_maps(maps, off)
    assert not known[:, 6:].any() and known[:, :6].all() and np.array_equal(warped[:, :, :6], maps[:, :, 2:])


def test_the_colour_frame_moves_as_its_maps_do_the_nearer_pixel_winning():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (4, 8, 3), dtype=np.uint8)
    inv = np.full((4, 8), 10, np.uint8)
    inv[0, 2] = 200  # near
    shifts = np.zeros((4, 8))
    warped, known = view.warp_image(image, inv, np.zeros((4, 8)))
    assert known.all() and np.array_equal(warped, image)  # no move: the frame itself
    shifts[0, 2] = 3.0  # the near pixel lands on the far one at column 5
    warped, known = view.warp_image(image, inv, shifts)
    assert np.array_equal(warped[0, 5], image[0, 2]) and not known[0, 2] and (warped[0, 2] == 0).all()
    maps = np.stack([inv, np.zeros_like(inv)])
    assert np.array_equal(known, view.warp_maps(maps, shifts)[1])  # the same pixels land as the maps'
    warped, known = view.warp_image(image, inv, np.full((4, 8), -2.0))
    assert not known[:, 6:].any() and np.array_equal(warped[:, :6], image[:, 2:])


def test_on_the_synthetic_world_the_free_grounds_iou_within_half_a_lane_meets_the_goal():
    """The re-projection of the clip's camera's ground truth against the truth rendered at the moved pose, at half a
    lane each way, measured here on a few frames of straight-day."""
    half = LANE_WIDTH_M / 2
    rows = view_check.measure(["straight-day"], offsets=(0.0, half, -half), frames=3)
    by_offset = {r.offset_m: r for r in rows}
    assert by_offset[0.0].iou_ground == 1.0 and by_offset[0.0].unknown == 0.0 and by_offset[0.0].inv_depth_mae == 0.0
    for d in (half, -half):
        r = by_offset[d]
        assert r.iou_ground >= view_check.GOAL_IOU, r
        assert 0.0 < r.unknown < 0.1 and r.lane_x_error < 0.5
    assert view_check.goal_met(rows) == {"straight-day": True}


def test_the_view_check_command_writes_the_table(tmp_path, capsys):
    out = tmp_path / "view_check.md"
    assert cli.main(["view-check", "--scenarios", "straight-day", "--frames", "2", "-o", str(out)]) == 0
    page = out.read_text()
    assert "| straight-day | +1.75 | 2 |" in page and "straight-day: met" in page
    assert "| straight-day | +1.75 | 2 |" in capsys.readouterr().out
    assert cli.main(["view-check", "--frames", "0", "-o", str(out)]) == 2  # refused, named
