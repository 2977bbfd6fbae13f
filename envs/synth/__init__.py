"""Synthetic dashcam clips with exact ground truth (the embedded default data).

A synthetic clip is a 640×360, 25 fps dashcam video of a three-lane highway
(ego car in the middle lane) whose road bends along a smooth curvature
profile, with traffic that approaches, recedes, overtakes and changes lanes,
by day or by night. Because the generator knows the scene, it writes the exact
perception of every frame (boxes, lane polylines, inverse depth, instance
segmentation, at w×w) into a perception cache, so an env can run on a clip
without any perception model, and perception backends can be scored on it.

    >>> from videodrive.envs import synth
    >>> cache = synth.builtin("curved-day")           # generated once, then reused
    >>> cache = synth.generate("curved-night", "night.mp4", frames=300, seed=3)

:data:`SCENARIOS` lists the built-in scenarios (stand-ins for the paper's
videos V1, V2, V3); :data:`CAMERA` is the dashcam they are rendered with.
"""

from videodrive.envs.synth.clips import (
    GENERATOR_VERSION,
    SOURCE,
    builtin,
    builtin_video_path,
    generate,
    iter_clip,
    perception_config,
)
from videodrive.envs.synth.render import FrameTruth
from videodrive.envs.synth.scenarios import CAMERA, FPS, SCENARIOS, SOURCE_SIZE, Scenario

__all__ = [
    "CAMERA",
    "FPS",
    "FrameTruth",
    "GENERATOR_VERSION",
    "SCENARIOS",
    "SOURCE",
    "SOURCE_SIZE",
    "Scenario",
    "builtin",
    "builtin_video_path",
    "generate",
    "iter_clip",
    "perception_config",
]
