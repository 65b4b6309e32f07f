"""Courses: random missions through several convex obstacles of varied shapes, in difficulty
tiers, each certified flyable (``WaypointQuadCourse-v0``).

| tier | obstacles | blocking a straight leg | on a corner's overshoot side | beside the route |
|---|---|---|---|---|
| easy | 2-3 | 30 % | 20 % | 50 % |
| medium | 4-6 | 35 % | 30 % | 35 % |
| hard | 8-16 | 40 % | 30 % | 30 % |

Shapes, drawn with equal odds in every tier: axis-aligned boxes, boxes turned about z (and
tilted up to 15 degrees), vertical prisms over convex polygons of 3-6 sides, and hulls of 4-5
points; half-sizes 0.3-1.0 m per axis (0.4-1.2 m in the hard tier). Every shape has at most 8
faces (``max_obstacle_faces``).

A course is drawn from the episode's generator (``sample_course``): the route as the random
mission family's (``mission.sample_mission``; 3-5 waypoints, legs of 6-15 m, v_ref 1-4 m/s), then
the obstacles one by one, each redrawn until every waypoint is at least lambda + 0.5 m from it.
Then the course is **certified**: a path with clearance ``CERTIFIED_CLEARANCE_M`` from every
obstacle exists through the waypoints in order (``certify``); a course that fails is drawn again
(obstacles dropped one at a time after many failures, never below the tier's minimum). The same
generator state gives the same course: held-out sets per tier are seed ranges
(``experiments/evaluation/seeds.py``).

Certification: the free space within ``TUBE_RADIUS_M`` of the route is voxelized at
``CERTIFY_CELL_M``; a voxel is free when its centre's signed distance to every obstacle is at
least the clearance plus the voxel's half-diagonal, so every point of a free voxel has the
clearance. A path through face-adjacent free voxels (each segment between adjacent centres lies
in the two voxels) joins the waypoints' voxels when they are in one connected component: that is
the certificate (sufficient, not necessary: a course it rejects may still be flyable).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .config import ConfigError, EnvConfig, provide
from .obstacle import Box, Hull, Polytope

#: (fewest, most) obstacles and the odds of (blocking, corner, beside) placements, per tier.
TIERS: dict[str, tuple[tuple[int, int], tuple[float, float, float]]] = {
    "easy": ((2, 3), (0.3, 0.2, 0.5)),
    "medium": ((4, 6), (0.35, 0.3, 0.35)),
    "hard": ((8, 16), (0.4, 0.3, 0.3)),
}
SHAPES = ("box", "turned_box", "prism", "hull")
#: Clearance of the certified path from every obstacle, m.
CERTIFIED_CLEARANCE_M = 0.3
#: Radius of the tube around the route searched by the certificate, m.
TUBE_RADIUS_M = 4.0
#: Voxel side of the certificate's grid, m: with it every waypoint's voxel is free (a waypoint
#: clear of the obstacles by lambda + 0.5 >= 1 m leaves its voxel's centre 0.65 m clear, above
#: the 0.3 m clearance plus the half-diagonal 0.35 m).
CERTIFY_CELL_M = 0.4
#: Most faces of a course obstacle (the default max_obstacle_faces).
MAX_FACES = 8


def _rotation(yaw: float, tilt: float, tilt_axis: float) -> np.ndarray:
    cz, sz = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    a = np.array([math.cos(tilt_axis), math.sin(tilt_axis), 0.0])  # horizontal tilt axis
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    rt = np.eye(3) + math.sin(tilt) * k + (1 - math.cos(tilt)) * k @ k  # Rodrigues
    return rt @ rz


def sample_shape(rng: np.random.Generator, kind: str, centre: np.ndarray, half: np.ndarray) -> Polytope:
    """One obstacle of ``kind`` (``SHAPES``) around ``centre`` with half-sizes ``half`` (m)."""
    if kind == "box":
        return Box(centre - half, centre + half)
    if kind == "turned_box":
        r = _rotation(rng.uniform(0, math.pi), math.radians(rng.uniform(0, 15)), rng.uniform(0, 2 * math.pi))
        normals = np.vstack([r.T, -r.T])  # the rotated box's face normals: the columns of R, both signs
        offsets = normals @ centre + np.r_[half, half]
        return Polytope(normals, offsets)
    if kind == "prism":
        p = int(rng.integers(3, 7))  # 3-6 sides: 5-8 faces
        ang = np.sort(rng.uniform(0, 2 * math.pi, p))
        ang += np.linspace(0, 2 * math.pi, p, endpoint=False) - ang  # spread, jittered below
        ang += rng.uniform(-0.4, 0.4, p) * (math.pi / p)
        rad = rng.uniform(0.7, 1.0, p)
        xy = np.c_[half[0] * rad * np.cos(ang), half[1] * rad * np.sin(ang)]  # counter-clockwise
        edge = np.roll(xy, -1, axis=0) - xy
        side = np.c_[edge[:, 1], -edge[:, 0], np.zeros(p)]  # outward normals of a CCW polygon
        side /= np.linalg.norm(side, axis=1, keepdims=True)
        normals = np.vstack([side, [[0, 0, 1.0], [0, 0, -1.0]]])
        offsets = np.r_[np.einsum("ij,ij->i", side[:, :2], xy), half[2], half[2]]
        return Polytope(normals, offsets + normals @ centre)
    if kind == "hull":
        k = int(rng.integers(4, 6))
        for _ in range(50):
            pts = centre + rng.uniform(-1, 1, (k, 3)) * half
            try:
                h = Hull(pts)
            except ConfigError:
                continue
            if h.n_faces <= MAX_FACES and np.all(np.ptp(h.vertices, axis=0) > 0.3 * half):
                return h
        return Box(centre - half, centre + half)
    raise ConfigError(f"unknown course shape {kind!r}; known: {list(SHAPES)}")


def _placement(rng: np.random.Generator, route: np.ndarray, odds: tuple[float, float, float]) -> np.ndarray:
    """A centre: on a straight leg, past a corner along the incoming leg, or beside the route."""
    q = len(route)
    u = rng.random()
    if u < odds[0] or q < 3 and u < odds[0] + odds[1]:
        j = int(rng.integers(0, q - 1))
        return route[j] + rng.uniform(0.25, 0.75) * (route[j + 1] - route[j]) + rng.normal(scale=0.3, size=3)
    if u < odds[0] + odds[1]:
        j = int(rng.integers(1, q - 1))
        inc = (route[j] - route[j - 1]) / np.linalg.norm(route[j] - route[j - 1])
        return route[j] + inc * rng.uniform(1.5, 3.5) + rng.normal(scale=0.4, size=3)
    j = int(rng.integers(0, q - 1))
    p = route[j] + rng.uniform(0, 1) * (route[j + 1] - route[j])
    d = rng.normal(size=3)
    return p + d / np.linalg.norm(d) * rng.uniform(1.5, 4.0)


def sample_course(rng: np.random.Generator, cfg: EnvConfig, difficulty: str) -> dict:
    """Draw a certified course of tier ``difficulty`` as mission fields (``waypoints_m``,
    ``reference_speed_m_s``, ``obstacles``, ``disturbance_force_n``): module docstring."""
    from .mission import _sample_route

    if difficulty not in TIERS:
        raise ConfigError(f"course difficulty must be one of {list(TIERS)}, got {difficulty!r}")
    (k_lo, k_hi), odds = TIERS[difficulty]
    big = difficulty == "hard"
    box_lo, box_hi = np.array(cfg.position_min_m), np.array(cfg.position_max_m)
    margin = np.minimum(5.0, 0.25 * (box_hi - box_lo))
    lo, hi = box_lo + margin, box_hi - margin
    clear = cfg.detection_radius_m + 0.5
    for attempt in range(200):
        v_ref = float(rng.uniform(1.0, 4.0))
        route = _sample_route(rng, cfg, lo, hi, v_ref, (3, 5), (6.0, 15.0))
        want = int(rng.integers(k_lo, k_hi + 1))
        shapes: list[Polytope] = []
        for _ in range(40 * want):
            if len(shapes) == want:
                break
            kind = SHAPES[int(rng.integers(len(SHAPES)))]
            half = rng.uniform(0.4, 1.2, 3) if big else rng.uniform(0.3, 1.0, 3)
            shape = sample_shape(rng, kind, _placement(rng, route, odds), half)
            if shape.n_faces > MAX_FACES or np.any(shape.vertices.min(0) < box_lo) \
                    or np.any(shape.vertices.max(0) > box_hi):
                continue
            if all(shape.distance(p) >= clear for p in route):
                shapes.append(shape)
        if len(shapes) < k_lo:
            continue
        while len(shapes) >= k_lo:
            if certify(route, shapes):
                return {"waypoints_m": route.tolist(), "reference_speed_m_s": v_ref,
                        "obstacles": [s.to_config() for s in shapes], "disturbance_force_n": [0.0, 0.0, 0.0]}
            if attempt < 20:
                break  # redraw the whole course first
            shapes.pop()  # then thin it
    raise ConfigError(f"sample_course: no certified {difficulty} course in 200 draws (position box "
                      f"[{cfg.position_min_m}, {cfg.position_max_m}])")


def _grid(route: np.ndarray, shapes: list[Polytope], clearance_m: float) -> tuple:
    h = CERTIFY_CELL_M
    lo = route.min(0) - TUBE_RADIUS_M
    dims = np.ceil((route.max(0) + TUBE_RADIUS_M - lo) / h).astype(np.int64) + 1
    K = len(shapes)
    F = max([s.n_faces for s in shapes], default=1)
    normals, offsets, nf = np.zeros((K, F, 3)), np.ones((K, F)), np.zeros(K, np.int64)
    for k, s in enumerate(shapes):
        normals[k, :s.n_faces], offsets[k, :s.n_faces] = s.planes
        nf[k] = s.n_faces
    route = np.ascontiguousarray(route, dtype=float)
    free = _free_voxels(route, lo, h, dims, normals, offsets, nf, clearance_m + 0.5 * math.sqrt(3.0) * h,
                        TUBE_RADIUS_M)
    return route, lo, h, free


def certify(route: np.ndarray, shapes: list[Polytope], clearance_m: float = CERTIFIED_CLEARANCE_M) -> bool:
    """Whether a path with ``clearance_m`` from every obstacle joins the waypoints in order
    within ``TUBE_RADIUS_M`` of the route (module docstring: sufficient, voxel-exact)."""
    route, lo, h, free = _grid(np.asarray(route, dtype=float), shapes, clearance_m)
    return bool(_connected(route, lo, h, free))


def certified_path(route: np.ndarray, shapes: list[Polytope],
                   clearance_m: float = CERTIFIED_CLEARANCE_M) -> np.ndarray | None:
    """The certificate's path, (p, 3) points in G (m): w(1), the centres of face-adjacent free
    voxels (shortest in voxel steps), w(2), ..., w(q); every point of it is ``clearance_m`` clear
    of every obstacle. None when the course is not certified."""
    route, lo, h, free = _grid(np.asarray(route, dtype=float), shapes, clearance_m)
    pts = [route[0]]
    for j in range(len(route) - 1):
        cells = _voxel_path(route[j], route[j + 1], lo, h, free)
        if cells.shape[0] == 0:
            return None
        pts += list(lo + cells * h)
        pts.append(route[j + 1])
    return np.array(pts)


@numba.njit(cache=True)
def _seg_dist(p0, p1, p2, a, b):
    """Distance from (p0, p1, p2) to the segment a-b."""
    e0, e1, e2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    den = e0 * e0 + e1 * e1 + e2 * e2
    t = 0.0
    if den > 0:
        t = min(max(((p0 - a[0]) * e0 + (p1 - a[1]) * e1 + (p2 - a[2]) * e2) / den, 0.0), 1.0)
    d0, d1, d2 = p0 - a[0] - t * e0, p1 - a[1] - t * e1, p2 - a[2] - t * e2
    return math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


@numba.njit(cache=True)
def _free_voxels(route, lo, h, dims, normals, offsets, nf, need, tube):
    """Voxels (centres lo + index h) within ``tube`` of the route whose centre's signed distance
    to every obstacle is at least ``need``."""
    nx, ny, nz = dims[0], dims[1], dims[2]
    free = np.zeros((nx, ny, nz), dtype=np.bool_)
    for s in range(route.shape[0] - 1):  # each leg's tube, voxels of its bounding box only
        a, b = route[s], route[s + 1]
        i0 = max(int((min(a[0], b[0]) - tube - lo[0]) / h), 0)
        i1 = min(int((max(a[0], b[0]) + tube - lo[0]) / h) + 1, nx - 1)
        j0 = max(int((min(a[1], b[1]) - tube - lo[1]) / h), 0)
        j1 = min(int((max(a[1], b[1]) + tube - lo[1]) / h) + 1, ny - 1)
        k0 = max(int((min(a[2], b[2]) - tube - lo[2]) / h), 0)
        k1 = min(int((max(a[2], b[2]) + tube - lo[2]) / h) + 1, nz - 1)
        for i in range(i0, i1 + 1):
            p0 = lo[0] + i * h
            for j in range(j0, j1 + 1):
                p1 = lo[1] + j * h
                for k in range(k0, k1 + 1):
                    if free[i, j, k]:
                        continue
                    p2 = lo[2] + k * h
                    if _seg_dist(p0, p1, p2, a, b) > tube:
                        continue
                    ok = True
                    for o in range(nf.shape[0]):
                        sd = -np.inf
                        for f in range(nf[o]):
                            sd = max(sd, normals[o, f, 0] * p0 + normals[o, f, 1] * p1
                                     + normals[o, f, 2] * p2 - offsets[o, f])
                        if sd < need:
                            ok = False
                            break
                    free[i, j, k] = ok
    return free


@numba.njit(cache=True)
def _cell(p, lo, h):
    out = np.empty(3, dtype=np.int64)
    for c in range(3):
        out[c] = int(round((p[c] - lo[c]) / h))
    return out


@numba.njit(cache=True)
def _bfs(start, free, parent):
    """Breadth-first search over face-adjacent free voxels from ``start``; parent[v] = the flat
    index of v's predecessor (-2: unvisited, -1: the start)."""
    nx, ny, nz = free.shape
    queue = np.empty(nx * ny * nz, dtype=np.int64)
    s = (start[0] * ny + start[1]) * nz + start[2]
    parent[s] = -1
    queue[0] = s
    head, tail = 0, 1
    while head < tail:
        v = queue[head]
        head += 1
        x, y, z = v // (ny * nz), (v // nz) % ny, v % nz
        for d in range(6):
            a, b, c = x, y, z
            if d == 0:
                a += 1
            elif d == 1:
                a -= 1
            elif d == 2:
                b += 1
            elif d == 3:
                b -= 1
            elif d == 4:
                c += 1
            else:
                c -= 1
            if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz and free[a, b, c]:
                u = (a * ny + b) * nz + c
                if parent[u] == -2:
                    parent[u] = v
                    queue[tail] = u
                    tail += 1


@numba.njit(cache=True)
def _connected(route, lo, h, free):
    """Whether every waypoint's voxel is free and reachable from w(1)'s."""
    nx, ny, nz = free.shape
    start = _cell(route[0], lo, h)
    if not free[start[0], start[1], start[2]]:
        return False
    parent = np.full(nx * ny * nz, -2, dtype=np.int64)
    _bfs(start, free, parent)
    for w in range(1, route.shape[0]):
        c = _cell(route[w], lo, h)
        if parent[(c[0] * ny + c[1]) * nz + c[2]] == -2:
            return False
    return True


@numba.njit(cache=True)
def _voxel_path(a, b, lo, h, free):
    """The voxel indices (p, 3) of a shortest face-adjacent free path from a's voxel to b's
    (empty if there is none)."""
    nx, ny, nz = free.shape
    start, goal = _cell(a, lo, h), _cell(b, lo, h)
    if not free[start[0], start[1], start[2]] or not free[goal[0], goal[1], goal[2]]:
        return np.empty((0, 3), dtype=np.int64)
    parent = np.full(nx * ny * nz, -2, dtype=np.int64)
    _bfs(start, free, parent)
    g = (goal[0] * ny + goal[1]) * nz + goal[2]
    if parent[g] == -2:
        return np.empty((0, 3), dtype=np.int64)
    n = 0
    v = g
    while v != -1:
        n += 1
        v = parent[v]
    out = np.empty((n, 3), dtype=np.int64)
    v = g
    for t in range(n - 1, -1, -1):
        out[t, 0], out[t, 1], out[t, 2] = v // (ny * nz), (v // nz) % ny, v % nz
        v = parent[v]
    return out




# the config's course_difficulty check reads the tiers (config.py imports no module above it)
provide("course_tiers", TIERS)
