"""The model-free lane backend against the synthetic clips' exact ground truth.

Frames come straight from the generator (:func:`videodrive.envs.synth.iter_clip`,
no mp4 round trip) so the default run stays short: 150 frames of the straight
and the curved day clip. The slow test scores 600 frames of each built-in clip
from its mp4, as ``videodrive perceive --evaluate`` does.
"""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from videodrive.envs import mdp, synth, video_io
from videodrive.envs.perception.base import make_backend
from videodrive.envs.perception.metrics import score_lanes

W = 224
Y_AGENT = mdp.agent_row(W, 40)


def score(frames, truths) -> tuple[float, float, float, float]:
    """Medians of position error (px), ego-lane θ error (°) and θ_lane error over one band (°); share of ego lines matched."""
    hough = make_backend("lanes", "hough", W)
    pos, ang, band, missed = [], [], [], 0
    for frame, truth in zip(frames, truths):
        s = score_lanes(hough.track(hough.find(frame)), truth, Y_AGENT, W)
        pos += s.position
        missed += s.missed
        band.append(s.theta_band)
        if s.angle is not None:
            ang.append(s.angle)
    return float(np.median(pos)), float(np.median(ang)), float(np.median(band)), len(pos) / (len(pos) + missed)


@pytest.mark.parametrize("scenario", ["straight-day", "curved-day"])
def test_hough_lanes_on_generated_frames(scenario):
    clip = list(itertools.islice(synth.iter_clip(scenario, frames=250), 100, 250))  # after the start-up traffic
    frames = [cv2.cvtColor(img, cv2.COLOR_RGB2BGR) for img, _, _ in clip]
    position, angle, band, matched = score(frames, [truth.lanes for _, truth, _ in clip])
    assert position <= 3.0 and angle <= 3.0 and band <= 3.0, (position, angle, band)
    assert matched >= 0.6, matched


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["straight-day", "curved-day", "curved-night"])
def test_hough_lanes_on_the_builtin_clips(scenario, session_cache):
    gt = synth.builtin(scenario, w=W, cache_dir=session_cache)
    n = 600
    frames = itertools.islice(video_io.iter_frames(gt.video_path), n)
    position, angle, band, matched = score(frames, (gt.lanes(i) for i in range(n)))
    assert position <= 3.0 and angle <= 3.0 and band <= 3.0, (position, angle, band)
    assert matched >= 0.6, matched
