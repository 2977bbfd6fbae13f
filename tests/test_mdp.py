"""The MDP maths against values worked out by hand from the paper's equations and DESIGN.md."""

import math

import numpy as np
import pytest

from videodrive.envs import mdp

W = 224
RW = mdp.RewardWeights()


class TestLanes:
    def test_angle_of_a_lane_leaning_right(self):
        # near (100, 200), far (120, 100): atan2(200 − 100, 120 − 100) = atan2(100, 20)
        assert mdp.lane_angle(np.array([[100, 200], [110, 150], [120, 100]])) == pytest.approx(78.690068, abs=1e-5)

    def test_vertical_lane_is_90_degrees(self):
        assert mdp.lane_angle(np.array([[50, 200], [50, 100]])) == pytest.approx(90.0)

    def test_angle_of_a_lane_leaning_left(self):
        assert mdp.lane_angle(np.array([[100, 200], [80, 100]])) == pytest.approx(101.309932, abs=1e-5)

    def test_frame_angle_is_the_mean_and_90_without_lanes(self):
        lanes = [np.array([[100, 200], [120, 100]]), np.array([[100, 200], [80, 100]])]
        assert mdp.frame_lane_angle(lanes) == pytest.approx(90.0)
        assert mdp.frame_lane_angle([np.array([[100, 200], [120, 100]])]) == pytest.approx(78.690068, abs=1e-5)
        assert mdp.frame_lane_angle([]) == 90.0

    def test_x_at_row_interpolates_and_extrapolates(self):
        lane = np.array([[100.0, 200.0], [120.0, 100.0]])
        assert mdp.lane_x_at_row(lane, 150) == pytest.approx(110.0)
        assert mdp.lane_x_at_row(lane, 203) == pytest.approx(99.4)  # below the near end: slope −0.2 px/row
        assert mdp.lane_x_at_row(lane, 50) == pytest.approx(130.0)  # above the far end

    def test_x_at_row_on_a_curved_polyline_uses_the_end_segments(self):
        lane = np.array([[100.0, 200.0], [104.0, 180.0], [130.0, 100.0]])
        assert mdp.lane_x_at_row(lane, 190) == pytest.approx(102.0)
        assert mdp.lane_x_at_row(lane, 210) == pytest.approx(98.0)  # near segment: −0.2 px/row

    def test_extremes_with_fallbacks(self):
        assert mdp.lane_extremes([], W) == pytest.approx((44.8, 179.2))
        assert mdp.lane_extremes([60.0], W) == pytest.approx((60.0, 179.2))  # only the left side found
        assert mdp.lane_extremes([150.0], W) == pytest.approx((44.8, 150.0))  # only the right side found
        assert mdp.lane_extremes([70.0, 30.0, 200.0, 150.0], W) == pytest.approx((30.0, 200.0))

    def test_lane_centre_between_the_nearest_lanes(self):
        xs = [30.0, 70.0, 150.0, 200.0]
        assert mdp.lane_centre(xs, 100.0, W) == pytest.approx(110.0)
        assert mdp.lane_centre(xs, 10.0, W) == pytest.approx((44.8 + 30.0) / 2)  # no lane to the left: fallback
        assert mdp.lane_centre(xs, 210.0, W) == pytest.approx((200.0 + 179.2) / 2)  # none to the right
        assert mdp.lane_centre([], 10.0, W) == pytest.approx(112.0)


class TestIntersection:
    box = mdp.agent_box(112.0, 203.0, 40.0, 40.0)

    def test_agent_box(self):
        assert self.box == (92.0, 183.0, 132.0, 223.0)
        assert mdp.agent_row(224, 40) == 203.0

    def test_overlap_normalised_by_agent_area(self):
        # ∩ = (132 − 100) × (223 − 190) = 32 × 33 = 1056; / 1600
        assert mdp.max_intersection(self.box, [(100, 190, 140, 230)], 90.0) == pytest.approx(0.66)

    def test_cos_theta_minus_90_factor(self):
        # θ = 30°: cos(−60°) = 0.5
        assert mdp.max_intersection(self.box, [(100, 190, 140, 230)], 30.0) == pytest.approx(0.33)
        assert mdp.max_intersection(self.box, [(100, 190, 140, 230)], 150.0) == pytest.approx(0.33)

    def test_largest_over_objects_and_zero_without_overlap(self):
        objects = [(0, 0, 10, 10), (120, 200, 200, 224), (100, 190, 140, 230)]
        assert mdp.max_intersection(self.box, objects, 90.0) == pytest.approx(0.66)
        assert mdp.max_intersection(self.box, [(0, 0, 10, 10)], 90.0) == 0.0
        assert mdp.max_intersection(self.box, [], 90.0) == 0.0

    def test_full_cover_is_one(self):
        assert mdp.max_intersection(self.box, [(0, 0, 224, 224)], 90.0) == pytest.approx(1.0)


class TestMotion:
    def test_straight_lane_both_formulas_agree(self):
        for theta in (10, 45, 90, 135, 170):
            cot = math.cos(math.radians(theta)) / math.sin(math.radians(theta))
            assert mdp.move_consistent(100.0, 3, theta, 90.0) == pytest.approx(100 + 3 * cot)
            assert mdp.move_paper(100.0, 3, theta, 90.0) == math.floor(100 + 3 * cot + 1e-12)
        assert mdp.move_consistent(100.0, 3, 45, 90.0) == pytest.approx(103.0)
        assert mdp.move_consistent(100.0, 3, 135, 90.0) == pytest.approx(97.0)

    def test_heading_along_a_curved_lane_keeps_x_only_in_the_consistent_motion(self):
        # θ_lane = 80°, θ′ = 80°, f′ = 4
        assert mdp.move_consistent(100.0, 4, 80, 80.0) == pytest.approx(100.0)
        # printed formula: ⌊100 + 4·sin(160°)/sin(80°)⌋ = ⌊101.389⌋
        assert mdp.move_paper(100.0, 4, 80, 80.0) == 101.0

    def test_curved_lane_values(self):
        # θ_lane = 80°, θ′ = 60°, f′ = 2: 2·sin(20°)/sin(60°) = 0.789861
        assert mdp.move_consistent(100.0, 2, 60, 80.0) == pytest.approx(100.789861, abs=1e-6)
        # 2·sin(140°)/sin(60°) = 1.484454
        assert mdp.move_paper(100.0, 2, 60, 80.0) == 101.0

    def test_pixels_per_frame_scales_the_shift(self):
        assert mdp.move_consistent(100.0, 3, 45, 90.0, k=2.0) == pytest.approx(106.0)

    def test_no_speed_no_motion(self):
        assert mdp.move_consistent(100.0, 0, 30, 70.0) == 100.0
        assert mdp.move_paper(100.5, 0, 30, 70.0) == 100.0  # the printed formula floors


class TestReward:
    def test_lane_reward_aligned(self):
        # 1·|cos 0| − 1·|sin 0| − 1·|110 − 100|/224
        assert mdp.lane_reward(90, 90, 110.0, 100.0, W, RW) == pytest.approx(1 - 10 / 224)

    def test_lane_reward_misaligned(self):
        # |cos(−30°)| − |sin(−30°)| − 10/224
        assert mdp.lane_reward(60, 90, 110.0, 100.0, W, RW) == pytest.approx(0.8660254 - 0.5 - 10 / 224)

    def test_reward_below_threshold(self):
        # M = 0.1 < 0.2: 1·(3 − 1)/5 + 1·0.5 − 0.1·0.3
        assert mdp.step_reward(0.1, 0.3, 1, 3, 5, 0.5, RW) == pytest.approx(0.87)

    def test_reward_at_or_above_threshold_flips_speed_and_lane_terms(self):
        assert mdp.step_reward(0.3, 0.3, 1, 3, 5, 0.5, RW) == pytest.approx(-0.93)
        assert mdp.step_reward(0.2, 0.0, 1, 3, 5, 0.5, RW) == pytest.approx(-0.9)

    def test_weights(self):
        rw = mdp.RewardWeights(alpha=2.0, beta=0.5, delta=1.0)
        assert mdp.step_reward(0.0, 0.4, 0, 5, 5, 0.8, rw) == pytest.approx(2.0 + 0.4 - 0.4)


class TestTermination:
    def t(self, **kw):
        args = dict(m_next=0.0, x_next=112.0, agent_width=40.0, l_lane=44.8, r_lane=179.2, rest_steps=0)
        args.update(kw)
        return mdp.termination_reason(**args)

    def test_collision_above_half(self):
        assert self.t(m_next=0.6) == mdp.COLLISION
        assert self.t(m_next=0.5) is None

    def test_leaving_the_road_needs_the_whole_box_outside(self):
        assert self.t(x_next=20.0, l_lane=44.8) == mdp.OFF_ROAD  # 20 + 20 = 40 < 44.8
        assert self.t(x_next=30.0, l_lane=44.8) is None  # 50 ≥ 44.8: still touching the road
        assert self.t(x_next=200.0, r_lane=179.2) == mdp.OFF_ROAD  # 180 > 179.2
        assert self.t(x_next=199.0, r_lane=179.2) is None

    def test_rest_limit(self):
        assert self.t(rest_steps=6) == mdp.REST
        assert self.t(rest_steps=5) is None
        assert self.t(rest_steps=1, rest_limit=0) == mdp.REST

    def test_collision_takes_precedence(self):
        assert self.t(m_next=0.9, x_next=0.0, rest_steps=10) == mdp.COLLISION
