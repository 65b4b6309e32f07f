"""Drawing helpers shared by the 3D view (``render3d``) and the figures: the obstacle's outline in a plane."""

from __future__ import annotations

import numpy as np


def obstacle_outline(vertices: np.ndarray, axes: tuple[int, int]) -> np.ndarray:
    """Convex hull (k, 2) of the obstacle's vertices projected on two axes (monotone chain)."""
    pts = sorted(map(tuple, np.round(vertices[:, list(axes)], 9)))
    if len(pts) < 3:
        return np.array(pts)

    def half(points):
        h: list[tuple] = []
        for p in points:
            while len(h) >= 2 and _cross2(h[-2], h[-1], p) <= 0:
                h.pop()
            h.append(p)
        return h[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def _cross2(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
