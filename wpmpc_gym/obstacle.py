"""The convex polytopic obstacle {r : Theta r <= theta} of eq. (4), in the ground frame G (metres).

Faces are stored with unit normals, so ``Theta_i r - theta_i`` is the signed distance of r to
the plane of face i (positive on its exterior side). A point is *inside* the obstacle when all
signed distances are < 0 (the boundary counts as outside: the MPC's face constraint (17) allows
the vehicle on the face plane). The penetration depth of an interior point is its distance to the
boundary, ``-max_i(Theta_i r - theta_i)`` (exact for a convex polytope).
"""

from __future__ import annotations

from itertools import combinations
from typing import Any

import numba
import numpy as np

from .config import ConfigError


class Polytope:
    """A bounded, non-empty convex polytope ``Theta r <= theta`` with unit-norm rows.

    Args:
        normals: (n_s, 3) matrix Theta (any non-zero row norms; normalized here).
        offsets: (n_s,) vector theta.
    Raises:
        ConfigError: non-finite numbers, wrong shapes, a zero row, an empty or unbounded set.
    """

    def __init__(self, normals: Any, offsets: Any):
        try:
            a = np.array(normals, dtype=float)
            b = np.array(offsets, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"obstacle: normals/offsets must be numeric arrays: {exc}") from exc
        if a.ndim != 2 or a.shape[1] != 3 or b.shape != (a.shape[0],):
            raise ConfigError(f"obstacle: normals must be (n_s, 3) and offsets (n_s,), got "
                              f"{a.shape} and {b.shape}")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ConfigError("obstacle: normals/offsets hold a non-finite number")
        norms = np.linalg.norm(a, axis=1)
        if np.any(norms < 1e-12):
            raise ConfigError(f"obstacle: face {int(np.argmin(norms))} has a zero normal")
        self.normals = a / norms[:, None]
        self.offsets = b / norms
        if not _positive_span(self.normals):
            raise ConfigError("obstacle: the polytope is unbounded (its normals do not "
                              "positively span R^3)")
        self.vertices = self._vertices()
        if len(self.vertices) < 4:
            raise ConfigError("obstacle: the polytope Theta r <= theta is empty or flat "
                              f"(only {len(self.vertices)} vertices)")
        self.center = self.vertices.mean(axis=0)

    @classmethod
    def box(cls, box_min: Any, box_max: Any) -> "Polytope":
        """The axis-aligned box box_min <= r <= box_max (metres, frame G)."""
        lo = np.asarray(box_min, dtype=float)
        hi = np.asarray(box_max, dtype=float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(np.r_[lo, hi])):
            raise ConfigError(f"obstacle box needs finite 3-vectors, got {box_min!r}, {box_max!r}")
        if np.any(lo >= hi):
            raise ConfigError(f"obstacle box is empty: box_min_m {lo.tolist()} must be < "
                              f"box_max_m {hi.tolist()}")
        eye = np.eye(3)
        return cls(np.vstack([eye, -eye]), np.r_[hi, -lo])

    @classmethod
    def from_spec(cls, spec: Any) -> "Polytope | None":
        """Parse the config's ``obstacle`` value.

        Accepted: None (no obstacle); ``{"box_min_m": [...], "box_max_m": [...]}``;
        ``{"normals": Theta, "offsets": theta}``; a pair ``(Theta, theta)``; a Polytope.
        """
        if spec is None or isinstance(spec, Polytope):
            return spec
        if isinstance(spec, dict):
            keys = set(spec)
            if keys == {"box_min_m", "box_max_m"}:
                return cls.box(spec["box_min_m"], spec["box_max_m"])
            if keys == {"normals", "offsets"}:
                return cls(spec["normals"], spec["offsets"])
            raise ConfigError(f"obstacle: expected keys {{box_min_m, box_max_m}} or "
                              f"{{normals, offsets}}, got {sorted(keys)}")
        if isinstance(spec, (tuple, list)) and len(spec) == 2:
            return cls(spec[0], spec[1])
        raise ConfigError(f"obstacle: cannot read {spec!r}; give None, a box dict, a "
                          "normals/offsets dict or a pair (Theta, theta)")

    @property
    def n_faces(self) -> int:
        return self.normals.shape[0]

    def signed_distance(self, r: np.ndarray) -> np.ndarray:
        """max_i(Theta_i r - theta_i) for r of shape (..., 3): < 0 inside, = -penetration depth."""
        return np.max(np.asarray(r) @ self.normals.T - self.offsets, axis=-1)

    def contains(self, r: np.ndarray) -> np.ndarray:
        return self.signed_distance(r) < 0.0

    def nearest_point(self, r: np.ndarray) -> np.ndarray:
        """Euclidean projection of one point r (3,) onto the polytope (r itself when inside)."""
        return nearest_point(np.asarray(r, dtype=float), self.normals, self.offsets, self.n_faces)

    def distance(self, r: np.ndarray) -> float:
        """Euclidean distance d*_k of eq. (16) from r (3,) to the polytope (0 inside)."""
        return float(np.linalg.norm(self.nearest_point(r) - np.asarray(r, dtype=float)))

    def padded(self, n_max: int) -> tuple[np.ndarray, np.ndarray]:
        """(n_max, 3) normals and (n_max,) offsets; padding rows are (0, 0, 0 | 1): never active."""
        if self.n_faces > n_max:
            raise ConfigError(f"obstacle has {self.n_faces} faces, more than max_obstacle_faces="
                              f"{n_max}; raise max_obstacle_faces")
        a = np.zeros((n_max, 3))
        b = np.ones(n_max)
        a[: self.n_faces] = self.normals
        b[: self.n_faces] = self.offsets
        return a, b

    def _vertices(self) -> np.ndarray:
        pts = []
        for i, j, k in combinations(range(self.n_faces), 3):
            m = self.normals[[i, j, k]]
            if abs(np.linalg.det(m)) < 1e-10:
                continue
            p = np.linalg.solve(m, self.offsets[[i, j, k]])
            if np.all(self.normals @ p <= self.offsets + 1e-9):
                pts.append(p)
        if not pts:
            return np.zeros((0, 3))
        pts = np.unique(np.round(np.array(pts), 9), axis=0)
        return pts

    def __repr__(self) -> str:
        return f"Polytope(n_faces={self.n_faces}, center={np.round(self.center, 3).tolist()})"


def _positive_span(normals: np.ndarray) -> bool:
    """True when no non-zero d has normals @ d <= 0 (no recession direction): the set is bounded.

    The cone {d : normals d <= 0}, if not {0}, contains an extreme ray or a line on which two
    faces are active (d = +-(n_i x n_j)), or, when all normals are parallel, a direction
    orthogonal to them (+-(n_i x e_k)). Testing those candidates is therefore exact.
    """
    cands = []
    for i, j in combinations(range(len(normals)), 2):
        cands.append(np.cross(normals[i], normals[j]))
    for i in range(len(normals)):
        cands += [np.cross(normals[i], e) for e in np.eye(3)]
    cands = [c for c in cands if np.linalg.norm(c) > 1e-12]
    cands = cands + [-c for c in cands]
    for d in cands:
        if np.all(normals @ d <= 1e-12):
            return False
    return True


@numba.njit(cache=True)
def nearest_point(r, normals, offsets, n_faces):
    """Exact projection of r onto {x : normals x <= offsets} by active-set enumeration.

    The projection lies on the relative interior of a face, an edge or at a vertex: try every
    set of 1, 2 or 3 faces, project r onto their affine intersection, keep the nearest feasible.
    O(n_s^3) small solves: about a microsecond for a cube.
    """
    inside = True
    for i in range(n_faces):
        if normals[i, 0] * r[0] + normals[i, 1] * r[1] + normals[i, 2] * r[2] > offsets[i]:
            inside = False
            break
    if inside:
        return r.copy()
    best = np.empty(3)
    best_d = np.inf
    idx = np.empty(3, dtype=np.int64)
    # Every set of 1, 2 or 3 faces as i <= j <= k with its distinct members; {a, b} is visited
    # once, as (a, b, b), so (i, i, k) with k > i is skipped.
    for i in range(n_faces):
        for j in range(i, n_faces):
            for k in range(j, n_faces):
                if j == i and k > j:
                    continue
                size = 1 + (j > i) + (k > j)
                idx[0] = i
                idx[1] = j if j > i else k
                idx[2] = k
                a = np.empty((size, 3))
                b = np.empty(size)
                for s in range(size):
                    a[s] = normals[idx[s]]
                    b[s] = offsets[idx[s]]
                g = a @ a.T
                if abs(np.linalg.det(g)) < 1e-12:
                    continue
                lam = np.linalg.solve(g, a @ r - b)
                if np.any(lam < -1e-12):
                    continue  # KKT: the multipliers of the active faces must be >= 0
                x = r - a.T @ lam
                ok = True
                for f in range(n_faces):
                    if normals[f, 0] * x[0] + normals[f, 1] * x[1] + normals[f, 2] * x[2] > offsets[f] + 1e-9:
                        ok = False
                        break
                if ok:
                    d = (x[0] - r[0]) ** 2 + (x[1] - r[1]) ** 2 + (x[2] - r[2]) ** 2
                    if d < best_d:
                        best_d = d
                        best[:] = x
    return best
