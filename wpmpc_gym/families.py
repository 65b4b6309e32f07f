"""The paper-like mission family: the geometry of the paper's evaluation, drawn at random.

The paper's trajectories (Section 4.2) have features the default random family
(``mission.sample_mission``) almost never draws: axis-aligned and vertical legs, a cube just
past a corner on the overshoot side, a waypoint 0.2 m above a cube's top face, disturbances at
half the horizontal thrust authority. This family draws missions with those features
(``sample_paper_like``), so a learner can be trained on the world it is tested on without
seeing the test missions: the paper's own cells are excluded by construction
(``near_paper_cell``: a draw within 1 m of a paper trajectory is redrawn), and held-out sets are
seed ranges the training generators never touch (``experiments.evaluation.seeds``).

What one draw holds:

* v_ref uniform in ``speed_m_s``; 3-5 waypoints, w(1) uniform in the position box shrunk by
  5 m; each leg 3-17 m long, its direction axis-aligned horizontal (45 %), vertical (15 %),
  diagonal in a coordinate plane (25 %) or any (15 %), never doubling back on the previous leg;
  the route's length kept within what v_ref flies before the time limit (as the random family).
* An obstacle (probability ``p_obstacle``): an axis-aligned box (60 %), a rotated box (25 %,
  any yaw, roll and pitch up to 30 degrees) or a box with one edge chamfered (15 %, 7 faces),
  sides 0.6-2 m, placed past a corner along the incoming leg (35 %), below or beside a waypoint
  with a 0.1-1 m gap to its nearest face (30 %, on top of it in 40 % of those), past the last
  waypoint along the last leg (15 %) or near a leg's midpoint (20 %). Every waypoint stays
  outside it by >= 0.1 m.
* A disturbance (probability ``p_disturbance``): |f_d| uniform up to ``max_disturbance_n``,
  horizontal in 80 % of draws, with a vertical component up to a third of it otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from .config import CUBE_1_M, CUBE_2_M, TRAJECTORY_1_M, TRAJECTORY_2_M, ConfigError, EnvConfig
from .obstacle import Polytope

#: The paper's trajectories (each (4, 3), m): a draw this close (every waypoint within
#: PAPER_EXCLUSION_M of a paper trajectory's, in order) is redrawn.
PAPER_TRAJECTORIES = (np.array(TRAJECTORY_1_M), np.array(TRAJECTORY_2_M))
PAPER_CUBES = (CUBE_1_M, CUBE_2_M)
PAPER_EXCLUSION_M = 1.0
#: Smallest gap from a waypoint to the obstacle, m (the paper's trajectory 2 has 0.2 m).
MIN_WAYPOINT_GAP_M = 0.1


def near_paper_cell(waypoints: np.ndarray) -> bool:
    """True when the route is within PAPER_EXCLUSION_M of one of the paper's trajectories."""
    w = np.asarray(waypoints, dtype=float)
    return any(w.shape == p.shape and float(np.max(np.linalg.norm(w - p, axis=1))) < PAPER_EXCLUSION_M
               for p in PAPER_TRAJECTORIES)


def _leg_direction(rng: np.random.Generator, previous: np.ndarray | None) -> np.ndarray:
    for _ in range(100):
        u = rng.random()
        d = np.zeros(3)
        if u < 0.45:  # axis-aligned, horizontal
            d[int(rng.integers(0, 2))] = rng.choice((-1.0, 1.0))
        elif u < 0.60:  # vertical
            d[2] = rng.choice((-1.0, 1.0))
        elif u < 0.85:  # diagonal in a coordinate plane
            a, b = rng.choice(3, size=2, replace=False)
            ang = rng.uniform(0.0, 2.0 * np.pi)
            d[a], d[b] = math.cos(ang), math.sin(ang)
        else:
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
        if previous is None or float(d @ previous) > -0.5:  # never doubling back
            return d
    return d


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """Yaw uniform, roll and pitch up to 30 degrees: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    yaw = rng.uniform(-np.pi, np.pi)
    pitch, roll = rng.uniform(-np.pi / 6, np.pi / 6, size=2)
    cz, sz, cy, sy, cx, sx = (math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch),
                              math.cos(roll), math.sin(roll))
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return rz @ ry @ rx


def _shape(rng: np.random.Generator, centre: np.ndarray, half: np.ndarray) -> dict:
    """An obstacle spec around ``centre`` with half-sides ``half``: box, rotated box or chamfered box."""
    u = rng.random()
    if u < 0.60:
        return {"box_min_m": (centre - half).tolist(), "box_max_m": (centre + half).tolist()}
    rot = np.eye(3) if u >= 0.85 else _rotation(rng)
    axes = rot.T  # rows: the box's axes in G
    normals = np.vstack([axes, -axes])
    offsets = np.r_[axes @ centre + half, -(axes @ centre) + half]
    if u >= 0.85:  # chamfer one edge: a plane cutting off a corner strip of the box
        i, j = rng.choice(3, size=2, replace=False)
        si, sj = rng.choice((-1.0, 1.0), size=2)
        n = (si * axes[i] + sj * axes[j]) / math.sqrt(2.0)
        full = (half[i] + half[j]) / math.sqrt(2.0)  # the edge's distance along n
        cut = rng.uniform(0.3, 0.9) * min(half[i], half[j]) / math.sqrt(2.0)  # keeps both faces
        normals = np.vstack([normals, n])
        offsets = np.r_[offsets, n @ centre + full - cut]
    return {"normals": normals.tolist(), "offsets": offsets.tolist()}


def _placement(rng: np.random.Generator, route: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The obstacle's centre for one of the four placements (module docstring)."""
    q = len(route)
    u = rng.random()
    if u < 0.35 and q >= 3:  # past a corner along the incoming leg (the paper's cube 1)
        j = int(rng.integers(1, q - 1))
        inc = route[j] - route[j - 1]
        inc /= np.linalg.norm(inc)
        return route[j] + inc * (rng.uniform(0.3, 2.5) + float(np.abs(half).max())) \
            + rng.normal(scale=0.4, size=3)
    if u < 0.65:  # below or beside a waypoint with a small gap (the paper's cube 2)
        j = int(rng.integers(0, q))
        gap = rng.uniform(MIN_WAYPOINT_GAP_M, 1.0)
        if rng.random() < 0.4:
            axis, sign = 2, -1.0  # the waypoint on top of the obstacle
        else:
            axis, sign = int(rng.integers(0, 3)), float(rng.choice((-1.0, 1.0)))
        c = route[j].copy()
        c[axis] += sign * (gap + half[axis])
        other = [a for a in range(3) if a != axis]
        c[other] += rng.uniform(-1.0, 1.0, size=2) * half[other]
        return c
    if u < 0.80:  # past the last waypoint along the last leg
        last = route[-1] - route[-2]
        last /= np.linalg.norm(last)
        return route[-1] + last * (rng.uniform(0.3, 2.5) + float(np.abs(half).max())) \
            + rng.normal(scale=0.3, size=3)
    j = int(rng.integers(0, q - 1))  # near a leg's midpoint
    return 0.5 * (route[j] + route[j + 1]) + rng.normal(scale=0.6, size=3)


def sample_paper_like(rng: np.random.Generator, cfg: EnvConfig, *, speed_m_s: tuple[float, float],
                      p_obstacle: float, p_disturbance: float, max_disturbance_n: float) -> dict:
    """Draw one mission of the paper-like family (module docstring) as config overrides."""
    box_lo, box_hi = np.array(cfg.position_min_m), np.array(cfg.position_max_m)
    margin = np.minimum(5.0, 0.25 * (box_hi - box_lo))
    lo, hi = box_lo + margin, box_hi - margin
    v_ref = float(rng.uniform(*speed_m_s))
    for _ in range(1000):
        budget = 0.7 * v_ref * max(cfg.time_limit_s - 10.0, 0.5 * cfg.time_limit_s)
        q = int(rng.integers(3, 6))
        w = [rng.uniform(lo, hi)]
        prev = None
        for _ in range(200):
            if len(w) == q or (len(w) >= 2 and budget < 3.0):
                break
            d = _leg_direction(rng, prev)
            length = min(rng.uniform(3.0, 17.0), max(budget, 3.0))
            nxt = w[-1] + d * length
            if np.all(nxt >= lo) and np.all(nxt <= hi):
                w.append(nxt)
                budget -= length
                prev = d
        route = np.array(w)
        if len(route) >= 2 and not near_paper_cell(route):
            break
    else:  # pragma: no cover - a position box too small for 3 m legs
        raise ConfigError("sample_paper_like: no route fits in the position box "
                          f"[{box_lo.tolist()}, {box_hi.tolist()}]")
    out: dict = {"waypoints_m": route.tolist(), "reference_speed_m_s": v_ref, "obstacle": None}
    if rng.random() < p_obstacle:
        for _ in range(100):
            half = rng.uniform(0.3, 1.0, size=3)
            spec = _shape(rng, _placement(rng, route, half), half)
            poly = Polytope.from_spec(spec)
            assert poly is not None
            if poly.n_faces <= cfg.max_obstacle_faces \
                    and all(poly.distance(p) >= MIN_WAYPOINT_GAP_M for p in route) \
                    and np.all(poly.vertices.min(0) > box_lo) and np.all(poly.vertices.max(0) < box_hi):
                out["obstacle"] = spec
                break
    f = np.zeros(3)
    if rng.random() < p_disturbance:
        mag = rng.uniform(0.0, max_disturbance_n)
        ang = rng.uniform(0.0, 2.0 * np.pi)
        vertical = rng.uniform(-1.0 / 3.0, 1.0 / 3.0) if rng.random() >= 0.8 else 0.0
        d = np.array([math.cos(ang), math.sin(ang), vertical])
        f = mag * d / np.linalg.norm(d)
    out["disturbance_force_n"] = f.tolist()
    return out
