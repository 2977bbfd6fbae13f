"""Environments: a video (or synthetic clip) → perception cache → VideoDrive-v0.

Importing this package registers ``videodrive/VideoDrive-v0`` with gymnasium.
"""

from gymnasium.envs.registration import register, registry

VIDEO_DRIVE_ID = "videodrive/VideoDrive-v0"

if VIDEO_DRIVE_ID not in registry:
    register(id=VIDEO_DRIVE_ID, entry_point="videodrive.envs.video_env:VideoDriveEnv")
