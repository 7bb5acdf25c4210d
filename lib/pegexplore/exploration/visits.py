"""Where a run went: the peg tips of visited states, the C12 measure (the share of visits near
the holes) and the visitation histogram the robot figure draws.

Claim C12 (Sec. VI): exploration visits "the holes of the object rather than its contour in
general". Measured on the raw (metres, radians) bar states a run logged: a visited state is
near the holes when a peg tip is within :data:`HOLE_RADIUS` of a hole mouth.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..envs import geometry as geo

__all__ = ["HOLE_RADIUS", "closest_approach", "fraction_near", "hole_focus", "peg_tips",
           "tip_distance", "visitation_histogram"]

HOLE_RADIUS = 0.005
"""m: a visited state is 'near the holes' when a peg tip is within this distance of a hole
mouth (claim C12). 5 mm is about one peg width; the holes are 25 mm apart."""


def peg_tips(raw_state: np.ndarray) -> np.ndarray:
    """(T, 2, 2): raw (x, y) of both peg tips for raw states (T, 3) of the bar (rigid pegs;
    a dangling peg's tip is within a few mm of this). The simulator's own contact geometry
    (each peg's corners, from its bodies) is ``DoublePegEnv.peg_tips``."""
    x, y, th = raw_state[:, 0], raw_state[:, 1], raw_state[:, 2]
    c, s = np.cos(th), np.sin(th)
    down = -(geo.BAR_THICKNESS / 2 + geo.PEG_LENGTH)
    tips = []
    for px in geo.peg_offsets_x():
        tips.append(np.stack([x + c * px - s * down, y + s * px + c * down], axis=-1))
    return np.stack(tips, axis=1)


def fraction_near(points_xy: Any, landmarks: Any, radius: float) -> float:
    """Share of visited states with a point within ``radius`` (metres, Euclidean in x-y) of
    any landmark; ``points_xy`` is (N, 2) (one point per state) or (N, k, 2) (k points per
    state, e.g. :func:`peg_tips`: any of them counts). ``nan`` for no states."""
    xy = np.asarray(points_xy, dtype=np.float64)
    if xy.ndim == 2:
        xy = xy[:, None, :]
    if xy.ndim != 3 or xy.shape[-1] != 2:
        raise ValueError(f"points must have shape (N, 2) or (N, k, 2), got {xy.shape}")
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be a positive number, got {radius}")
    if len(xy) == 0:
        return math.nan
    marks = np.asarray(landmarks, dtype=np.float64).reshape(-1, 2)
    d = np.linalg.norm(xy[:, :, None, :] - marks[None, None, :, :], axis=-1)
    return float(np.mean(d.min(axis=(1, 2)) <= radius))


def hole_focus(raw_state: np.ndarray, radius: float = HOLE_RADIUS) -> float:
    """Share of visited states with a peg tip within ``radius`` of a hole mouth (claim C12)."""
    if len(raw_state) == 0:
        return math.nan
    return fraction_near(peg_tips(np.asarray(raw_state, np.float64)), geo.hole_mouths(),
                         radius)


def tip_distance(raw_state: np.ndarray) -> np.ndarray:
    """(T,): for each state, the larger of the two pegs' distances (m) from its tip
    (:func:`peg_tips`, rigid-peg estimate) to the point it must reach in its hole: the hole's
    centre line, ``geometry.INSERT_DEPTH`` below the mouth (0 = both pegs inserted there)."""
    tips = peg_tips(np.asarray(raw_state, np.float64).reshape(-1, 3))
    target = np.asarray([(x, y - geo.INSERT_DEPTH) for x, y in geo.hole_mouths()])
    return np.linalg.norm(tips - target[None], axis=-1).max(axis=1)


def closest_approach(raw_state: np.ndarray, episode: np.ndarray) -> dict[int, float]:
    """Episode -> how near both pegs came to being inserted (m): the minimum over the
    episode's steps of :func:`tip_distance`."""
    dist = tip_distance(raw_state)
    ep = np.asarray(episode)
    return {int(e): float(dist[ep == e].min()) for e in np.unique(ep)}


def visitation_histogram(
    states_xy: Any, bounds: Any, bins: int | tuple[int, int] = 40, normalize: bool = False
) -> np.ndarray:
    """2-D histogram of visited (x, y) over the state box, shape ``(bins_x, bins_y)``.

    ``hist[i, j]`` counts states in x bin i and y bin j (``numpy.histogram2d`` convention; the
    edges are ``linspace`` over ``bounds = ((xmin, xmax), (ymin, ymax))``). States outside the
    box are not counted. ``normalize`` divides by the number of states given, so cells hold the
    share of visits.
    """
    xy = np.asarray(states_xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"states must have shape (N, 2), got {xy.shape}")
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (2, 2) or not np.all(b[:, 1] > b[:, 0]):
        raise ValueError(
            f"bounds must be ((xmin, xmax), (ymin, ymax)) with min < max, got {bounds}")
    nx, ny = (bins, bins) if isinstance(bins, int) else bins
    if nx < 1 or ny < 1:
        raise ValueError(f"bins must be positive, got {bins}")
    hist, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(nx, ny), range=b)
    return hist / max(len(xy), 1) if normalize else hist
