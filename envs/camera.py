"""A pinhole dashcam over a flat road: the geometry shared by the synthetic
generator (which renders with it) and the ground-plane depth backend (which
inverts it).

Camera frame: X to the right, Y down, Z forward (metres); image u to the right,
v down (pixels). A ground point at lateral X and distance Z projects to
``u = cx + f·X/Z``, ``v = v0 + f·h/Z`` with focal length f, camera height h and
horizon row v0, so the ground-plane depth of row v is ``Z = f·h/(v − v0)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Camera:
    """Intrinsics and mounting of a forward-looking camera.

    ``width``/``height`` are the image size in pixels, ``hfov_deg`` the
    horizontal field of view, ``mount_height_m`` the camera height above the
    road, ``horizon`` the horizon row as a fraction of the image height.
    """

    width: int = 640
    height: int = 360
    hfov_deg: float = 70.0
    mount_height_m: float = 1.4
    horizon: float = 0.45

    @property
    def focal_px(self) -> float:
        return (self.width / 2) / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def v0(self) -> float:
        """Horizon row in pixels."""
        return self.horizon * self.height

    @property
    def cx(self) -> float:
        return self.width / 2

    def project(self, x_m: np.ndarray, z_m: np.ndarray, y_m: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Image (u, v) of points at lateral ``x_m``, forward ``z_m``, height ``y_m`` above the road."""
        f = self.focal_px
        return self.cx + f * np.asarray(x_m) / z_m, self.v0 + f * (self.mount_height_m - np.asarray(y_m)) / z_m

    def ground_depth(self, v: np.ndarray) -> np.ndarray:
        """Metric distance Z of the road at image row ``v`` (inf at and above the horizon)."""
        v = np.asarray(v, dtype=np.float64)
        dv = v - self.v0
        with np.errstate(divide="ignore"):
            return np.where(dv > 0, self.focal_px * self.mount_height_m / np.where(dv > 0, dv, 1.0), np.inf)


def normalised_inverse_depth(z: np.ndarray, z_near: float) -> np.ndarray:
    """Inverse depth ``z_near / Z`` clipped to [0, 1] as uint8 0..255 (near = bright, sky = 0)."""
    with np.errstate(divide="ignore"):
        inv = np.clip(z_near / np.asarray(z, dtype=np.float64), 0.0, 1.0)
    return np.round(inv * 255).astype(np.uint8)


def ground_plane_rows(w: int, horizon_row: float) -> np.ndarray:
    """Normalised inverse depth (0..1) of each of the w rows of a w×w frame, for a flat road.

    Since Z ∝ 1/(v − v0), normalising by the depth at the bottom row makes the
    inverse depth ``(v − v0)/(w − 1 − v0)`` below the horizon and 0 above it;
    camera height and focal length cancel.
    """
    v = np.arange(w, dtype=np.float64)
    denom = max(w - 1 - horizon_row, 1e-6)
    return np.clip((v - horizon_row) / denom, 0.0, 1.0)
