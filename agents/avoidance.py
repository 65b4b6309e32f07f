"""Geometry of the MPC's ``predictive`` avoidance mode (beyond the paper), for any convex polytope.

The paper's rule (Section 3.3) puts one face of the obstacle on all N predicted outputs, once the
vehicle is within a fixed distance beta, and only when a face holds both the vehicle and the
waypoint. Measured on held-out random missions it collides about as often as an obstacle-blind
tracker (README). This mode is built from components, each of which can be switched off:

* ``per_step_planes``: each predicted output y_{k+i} gets its own separating plane, from the
  previous plan's point at that step: the plane through the obstacle's nearest point with the
  normal pointing at the point (for a point inside: its least-violated face). Still one linear
  row per step, so the QP keeps its size and sparsity. Off: one such plane, from the vehicle.
* ``speed_activation``: the constraint is active within beta(v) = beta_0 + v^2 / (2 a) + v t_r
  (stopping distance at the thrust box's weakest braking a, plus a reaction allowance) instead of
  the fixed beta. Off: the fixed ``perception_radius_m``.
* ``safety_margin_m``: every plane pushed out by d_safe, which covers the dips of the continuous
  path between the 0.1 s samples (eq. (23) binds only at the samples). 0: off.
* ``detour``: when the segment from the vehicle to the current waypoint meets the obstacle
  inflated by the detour margin, the reference (33)-(34) runs along the polyline
  vehicle -> detour point -> waypoint, the detour point being the vertex or edge midpoint of
  the inflated polytope with the shortest such polyline whose legs clear the obstacle
  (``detour_point``); re-planned every step.
* ``terminal_braking``: the plan must end where the vehicle can still stop short of its terminal
  plane with the thrust box's braking (two linear rows; derivation in ``MPCAgent._predictive``).
* ``speed_governor``: the reference slows into its end point where the ray past it along the
  approach direction meets the inflated obstacle (``overshoot_speed``, ``polyline_reference``).
* ``lag_model``: the design model carries the inner loop's first-order thrust lag
  (``agents.mpc.design_model``), the realized acceleration estimated from the observation.
"""

from __future__ import annotations

import math
from itertools import combinations

import numba
import numpy as np

from wpmpc_gym.obstacle import Polytope, nearest_into, segment_entry_one


def activation_distance(speed_m_s: float, base_m: float, braking_m_s2: float,
                        reaction_time_s: float) -> float:
    """beta(v) = beta_0 + v^2 / (2 a) + v t_r, m."""
    return base_m + speed_m_s * speed_m_s / (2.0 * braking_m_s2) + speed_m_s * reaction_time_s


def weakest_braking(thrust_min: np.ndarray, thrust_max: np.ndarray, mass_kg: float,
                    gravity_m_s2: float) -> float:
    """The smallest deceleration the thrust box allows along any axis direction, m/s^2
    (Table 1: 1 m/s^2 horizontally)."""
    g = np.array([0.0, 0.0, -gravity_m_s2])
    acc_hi = thrust_max / mass_kg + g
    acc_lo = thrust_min / mass_kg + g
    return float(min(np.min(acc_hi), np.min(-acc_lo)))


def separating_planes(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                      inside_from: np.ndarray | None = None,
                      beyond: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """For each point (k, 3): a plane n . y >= c separating it from the polytope.

    Outside the polytope: n = (p - p*) / abs(p - p*), c = n . p* with p* the nearest point (the
    supporting plane at p*, which keeps the whole convex polytope on its other side). Inside:
    the face with the largest signed distance (the shallowest way out), c = theta_i; or, with
    ``inside_from`` (3,) (the vehicle) outside the polytope, that point's own plane (a plan that
    passes through the obstacle is pulled back to the vehicle's side, not pushed out of the far
    face). ``beyond`` (with ``inside_from``): every point from the first inside one on takes
    the vehicle's plane (the points past the obstacle too, whose own planes are its far faces).
    Returns (k, 3) unit normals and (k,) offsets.
    """
    pts = np.ascontiguousarray(points, dtype=float)
    n_out = np.empty((len(pts), 3))
    c_out = np.empty(len(pts))
    nrm = np.ascontiguousarray(normals, dtype=float)
    off = np.ascontiguousarray(offsets, dtype=float)
    _separating_planes(pts, nrm, off, n_out, c_out)
    if inside_from is not None:
        inside = np.all(pts @ nrm.T - off <= 0.0, axis=1)
        if inside.any():
            if beyond:
                inside[int(np.argmax(inside)):] = True
            n_v, c_v = np.empty((1, 3)), np.empty(1)
            _separating_planes(np.ascontiguousarray(inside_from, dtype=float)[None], nrm, off, n_v, c_v)
            if np.any(nrm @ inside_from - off > 0.0):  # the vehicle is outside: its plane holds it
                n_out[inside], c_out[inside] = n_v[0], c_v[0]
    return n_out, c_out


def path_distance(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> float:
    """The smallest distance (m) from the points (k, 3) of a path to the polytope (0: one inside)."""
    return float(_path_distance(np.ascontiguousarray(points, dtype=float), normals, offsets))


@numba.njit(cache=True)
def _path_distance(points, normals, offsets):
    best = np.inf
    for j in range(points.shape[0]):
        best = min(best, _distance_into(points[j], normals, offsets))
    return best


def path_within(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray, limit_m: float) -> bool:
    """Whether a point of the path (k, 3) comes within ``limit_m`` (m) of the polytope:
    ``path_distance(points, normals, offsets) <= limit_m``, the same answer, faster."""
    return bool(_path_within(np.ascontiguousarray(points, dtype=float), normals, offsets, float(limit_m)))


@numba.njit(cache=True)
def _path_within(points, normals, offsets, limit):
    # a point's largest face margin max_j (n_j . p - c_j) is at most its distance (unit normals):
    # a margin beyond the limit (by more than the projection's 1e-9 tolerance) rules it out
    # without the projection, which most points far from the obstacle never need
    for j in range(points.shape[0]):
        h = -np.inf
        for f in range(offsets.shape[0]):
            h = max(h, normals[f, 0] * points[j, 0] + normals[f, 1] * points[j, 1]
                    + normals[f, 2] * points[j, 2] - offsets[f])
        if h <= limit + 1e-6 and _distance_into(points[j], normals, offsets) <= limit:
            return True
    return False


@numba.njit(cache=True)
def _separating_planes(points, normals, offsets, n_out, c_out):
    near = np.empty(3)
    nf = offsets.shape[0]
    for j in range(points.shape[0]):
        p = points[j]
        nearest_into(p[0], p[1], p[2], normals, offsets, nf, near)
        d0, d1, d2 = p[0] - near[0], p[1] - near[1], p[2] - near[2]
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if dist > 1e-9:
            n_out[j, 0], n_out[j, 1], n_out[j, 2] = d0 / dist, d1 / dist, d2 / dist
            c_out[j] = n_out[j, 0] * near[0] + n_out[j, 1] * near[1] + n_out[j, 2] * near[2]
        else:
            best, val = 0, -np.inf
            for i in range(nf):
                v = normals[i, 0] * p[0] + normals[i, 1] * p[1] + normals[i, 2] * p[2] - offsets[i]
                if v > val:
                    best, val = i, v
            n_out[j, 0], n_out[j, 1], n_out[j, 2] = normals[best, 0], normals[best, 1], normals[best, 2]
            c_out[j] = offsets[best]


_CACHE: dict[bytes, Polytope] = {}


def _polytope(normals: np.ndarray, offsets: np.ndarray) -> Polytope:
    """The Polytope of these faces, built once per distinct obstacle (vertex enumeration)."""
    key = normals.tobytes() + offsets.tobytes()
    poly = _CACHE.get(key)
    if poly is None:
        if len(_CACHE) > 256:
            _CACHE.clear()
        poly = _CACHE[key] = Polytope(normals, offsets)
    return poly


def detour_candidates(normals: np.ndarray, offsets: np.ndarray, margin_m: float) -> np.ndarray:
    """(k, 3) candidate detour points: the vertices and edge midpoints of the polytope with every
    face pushed out by ``margin_m`` (an edge: two vertices sharing two face planes)."""
    key = (normals.tobytes(), offsets.tobytes(), float(margin_m))
    cand = _CANDIDATES.get(key)
    if cand is None:
        th = offsets + margin_m
        v = _polytope(normals, th).vertices
        active = np.abs(v @ normals.T - th) < 1e-7  # (k, n_s): face planes through each vertex
        mids = [(v[a] + v[b]) / 2 for a, b in combinations(range(len(v)), 2)
                if np.count_nonzero(active[a] & active[b]) >= 2]
        cand = np.vstack([v] + ([np.array(mids)] if mids else []))
        if len(_CANDIDATES) > 256:
            _CANDIDATES.clear()
        _CANDIDATES[key] = cand
    return cand


_CANDIDATES: dict[tuple, np.ndarray] = {}


def detour_point(r: np.ndarray, w: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                 margin_m: float, previous: np.ndarray | None = None,
                 clearance_m: float = np.inf) -> tuple[np.ndarray | None, bool]:
    """The intermediate target when the segment r -> w meets the obstacle inflated by
    ``margin_m`` (at most 0.9 times w's own distance to it, so that w stays reachable), and
    whether its leg on to w is clear; (None, True) when r -> w is clear (or no candidate's first
    leg is clear).

    Candidates whose leg from r clears the obstacle inflated by min(margin_m, clearance_m) / 2
    (``clearance_m``: r's distance to the obstacle, so that a vehicle already close to it can
    still leave); among them those
    whose leg on to w clears it too if any (one detour point suffices), else all (the detour is
    then re-planned from the next position, going round edge by edge); the one minimizing
    abs(r - p) + abs(p - w). ``previous`` (the last step's point) is kept while it stays a valid
    candidate of the same kind within 10 % of the best, so the choice does not chatter.
    """
    # a waypoint closer to the obstacle than the margin must stay reachable: inflate less
    d_w = _distance(w, normals, offsets)
    margin_m = min(margin_m, 0.9 * d_w)
    if margin_m <= 0 or not np.isfinite(_entry(r, w, normals, offsets, margin_m)):
        return None, True
    cand = detour_candidates(normals, offsets, margin_m)
    m1 = 0.5 * min(margin_m, clearance_m)
    prev = np.zeros(3) if previous is None else np.ascontiguousarray(previous, dtype=float)
    j, both = _detour_choice(np.ascontiguousarray(r, dtype=float), np.ascontiguousarray(w, dtype=float),
                             cand, normals, offsets, m1, 0.5 * margin_m, prev, previous is not None)
    if j < 0:
        return None, True
    return cand[j], bool(both)


@numba.njit(cache=True)
def _detour_choice(r, w, cand, normals, offsets, m1, m2, previous, has_previous):
    """:func:`detour_point`'s choice among the candidates (compiled): (index or -1, both legs
    clear). Leg r -> p must clear the obstacle inflated by m1; p -> w by m2 (preferred)."""
    k, nf = cand.shape[0], offsets.shape[0]
    first = np.empty(k, dtype=np.bool_)
    second = np.empty(k, dtype=np.bool_)
    any_first, both = False, False
    for j in range(k):
        first[j] = not np.isfinite(segment_entry_one(r, cand[j], normals, offsets, nf, m1))
        second[j] = not np.isfinite(segment_entry_one(cand[j], w, normals, offsets, nf, m2))
        any_first = any_first or first[j]
        both = both or (first[j] and second[j])
    if not any_first:
        return -1, True
    cost = np.empty(k)
    best = -1
    for j in range(k):
        ok = (first[j] and second[j]) if both else first[j]
        a0, a1, a2 = cand[j, 0] - r[0], cand[j, 1] - r[1], cand[j, 2] - r[2]
        b0, b1, b2 = w[0] - cand[j, 0], w[1] - cand[j, 1], w[2] - cand[j, 2]
        c = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2) + math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        cost[j] = c if ok else np.inf
        if best < 0 or cost[j] < cost[best]:
            best = j
    if has_previous:  # keep last step's point while it stays valid and within 10 % of the best
        for j in range(k):
            ok = (first[j] and second[j]) if both else first[j]
            if ok and abs(cand[j, 0] - previous[0]) < 1e-9 and abs(cand[j, 1] - previous[1]) < 1e-9 \
                    and abs(cand[j, 2] - previous[2]) < 1e-9:
                if cost[j] <= 1.1 * cost[best]:
                    return j, both
                break
    return best, both


@numba.njit(cache=True)
def _distance_into(p, normals, offsets):
    near = np.empty(3)
    nearest_into(p[0], p[1], p[2], normals, offsets, offsets.shape[0], near)
    return math.sqrt((p[0] - near[0]) ** 2 + (p[1] - near[1]) ** 2 + (p[2] - near[2]) ** 2)


def _distance(p: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> float:
    """Euclidean distance (m) from p (3,) to the polytope (0 inside)."""
    return float(_distance_into(np.ascontiguousarray(p, dtype=float), normals, offsets))


def _entry(p0: np.ndarray, p1: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
           margin_m: float) -> float:
    return float(segment_entry_one(np.ascontiguousarray(p0, dtype=float),
                                   np.ascontiguousarray(p1, dtype=float), normals, offsets,
                                   len(offsets), float(margin_m)))


def overshoot_speed(start: np.ndarray, end: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                    margin_m: float, v_ref: float, braking_m_s2: float) -> float:
    """The speed at ``end`` from which a vehicle arriving along start -> end can stop, at
    ``braking_m_s2``, short of the obstacle inflated by ``margin_m`` (and 0.1 m more): the
    reference governor's end speed, sqrt(2 a (D - 0.1 m)) with D the distance from ``end`` along
    the approach direction to the inflated obstacle; ``v_ref`` when that ray misses it within
    the stopping distance from v_ref (the geometry demands no slow-down)."""
    return float(_overshoot_speed(np.ascontiguousarray(start, dtype=float),
                                  np.ascontiguousarray(end, dtype=float), normals, offsets,
                                  float(margin_m), float(v_ref), float(braking_m_s2)))


@numba.njit(cache=True)
def _overshoot_speed(start, end, normals, offsets, margin_m, v_ref, braking_m_s2):
    d0, d1, d2 = end[0] - start[0], end[1] - start[1], end[2] - start[2]
    n = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if n < 1e-9 or braking_m_s2 <= 0:
        return v_ref
    reach = v_ref * v_ref / (2.0 * braking_m_s2) + margin_m + 0.1
    if _distance_into(end, normals, offsets) > reach + 2.0 * margin_m:
        return v_ref  # beyond the ray's reach (face inflation moves a corner by <= sqrt(3) margin)
    far = np.empty(3)
    far[0], far[1], far[2] = end[0] + d0 / n * reach, end[1] + d1 / n * reach, end[2] + d2 / n * reach
    t = segment_entry_one(end, far, normals, offsets, offsets.shape[0], margin_m)
    if not np.isfinite(t):
        return v_ref
    room = t * reach - 0.1
    return min(v_ref, math.sqrt(2.0 * braking_m_s2 * max(room, 0.0)))


def polyline_reference(y: np.ndarray, targets: list[np.ndarray], v_ref: float, T: float,
                       N: int, end_speed: float = np.inf, braking_m_s2: float = np.inf) -> np.ndarray:
    """(N, 3) reference: points at v_ref T spacing along y -> targets[0] -> ... -> targets[-1],
    never past the last one (eqs. (33)-(34) along a polyline).

    With ``end_speed`` < v_ref, the spacing follows the braking profile
    v(s) = min(v_ref, sqrt(end_speed^2 + 2 a (L - s))) at arc length s of the polyline's
    length L, a = ``braking_m_s2``: the reference arrives at the end at ``end_speed``."""
    pts = np.vstack([np.asarray(y, dtype=float)[None]] + [np.asarray(t, dtype=float)[None] for t in targets])
    out = np.empty((N, 3))
    _polyline_reference(pts, float(v_ref), float(T), float(end_speed), float(braking_m_s2), out)
    return out


@numba.njit(cache=True)
def _polyline_reference(pts, v_ref, T, end_speed, braking, out):
    k = pts.shape[0] - 1
    seg = np.empty(k)
    L = 0.0
    for j in range(k):
        d0, d1, d2 = pts[j + 1, 0] - pts[j, 0], pts[j + 1, 1] - pts[j, 1], pts[j + 1, 2] - pts[j, 2]
        seg[j] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        L += seg[j]
    si = 0.0
    for i in range(out.shape[0]):
        if end_speed >= v_ref:
            si = min((v_ref * T) * (i + 1.0), L)
        else:
            v = min(v_ref, math.sqrt(end_speed * end_speed + 2.0 * braking * max(L - si, 0.0)))
            si = min(si + v * T, L)
        # the segment holding arc length si (the last one at the end)
        j, start = 0, 0.0
        while j < k - 1 and start + seg[j] <= si:
            start += seg[j]
            j += 1
        frac = 0.0 if seg[j] == 0.0 else (si - start) / seg[j]
        for c in range(3):
            out[i, c] = pts[j, c] + frac * (pts[j + 1, c] - pts[j, c])
