"""The flat-road lane model: every painted line of a road is the same curve, shifted sideways.

On a flat road seen by a pinhole camera (:mod:`videodrive.envs.camera`), a
point at lateral offset X and distance Z projects to ``u = cx + f·X/Z`` and
``v = v0 + f·h/Z``. A road whose centre runs at X_c(Z) = c0 + c1·Z + κ·Z²/2
(offset, heading, curvature) carries its lines at X_c(Z) + X_i, so with
d = v − v0 the image of line i is

    u_i(d) = A + B_i·d + C/d,    A = cx + c1·f,  B_i = (c0 + X_i)/h,  C = κ·f²·h/2

— the hyperbola lane model: all lines share the horizon v0, A and C (the
road's heading and bend); only B_i (where the line is across the road)
differs. So the strong lines of a frame (solid edges) fix the bend, and a
weak dashed line only has to supply one number, B_i, from any of its dashes
— including how it bends in the distance, where it may not be seen at all.

:func:`fit_road` fits (v0, A, C) to the points of lines already separated;
:func:`find_lines` then votes every point for its B and returns the lines
with enough support whose segments also run along the model's direction.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np


#: The most lines :func:`find_lines` returns.
_MAX_LINES = 24


@dataclass(frozen=True)
class Road:
    """A fitted road: horizon row ``v0``, shared ``a`` and ``c``, and the weighted RMS residual (px)."""

    v0: float
    a: float
    c: float
    rms: float

    def x(self, b: float, y: np.ndarray) -> np.ndarray:
        """x of the line with offset ``b`` at rows ``y`` (rows below the horizon)."""
        d = np.maximum(np.asarray(y, np.float64) - self.v0, 1e-3)
        return self.a + b * d + self.c / d

    def slope(self, b: float, y: np.ndarray) -> np.ndarray:
        """dx/dy of the line with offset ``b`` at rows ``y`` (image y down)."""
        d = np.maximum(np.asarray(y, np.float64) - self.v0, 1e-3)
        return b - self.c / (d * d)


@dataclass
class Line:
    """One line of a road: its offset ``b``, where it meets the bottom row, its support and its points."""

    b: float
    x_bottom: float
    support: float
    points: np.ndarray  # boolean mask over the frame's points


def _solve(x, d, w, line_of, n_lines):
    """Weighted least squares of x = A + B_line·d + C/d; returns (A, C, B per line, residuals)."""
    cols = [np.ones_like(d), 1.0 / d] + [np.where(line_of == k, d, 0.0) for k in range(n_lines)]
    M = np.stack(cols, 1)
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(M * sw[:, None], x * sw, rcond=None)
    return coef[0], coef[1], coef[2:], x - M @ coef


def fit_road(
    xs: np.ndarray, ys: np.ndarray, ws: np.ndarray, lines: list[np.ndarray], v0_guess: float, *, span: float, width: int,
    pairs: bool = False,
) -> Road | None:
    """Fit the shared (v0, A, C) to the points of ≥ 2 separated lines; None if no two of them fit one road.

    ``lines`` are boolean masks over the points. All the lines are tried
    together, then (``pairs``) every pair — a line that is not on the road,
    the top of a barrier or a car's edge, spoils the fit of the rest; the fit is accepted
    when its weighted RMS residual is within 1 % of the image width, and the
    accepted fit of the most lines (then the smallest residual) wins.
    """
    masks = [m for m in lines if m.sum() >= 4]
    if len(masks) < 2:
        return None
    subsets = [tuple(range(len(masks)))] + ([s for s in combinations(range(len(masks)), 2)] if pairs and len(masks) > 2 else [])
    best: tuple[int, Road] | None = None
    for subset in subsets:
        road = _fit_subset(xs, ys, ws, [masks[k] for k in subset], v0_guess, span, width)
        if road is not None and (best is None or (len(subset), -road.rms) > (best[0], -best[1].rms)):
            best = (len(subset), road)
        if best is not None and best[0] == len(masks):
            break
    return best[1] if best is not None else None


def _fit_subset(xs, ys, ws, masks: list[np.ndarray], v0_guess: float, span: float, width: int) -> Road | None:
    """The (v0, A, C) fit of these lines, v0 searched within ±10 % of ``span``; None above the residual limit."""
    sel = np.zeros(len(xs), bool)
    line_of = np.full(len(xs), -1)
    for k, m in enumerate(masks):
        line_of[m & ~sel] = k
        sel |= m
    x, y, w, lo = xs[sel], ys[sel], ws[sel], line_of[sel]
    scale = 0.01 * width

    def at(v0: float) -> Road | None:
        d = y - v0
        ok = d > 0.04 * span
        if ok.sum() < 8 or len(np.unique(lo[ok])) < len(masks):
            return None
        wr = w[ok].copy()
        for _ in range(2):
            a, c, _b, r = _solve(x[ok], d[ok], wr, lo[ok], len(masks))
            wr = w[ok] / (1.0 + (r / scale) ** 2)
        rms = float(np.sqrt(np.sum(w[ok] * np.minimum(r * r, (3 * scale) ** 2)) / np.sum(w[ok])))
        return Road(float(v0), float(a), float(c), rms)

    # Coarse to fine over v0: 9 rows across ±10 % of the region, then the best one's neighbours.
    step = 0.025 * span
    fits = [f for f in (at(v0_guess + k * step) for k in range(-4, 5)) if f is not None]
    if not fits:
        return None
    best = min(fits, key=lambda f: f.rms)
    fits = [f for f in (at(best.v0 + k * step / 2) for k in (-1, 1)) if f is not None] + [best]
    best = min(fits, key=lambda f: f.rms)
    return best if best.rms <= scale else None


def find_lines(
    road: Road,
    xs: np.ndarray,
    ys: np.ndarray,
    ws: np.ndarray,
    slopes: np.ndarray,
    *,
    y_bottom: float,
    width: int,
    group_dx: float,
    band: float,
    min_support: float,
) -> list[Line]:
    """The lines of ``road`` the points support, strongest first.

    Each point (with ``slopes``, the dx/dy of its segment) votes for the b of
    the road line through it; votes are grouped within ±``group_dx``·width at
    the bottom row; a group's line is refitted on the points within the band
    (``band``·width at the bottom row, narrowing with distance) whose segment
    runs along the line (within 12°), and kept if their summed weight is at
    least ``min_support``.
    """
    d = ys - road.v0
    ok = d > 1.0
    if not ok.any():
        return []
    d_bot = y_bottom - road.v0
    b_vote = np.where(ok, (xs - road.a - road.c / np.where(ok, d, 1.0)) / np.where(ok, d, 1.0), np.nan)
    xb = road.a + b_vote * d_bot + road.c / d_bot
    near_weight = ws * np.clip(d / (0.3 * d_bot), 0.0, 1.0)  # far points vote with a noisier b
    order = np.flatnonzero(ok & np.isfinite(xb))
    order = order[np.argsort(xb[order])]
    xo, wo = xb[order], near_weight[order]
    free = np.ones(len(order), bool)
    half = group_dx * width
    tol = np.maximum(1.5, band * width * np.clip(d / d_bot, 0.0, None))
    lo_i = np.searchsorted(xo, xo - half)
    hi_i = np.searchsorted(xo, xo + half, side="right")
    rank = np.arange(len(order))
    lines: list[Line] = []
    while free.any() and len(lines) < _MAX_LINES:
        cum = np.concatenate([[0.0], np.cumsum(np.where(free, wo, 0.0))])
        mass = np.where(free, cum[hi_i] - cum[lo_i], -1.0)
        i = int(np.argmax(mass))
        if mass[i] < 0.5 * min_support:
            break
        members = free & (rank >= lo_i[i]) & (rank < hi_i[i])
        free &= ~members
        b = float(np.average(b_vote[order[members]], weights=np.maximum(wo[members], 1e-9)))
        pts = _inliers(road, b, xs, ys, ws, slopes, tol, ok)
        if pts.any():
            # Refit b on the inliers: minimise Σ w (x − A − C/d − b·d)².
            dd = d[pts]
            b = float(np.sum(ws[pts] * dd * (xs[pts] - road.a - road.c / dd)) / np.sum(ws[pts] * dd * dd))
            pts = _inliers(road, b, xs, ys, ws, slopes, tol, ok)
        support = float(ws[pts].sum())
        if support >= min_support:
            lines.append(Line(b, float(road.x(b, np.array([y_bottom]))[0]), support, pts))
    return lines


def _inliers(road: Road, b: float, xs, ys, ws, slopes, tol, ok) -> np.ndarray:
    """Points within the band of line ``b`` whose segments run along it (direction within 12°)."""
    near = ok & (np.abs(xs - road.x(b, ys)) <= tol)
    along = np.abs(np.arctan(slopes) - np.arctan(road.slope(b, ys))) <= np.radians(12.0)
    return near & along
