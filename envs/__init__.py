"""Environments: a video (or synthetic clip) → perception cache → VideoDrive-v0.

Importing this package registers ``videodrive/VideoDrive-v0``, its closed loop over the synthetic world
``videodrive/SynthLoop-v0`` (:mod:`videodrive.envs.loop`) and the highway-env adapters
``videodrive/TorcsOval-v0`` and ``videodrive/HighwayMeta-v0`` (:mod:`videodrive.envs.highway`) with gymnasium.
"""

from gymnasium.envs.registration import register, registry

from videodrive.envs.highway import ADAPTERS as _HIGHWAY_ADAPTERS

VIDEO_DRIVE_ID = "videodrive/VideoDrive-v0"
SYNTH_LOOP_ID = "videodrive/SynthLoop-v0"

if VIDEO_DRIVE_ID not in registry:
    register(id=VIDEO_DRIVE_ID, entry_point="videodrive.envs.video_env:VideoDriveEnv")
if SYNTH_LOOP_ID not in registry:
    register(id=SYNTH_LOOP_ID, entry_point="videodrive.envs.loop.env:SynthLoopEnv")

for _id, _entry_point in _HIGHWAY_ADAPTERS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry_point)
