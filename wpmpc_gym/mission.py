"""Missions: waypoint sequences, the switching rule of eq. (35), the reference polyline, and a
seeded random-mission generator for learning and held-out evaluation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from .config import ConfigError, EnvConfig, provide
from .obstacle import Polytope
from .obstacle import obstacle_kind as _obstacle_kind


@dataclass(frozen=True)
class Mission:
    """One episode's task, all in frame G, SI units.

    waypoints: (q, 3) sequence w(1..q), m. reference_speed: v_ref, m/s. detection_radius: lambda,
    m. obstacle: the (first) polytope or None. disturbance: constant f_d, N. obstacles: every
    obstacle of the mission (``obstacle`` is its first; given either way, the other is filled).
    """

    waypoints: np.ndarray
    reference_speed: float
    detection_radius: float
    obstacle: Polytope | None
    disturbance: np.ndarray
    obstacles: tuple = ()

    def __post_init__(self) -> None:
        if self.obstacles and self.obstacle is None:
            object.__setattr__(self, "obstacle", self.obstacles[0])
        elif not self.obstacles and self.obstacle is not None:
            object.__setattr__(self, "obstacles", (self.obstacle,))
        elif self.obstacles and self.obstacles[0] is not self.obstacle:
            raise ValueError("Mission: obstacle must be the first of obstacles")
        object.__setattr__(self, "obstacles", tuple(self.obstacles))

    @classmethod
    def from_config(cls, cfg: EnvConfig) -> Mission:
        """Build the mission of a validated config, checking the waypoints against the obstacle."""
        shapes = cfg.obstacle_shapes
        w = np.array(cfg.waypoints_m, dtype=float).reshape(-1, 3)
        lo, hi = np.array(cfg.position_min_m), np.array(cfg.position_max_m)
        for k, obstacle in enumerate(shapes):
            name = "the obstacle" if len(shapes) == 1 else f"obstacle {k}"
            obstacle.padded(cfg.max_obstacle_faces)  # raises when it has too many faces
            inside = obstacle.contains(w)
            if np.any(inside):
                j = int(np.argmax(inside))
                raise ConfigError(f"waypoint {j} {w[j].tolist()} lies inside {name}")
            if np.any(obstacle.vertices.min(0) < lo) or np.any(obstacle.vertices.max(0) > hi):
                raise ConfigError(f"{'obstacle' if len(shapes) == 1 else name} reaches outside the "
                                  f"position box [{lo.tolist()}, {hi.tolist()}]")
        return cls(w, float(cfg.reference_speed_m_s), float(cfg.detection_radius_m),
                   shapes[0] if shapes else None, np.array(cfg.disturbance_force_n, dtype=float),
                   tuple(shapes))


@numba.njit(cache=True)
def switch_step(px, py, pz, waypoints, q, index, radius, last_reached):
    """Eq. (35) for one vehicle at position (px, py, pz): inside the ball of radius lambda around
    the current waypoint w(index), the next one becomes current (once per instant); at the last
    one, mark it reached. waypoints (Q, 3) padded, q of them real.

    Returns (newly reached at this instant, new index, new last_reached).
    """
    w = waypoints[index]
    hit = math.sqrt((px - w[0]) ** 2 + (py - w[1]) ** 2 + (pz - w[2]) ** 2) <= radius
    is_last = index == q - 1
    newly = hit and not (is_last and last_reached)
    if hit and is_last:
        last_reached = True
    if hit and not is_last:
        index += 1
    return newly, index, last_reached


@numba.njit(cache=True)
def switch_waypoints(position, waypoints, n_waypoints, index, radius, last_reached):
    """:func:`switch_step` for a batch.

    Args: position (n, 3); waypoints (n, Q, 3) padded; n_waypoints (n,); index (n,) current
    waypoint, updated in place; radius (n,); last_reached (n,) bool, updated in place.
    Returns: (n,) bool, which vehicles reached a waypoint at this instant.
    """
    newly = np.zeros(position.shape[0], dtype=np.bool_)
    for v in range(position.shape[0]):
        newly[v], index[v], last_reached[v] = switch_step(
            position[v, 0], position[v, 1], position[v, 2], waypoints[v], n_waypoints[v],
            index[v], radius[v], last_reached[v])
    return newly


@numba.njit(cache=True, inline="always")
def segment_distance(p, a, b):
    ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    den = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
    t = 0.0
    if den > 0:
        t = ((p[0] - a[0]) * ab0 + (p[1] - a[1]) * ab1 + (p[2] - a[2]) * ab2) / den
        t = min(max(t, 0.0), 1.0)
    d0, d1, d2 = p[0] - a[0] - t * ab0, p[1] - a[1] - t * ab1, p[2] - a[2] - t * ab2
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


def sample_mission(rng: np.random.Generator, cfg: EnvConfig, *, n_waypoints: tuple[int, int] = (2, 5),
                   leg_length_m: tuple[float, float] = (4.0, 15.0),
                   speed_m_s: tuple[float, float] = (1.0, 5.0), p_obstacle: float = 0.9,
                   p_disturbance: float = 0.3, max_disturbance_n: float = 0.5,
                   corner_fraction: float = 0.7, leg_offset_m: float = 1.0,
                   p_paper_like: float = 0.0, obstacle_kind: str = "box") -> dict:
    """Draw a random mission as config overrides (waypoints, speed, obstacle, disturbance).

    With probability ``p_paper_like`` the mission comes from the paper-like family instead
    (``wpmpc_gym.families``; it shares ``speed_m_s``, ``p_obstacle``, ``p_disturbance`` and
    ``max_disturbance_n``). At 0, the default, no draw is spent on the choice: the missions of a
    seed are those of version 0.3.

    * v_ref uniform in ``speed_m_s``.
    * Waypoints: w(1) uniform in the position box shrunk by 5 m; each next one at a random
      direction and a leg length in ``leg_length_m``, redrawn until inside the shrunk box; the
      route is cut short so that its length stays within 0.7 v_ref (time_limit_s - 10 s), so a
      competent agent can finish before the time limit.
    * Obstacle (probability ``p_obstacle``): an axis-aligned box with sides 0.5-2 m placed where it
      matters, at an interior waypoint's overshoot region (just past the corner along the
      incoming leg, like the paper's cubes) with probability ``corner_fraction``, else across a
      leg near its midpoint with a normal offset of scale ``leg_offset_m`` per axis (smaller: on
      the route more often). Redrawn until every waypoint is at least lambda + 0.5 m away.
      ``obstacle_kind`` names the shape (``wpmpc_gym.obstacle``): its ``sample(rng, centre, half)``
      gives the instance (a box draws nothing more).
    * Disturbance (probability ``p_disturbance``): a horizontal f_d with |f_d| <= max_disturbance_n.

    The same generator state gives the same mission, so held-out sets are seeds.
    """
    if p_paper_like > 0 and rng.random() < p_paper_like:
        from .families import sample_paper_like

        return sample_paper_like(rng, cfg, speed_m_s=speed_m_s, p_obstacle=p_obstacle,
                                 p_disturbance=p_disturbance, max_disturbance_n=max_disturbance_n)
    box_lo, box_hi = np.array(cfg.position_min_m), np.array(cfg.position_max_m)
    margin = np.minimum(5.0, 0.25 * (box_hi - box_lo))
    lo, hi = box_lo + margin, box_hi - margin
    v_ref = float(rng.uniform(*speed_m_s))
    route = _sample_route(rng, cfg, lo, hi, v_ref, n_waypoints, leg_length_m)
    out: dict = {"waypoints_m": route.tolist(), "reference_speed_m_s": v_ref}
    out["obstacle"] = _sample_obstacle(rng, cfg, route, lo, hi, p_obstacle, corner_fraction,
                                       leg_offset_m, obstacle_kind)
    f = np.zeros(3)
    if rng.random() < p_disturbance:
        ang = rng.uniform(0, 2 * np.pi)
        f[:2] = rng.uniform(0, max_disturbance_n) * np.array([np.cos(ang), np.sin(ang)])
    out["disturbance_force_n"] = f.tolist()
    return out


def _sample_route(rng: np.random.Generator, cfg: EnvConfig, lo: np.ndarray, hi: np.ndarray,
                  v_ref: float, n_waypoints: tuple[int, int], leg_length_m: tuple[float, float]
                  ) -> np.ndarray:
    """The waypoints (q, 3) of :func:`sample_mission`, inside the shrunk box [lo, hi]."""
    # Keep the route flyable before the time limit: length <= 0.7 v_ref (time limit - 10 s).
    budget = 0.7 * v_ref * max(cfg.time_limit_s - 10.0, 0.5 * cfg.time_limit_s)
    q = int(rng.integers(n_waypoints[0], n_waypoints[1] + 1))
    w = [rng.uniform(lo, hi)]
    for _ in range(1000):
        if len(w) == q or (len(w) >= 2 and budget < leg_length_m[0]):
            break
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        length = min(rng.uniform(*leg_length_m), max(budget, 1.0))
        nxt = w[-1] + d * length
        if np.all(nxt >= lo) and np.all(nxt <= hi):
            w.append(nxt)
            budget -= length
    if len(w) < 2:
        raise ConfigError(f"sample_mission: no leg of {leg_length_m} m fits in the position box "
                          f"[{cfg.position_min_m}, {cfg.position_max_m}]")
    return np.array(w)


def _sample_obstacle(rng: np.random.Generator, cfg: EnvConfig, route: np.ndarray, lo: np.ndarray,
                     hi: np.ndarray, p_obstacle: float, corner_fraction: float, leg_offset_m: float,
                     kind: str) -> dict | None:
    """The obstacle config of :func:`sample_mission` (None: no obstacle this time)."""
    sample_shape = getattr(_obstacle_kind(kind), "sample", None)
    if not callable(sample_shape):
        raise ConfigError(f"sample_mission: obstacle kind {kind!r} has no sample(rng, "
                          "centre_m, half_m)")
    if rng.random() >= p_obstacle:
        return None
    q = len(route)
    margin = cfg.detection_radius_m + 0.5
    for _ in range(100):
        half = rng.uniform(0.25, 1.0, size=3)
        if q >= 3 and rng.random() < corner_fraction:
            j = int(rng.integers(1, q - 1))
            inc = (route[j] - route[j - 1]) / np.linalg.norm(route[j] - route[j - 1])
            centre = route[j] + inc * rng.uniform(1.0, 3.0) + rng.normal(scale=0.5, size=3)
        else:
            j = int(rng.integers(0, q - 1))
            centre = 0.5 * (route[j] + route[j + 1]) + rng.normal(scale=leg_offset_m, size=3)
        poly = sample_shape(rng, centre, half)
        if all(poly.distance(p) >= margin for p in route) \
                and np.all(poly.vertices.min(0) > lo - 5.0) and np.all(poly.vertices.max(0) < hi + 5.0):
            return poly.to_config()
    return None


# the config's mission_options checks read the sampler's keywords (config.py imports no module above it)
provide("sample_mission", sample_mission)
