"""The obstacle: a convex polytope {r : Theta r <= theta} (eq. (4)) in the ground frame G (metres).

**One type.** Every obstacle is a :class:`Polytope`: the paper's face-selection rule (Section 3.3)
and the compiled physics read its planes, so any convex shape enters as its planes. A shape with
its own parameters is a subclass that builds its planes in ``__init__`` and names its config form:

* ``kind`` (class attribute): the name in a config's ``obstacle: {kind: ..., ...}``;
* ``from_config(spec)`` / ``to_config()``: the config mapping and back (``to_config`` rebuilds an
  equal obstacle, so a mission can be written down and re-read);
* optionally ``sample(rng, centre_m, half_m)``: a random instance for the mission generator
  (``mission_options.obstacle_kind``).

Shipped kinds: ``box`` (axis-aligned; keys ``box_min_m``, ``box_max_m``), ``turned_box`` (a box
turned about z: ``centre_m``, ``half_m``, ``yaw_deg``), ``polytope`` (``normals``, ``offsets``)
and ``hull`` (the convex hull of ``vertices_m``). For the first two ``kind`` may be
omitted (the keys name them). A kind outside the package is registered with
:func:`register_obstacle`, found under the entry-point group ``wpmpc_gym.obstacles``, or named as
``"module:Class"`` in the config (so worker processes import it too).

What every consumer needs is a method here: :meth:`Polytope.signed_distance` (and its compiled
kernel :func:`signed_distance_xyz`, the physics' collision test), :meth:`nearest_point` (compiled
:func:`nearest_into`), :meth:`segment_entry`, :meth:`padded` (the planes as
the observation carries them) and :meth:`face_polygons` / ``vertices`` for drawing.

Faces are stored with unit normals, so ``Theta_i r - theta_i`` is the signed distance of r to
the plane of face i (positive on its exterior side). A point is *inside* the obstacle when all
signed distances are < 0 (the boundary counts as outside: the MPC's face constraint (17) allows
the vehicle on the face plane). The penetration depth of an interior point is its distance to the
boundary, ``-max_i(Theta_i r - theta_i)`` (exact for a convex polytope).
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from itertools import combinations
from typing import Any, ClassVar

import numba
import numpy as np

from .config import ConfigError, provide

#: The thinnest obstacle whose collisions the 1 ms physics steps can count, and the farthest face.
MIN_THICKNESS_M = 1e-3
MAX_EXTENT_M = 1e6
#: Entry-point group under which packages outside this repository register obstacle kinds.
ENTRY_POINT_GROUP = "wpmpc_gym.obstacles"


def _no_bools(value: Any, name: str) -> None:
    """True/False given for a number would read as 1/0: refuse them (and strings)."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ConfigError(f"obstacle {name} must hold numbers, got {value!r}")
    if isinstance(value, (list, tuple)):
        for v in value:
            _no_bools(v, name)
    elif isinstance(value, np.ndarray) and value.dtype == bool:
        raise ConfigError(f"obstacle {name} must hold numbers, got booleans")


def _thickness(normals: np.ndarray, offsets: np.ndarray, vertices: np.ndarray) -> float:
    """The polytope's smallest width over its face normals (m): max minus min of n . v."""
    proj = vertices @ normals.T
    return float(np.min(proj.max(axis=0) - proj.min(axis=0)))


class Polytope:
    """A bounded, non-empty convex polytope ``Theta r <= theta`` with unit-norm rows (module docstring).

    Args:
        normals: (n_s, 3) matrix Theta (any non-zero row norms; normalized here).
        offsets: (n_s,) vector theta, m.
    Attributes: ``normals`` (n_s, 3), ``offsets`` (n_s,), ``vertices`` (k, 3) m, ``center`` (3,) m
    (mean of the vertices).
    Raises:
        ConfigError: non-finite numbers, wrong shapes, a zero row, an empty, flat, unbounded or
        thinner-than-1-mm set.
    """

    #: The config name of the shape; subclasses set their own.
    kind: ClassVar[str] = "polytope"
    #: The keys of the config form (besides ``kind``).
    config_keys: ClassVar[tuple[str, ...]] = ("normals", "offsets")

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
        _no_bools(normals, "normals")
        _no_bools(offsets, "offsets")
        norms = np.linalg.norm(a, axis=1)
        if np.any(norms < 1e-12):
            raise ConfigError(f"obstacle: face {int(np.argmin(norms))} has a zero normal")
        self.normals = a / norms[:, None]
        self.offsets = b / norms
        if np.any(np.abs(self.offsets) > MAX_EXTENT_M):
            raise ConfigError(f"obstacle: a face plane lies {np.abs(self.offsets).max():.3g} m from the "
                              f"origin, beyond the plausible {MAX_EXTENT_M:.0e} m")
        if not _positive_span(self.normals):
            raise ConfigError("obstacle: the polytope is unbounded (its normals do not "
                              "positively span R^3)")
        self.vertices = self._vertices()
        if len(self.vertices) < 4:
            raise ConfigError("obstacle: the polytope Theta r <= theta is empty or flat "
                              f"(only {len(self.vertices)} vertices)")
        if _thickness(self.normals, self.offsets, self.vertices) < MIN_THICKNESS_M:
            # a collision inside a sliver could never be counted between 1 ms physics steps
            raise ConfigError(f"obstacle: the polytope is thinner than {MIN_THICKNESS_M * 1e3:.0f} mm "
                              f"({_thickness(self.normals, self.offsets, self.vertices):.1e} m): a "
                              "collision with it could not be counted")
        self.center = self.vertices.mean(axis=0)

    @classmethod
    def box(cls, box_min: Any, box_max: Any) -> Polytope:
        """The axis-aligned box box_min <= r <= box_max (metres, frame G): a :class:`Box`."""
        return Box(box_min, box_max)

    @classmethod
    def from_spec(cls, spec: Any) -> Polytope | None:
        """The config's ``obstacle`` value parsed (:func:`parse_obstacle`)."""
        return parse_obstacle(spec)

    @classmethod
    def from_config(cls, spec: Mapping[str, Any]) -> Polytope:
        """The obstacle of a config mapping holding exactly ``config_keys`` (``kind`` removed)."""
        return cls(spec["normals"], spec["offsets"])

    def to_config(self) -> dict[str, Any]:
        """The config mapping that rebuilds this obstacle (plain lists: YAML/JSON-able)."""
        return {"normals": self.normals.tolist(), "offsets": self.offsets.tolist()}

    @property
    def n_faces(self) -> int:
        return self.normals.shape[0]

    @property
    def planes(self) -> tuple[np.ndarray, np.ndarray]:
        """(Theta (n_s, 3) unit normals, theta (n_s,) m): what the compiled kernels read."""
        return self.normals, self.offsets

    def segment_entry(self, p0: np.ndarray, p1: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
        """For segments p0 -> p1 ((k, 3) m): where each first enters this polytope inflated by
        ``margin_m``, as t_in in [0, 1], else inf ((k,) array); see :func:`segment_entry`."""
        p0 = np.atleast_2d(np.asarray(p0, dtype=float))
        p1 = np.atleast_2d(np.asarray(p1, dtype=float))
        k = p0.shape[0]
        return segment_entry(p0, p1, np.broadcast_to(self.normals, (k,) + self.normals.shape),
                             np.broadcast_to(self.offsets, (k,) + self.offsets.shape), margin_m)

    def face_polygons(self) -> tuple[list[np.ndarray], np.ndarray]:
        """For drawing: each face's vertices (k, 3), ordered around the face, and its outward unit
        normal (faces with fewer than 3 vertices, i.e. redundant planes, are skipped)."""
        faces, kept = [], []
        for n, b in zip(self.normals, self.offsets):
            on = self.vertices[np.abs(self.vertices @ n - b) < 1e-6]
            if len(on) < 3:
                continue
            c = on.mean(axis=0)
            u = on[0] - c
            u /= np.linalg.norm(u)
            v = np.cross(n, u)
            ang = np.arctan2((on - c) @ v, (on - c) @ u)
            faces.append(on[np.argsort(ang)])
            kept.append(n)
        return faces, np.array(kept).reshape(-1, 3)

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Polytope) and self.normals.shape == other.normals.shape
                and bool(np.array_equal(self.normals, other.normals))
                and bool(np.array_equal(self.offsets, other.offsets)))

    __hash__ = None  # type: ignore[assignment]  # mutable arrays: not hashable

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
        idx = np.array(list(combinations(range(self.n_faces), 3)))
        m = self.normals[idx]  # (c, 3, 3): every triple of face planes
        ok = np.abs(np.linalg.det(m)) >= 1e-10
        if not np.any(ok):
            return np.zeros((0, 3))
        p = np.linalg.solve(m[ok], self.offsets[idx[ok]][..., None])[..., 0]
        p = p[np.all(p @ self.normals.T <= self.offsets + 1e-9, axis=1)]
        if len(p) == 0:
            return np.zeros((0, 3))
        return np.unique(np.round(p, 9), axis=0)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_faces={self.n_faces}, center={np.round(self.center, 3).tolist()})"


class Box(Polytope):
    """The axis-aligned box ``box_min_m <= r <= box_max_m`` (m, frame G): the paper's cubes."""

    kind: ClassVar[str] = "box"
    config_keys: ClassVar[tuple[str, ...]] = ("box_min_m", "box_max_m")

    def __init__(self, box_min_m: Any, box_max_m: Any):
        _no_bools(box_min_m, "box_min_m")
        _no_bools(box_max_m, "box_max_m")
        try:
            lo = np.asarray(box_min_m, dtype=float)
            hi = np.asarray(box_max_m, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"obstacle box needs 3-vectors of numbers, got {box_min_m!r}, {box_max_m!r}") from exc
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(np.isfinite(np.r_[lo, hi])):
            raise ConfigError(f"obstacle box needs finite 3-vectors, got {box_min_m!r}, {box_max_m!r}")
        if np.any(lo >= hi):
            raise ConfigError(f"obstacle box is empty: box_min_m {lo.tolist()} must be < "
                              f"box_max_m {hi.tolist()}")
        if np.any(hi - lo < MIN_THICKNESS_M):
            raise ConfigError(f"obstacle box is thinner than {MIN_THICKNESS_M * 1e3:.0f} mm "
                              f"(sides {(hi - lo).tolist()} m): a collision with it could not be counted")
        if np.any(np.abs(np.r_[lo, hi]) > MAX_EXTENT_M):
            raise ConfigError(f"obstacle box corners beyond the plausible {MAX_EXTENT_M:.0e} m")
        # a box needs none of the general checks: built directly (cheap at every reset)
        eye = np.eye(3)
        self.normals = np.vstack([eye, -eye])
        self.offsets = np.r_[hi, -lo]
        self.vertices = np.array([[a, b, c] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])
                                  for c in (lo[2], hi[2])])
        self.center = 0.5 * (lo + hi)

    @classmethod
    def from_config(cls, spec: Mapping[str, Any]) -> Polytope:
        return cls(spec["box_min_m"], spec["box_max_m"])

    def to_config(self) -> dict[str, Any]:
        return {"box_min_m": (-self.offsets[3:]).tolist(), "box_max_m": self.offsets[:3].tolist()}

    @classmethod
    def sample(cls, rng: np.random.Generator, centre_m: np.ndarray, half_m: np.ndarray) -> Polytope:
        """The box centre +- half (draws nothing: the random family's missions of a seed stay
        those of version 0.3)."""
        return Box(centre_m - half_m, centre_m + half_m)


class TurnedBox(Polytope):
    """A box of half-sizes ``half_m`` around ``centre_m`` (m, frame G) turned by ``yaw_deg``
    about the vertical axis z_G: the paper's box, not aligned with the route's axes."""

    kind: ClassVar[str] = "turned_box"
    config_keys: ClassVar[tuple[str, ...]] = ("centre_m", "half_m", "yaw_deg")

    def __init__(self, centre_m: Any, half_m: Any, yaw_deg: Any):
        for name, v in (("centre_m", centre_m), ("half_m", half_m), ("yaw_deg", yaw_deg)):
            _no_bools(v, name)
        try:
            c = np.asarray(centre_m, dtype=float)
            h = np.asarray(half_m, dtype=float)
            yaw = float(yaw_deg)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"obstacle turned_box needs centre_m and half_m 3-vectors and yaw_deg a "
                              f"number, got {centre_m!r}, {half_m!r}, {yaw_deg!r}") from exc
        if c.shape != (3,) or h.shape != (3,) or not np.all(np.isfinite(np.r_[c, h, yaw])):
            raise ConfigError(f"obstacle turned_box needs finite 3-vectors centre_m, half_m and a finite "
                              f"yaw_deg, got {centre_m!r}, {half_m!r}, {yaw_deg!r}")
        if np.any(h <= 0):
            raise ConfigError(f"obstacle turned_box: half_m must be > 0, got {h.tolist()}")
        a = math.radians(yaw)
        ex = np.array([math.cos(a), math.sin(a), 0.0])
        ey = np.array([-math.sin(a), math.cos(a), 0.0])
        axes = np.vstack([ex, ey, [0.0, 0.0, 1.0]])
        super().__init__(np.vstack([axes, -axes]), np.r_[axes @ c + h, -(axes @ c) + h])
        self.params = (c, h, yaw)

    @classmethod
    def from_config(cls, spec: Mapping[str, Any]) -> Polytope:
        return cls(spec["centre_m"], spec["half_m"], spec["yaw_deg"])

    def to_config(self) -> dict[str, Any]:
        c, h, yaw = self.params
        return {"kind": self.kind, "centre_m": c.tolist(), "half_m": h.tolist(), "yaw_deg": yaw}

    @classmethod
    def sample(cls, rng: np.random.Generator, centre_m: np.ndarray, half_m: np.ndarray) -> Polytope:
        """The box centre +- half turned by 20-60 degrees about z (one more draw than a box)."""
        return TurnedBox(centre_m, half_m, float(rng.uniform(20.0, 60.0)))


class Hull(Polytope):
    """The convex hull of points ``vertices_m`` ((k, 3), k >= 4, not coplanar; interior points allowed).

    Its planes are those through three of the points with every point on one side (exact for
    small k: O(k^4); meant for hand-written obstacles of tens of vertices).
    """

    kind: ClassVar[str] = "hull"
    config_keys: ClassVar[tuple[str, ...]] = ("vertices_m",)

    def __init__(self, vertices_m: Any):
        _no_bools(vertices_m, "vertices_m")
        try:
            p = np.asarray(vertices_m, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"obstacle vertices_m must be a list of [x, y, z], got {vertices_m!r}") from exc
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 4 or not np.all(np.isfinite(p)):
            raise ConfigError(f"obstacle vertices_m must be >= 4 finite [x, y, z] points, got {vertices_m!r}")
        if len(p) > 64:
            raise ConfigError(f"obstacle vertices_m has {len(p)} points; at most 64 (give planes instead)")
        scale = max(float(np.ptp(p, axis=0).max()), 1e-12)
        normals: list[np.ndarray] = []
        offsets: list[float] = []
        for i, j, k in combinations(range(len(p)), 3):
            n = np.cross(p[j] - p[i], p[k] - p[i])
            if np.linalg.norm(n) < 1e-9 * scale ** 2:
                continue
            n /= np.linalg.norm(n)
            s = p @ n - n @ p[i]
            tol = 1e-9 * scale
            if np.all(s <= tol):
                cand = (n, float(n @ p[i]))
            elif np.all(s >= -tol):
                cand = (-n, float(-n @ p[i]))
            else:
                continue
            if not any(np.allclose(cand[0], m, atol=1e-9) and abs(cand[1] - o) < tol
                       for m, o in zip(normals, offsets)):
                normals.append(cand[0])
                offsets.append(cand[1])
        if len(normals) < 4:
            raise ConfigError("obstacle vertices_m are coplanar: their hull is flat")
        super().__init__(np.array(normals), np.array(offsets))
        self.points = p

    @classmethod
    def from_config(cls, spec: Mapping[str, Any]) -> Polytope:
        return cls(spec["vertices_m"])

    def to_config(self) -> dict[str, Any]:
        return {"kind": self.kind, "vertices_m": self.points.tolist()}


#: Obstacle kinds by config name (:func:`register_obstacle` adds to it).
OBSTACLE_KINDS: dict[str, type[Polytope]] = {"polytope": Polytope, "box": Box, "turned_box": TurnedBox,
                                             "hull": Hull}


def register_obstacle(cls: type[Polytope]) -> type[Polytope]:
    """Register a Polytope subclass under its ``kind`` (usable as a class decorator)."""
    if not (isinstance(cls, type) and issubclass(cls, Polytope)):
        raise TypeError(f"an obstacle kind must be a subclass of Polytope, got {cls!r}")
    OBSTACLE_KINDS[cls.kind] = cls
    return cls


def obstacle_kind(name: Any) -> type[Polytope]:
    """The class of an obstacle kind: a registered name, an entry point of
    ``wpmpc_gym.obstacles``, or ``"module:Class"``."""
    if not isinstance(name, str) or not name:
        raise ConfigError(f"obstacle kind must be a non-empty string, got {name!r}")
    if name in OBSTACLE_KINDS:
        return OBSTACLE_KINDS[name]
    cls: Any = None
    if ":" in name:
        mod, _, attr = name.partition(":")
        try:
            module = importlib.import_module(mod)
        except ImportError as exc:
            raise ConfigError(f"obstacle kind {name!r}: cannot import it ({exc})") from None
        except Exception as exc:  # the module itself fails: say where, not a raw traceback
            raise ConfigError(f"obstacle kind {name!r}: importing module {mod!r} raised "
                              f"{type(exc).__name__}: {exc}") from None
        cls = getattr(module, attr, None)
        if cls is None:
            raise ConfigError(f"obstacle kind {name!r}: module {mod!r} has no {attr!r}") from None
    else:
        from importlib.metadata import entry_points

        for ep in entry_points(group=ENTRY_POINT_GROUP):
            if ep.name == name:
                try:
                    cls = ep.load()
                except Exception as exc:
                    raise ConfigError(f"obstacle kind {name!r}: loading entry point {ep.value!r} raised "
                                      f"{type(exc).__name__}: {exc}") from None
                break
        if cls is None:
            raise ConfigError(f"unknown obstacle kind {name!r}; known: {sorted(OBSTACLE_KINDS)} "
                              f"(or 'module:Class', or an entry point of {ENTRY_POINT_GROUP!r})")
    if not (isinstance(cls, type) and issubclass(cls, Polytope)):
        raise ConfigError(f"obstacle kind {name!r} is {cls!r}, not a subclass of "
                          "wpmpc_gym.obstacle.Polytope")
    return cls


def parse_obstacle(spec: Any) -> Polytope | None:
    """The config's ``obstacle`` value as an obstacle (or None: no obstacle).

    Accepted: None; a Polytope (any kind); a mapping ``{kind: <name>, <its keys>}``; a mapping
    whose keys are exactly those of ``box`` or ``polytope`` (kind implied); a pair
    ``(Theta, theta)``. Raises ConfigError naming what is wrong.
    """
    if spec is None or isinstance(spec, Polytope):
        return spec
    if isinstance(spec, Mapping):
        keys = set(spec) - {"kind"}
        if "kind" in spec:
            cls = obstacle_kind(spec["kind"])
        else:
            cls = next((c for c in (Box, Polytope) if keys == set(c.config_keys)), None)  # type: ignore[assignment]
            if cls is None:
                raise ConfigError(f"obstacle: expected keys {{box_min_m, box_max_m}}, {{normals, "
                                  f"offsets}} or {{kind: ..., ...}} (kinds: {sorted(OBSTACLE_KINDS)}), "
                                  f"got {sorted(keys)}")
        if keys != set(cls.config_keys):
            raise ConfigError(f"obstacle of kind {cls.kind!r} takes the keys {list(cls.config_keys)}, "
                              f"got {sorted(keys)}")
        ob = cls.from_config({k: spec[k] for k in keys})
        if not isinstance(ob, Polytope):
            raise ConfigError(f"obstacle kind {cls.kind!r}: from_config returned {type(ob).__name__}, "
                              "not a Polytope")
        return ob
    if isinstance(spec, (tuple, list)) and len(spec) == 2:
        return Polytope(spec[0], spec[1])
    raise ConfigError(f"obstacle: cannot read {spec!r}; give None, a box dict, a "
                      "normals/offsets dict, {kind: ..., ...} or a pair (Theta, theta)")


def _positive_span(normals: np.ndarray) -> bool:
    """True when no non-zero d has normals @ d <= 0 (no recession direction): the set is bounded.

    The cone {d : normals d <= 0}, if not {0}, contains an extreme ray or a line on which two
    faces are active (d = +-(n_i x n_j)), or, when all normals are parallel, a direction
    orthogonal to them (+-(n_i x e_k)). Testing those candidates is therefore exact.
    """
    n = len(normals)
    i, j = np.triu_indices(n, 1)
    cands = np.vstack([np.cross(normals[i], normals[j]),
                       np.cross(np.repeat(normals, 3, axis=0), np.tile(np.eye(3), (n, 1)))])
    cands = cands[np.linalg.norm(cands, axis=1) > 1e-12]
    cands = np.vstack([cands, -cands])
    return not bool(np.any(np.all(cands @ normals.T <= 1e-12, axis=1)))


@numba.njit(cache=True, inline="always")
def signed_distance_xyz(x0, x1, x2, normals, offsets, n_faces):
    """max_i(Theta_i x - theta_i) over the first n_faces unit-normal faces (compiled form of
    Polytope.signed_distance; also the physics' per-step collision test)."""
    sd = -np.inf
    for f in range(n_faces):
        val = normals[f, 0] * x0 + normals[f, 1] * x1 + normals[f, 2] * x2 - offsets[f]
        if val > sd:
            sd = val
    return sd


@numba.njit(cache=True, inline="always")
def _feasible(x0, x1, x2, normals, offsets, n_faces):
    return signed_distance_xyz(x0, x1, x2, normals, offsets, n_faces) <= 1e-9


@numba.njit(cache=True)
def nearest_into(r0, r1, r2, normals, offsets, n_faces, out):
    """Projection of (r0, r1, r2) onto {x : normals x <= offsets} (unit normals), written to out.

    The projection is the unique point satisfying the KKT conditions; it lies in the relative
    interior of a face, an edge or at a vertex, so try the sets of 1, 2 and 3 faces in turn:
    project onto their planes' intersection, accept if the multipliers are >= 0 and the point
    is feasible. No allocation: about 0.1-1 us for a cube.
    """
    if _feasible(r0, r1, r2, normals, offsets, n_faces):
        out[0], out[1], out[2] = r0, r1, r2
        return
    for i in range(n_faces):  # faces: x = r - s_i n_i
        si = normals[i, 0] * r0 + normals[i, 1] * r1 + normals[i, 2] * r2 - offsets[i]
        if si <= 0:
            continue
        x0, x1, x2 = r0 - si * normals[i, 0], r1 - si * normals[i, 1], r2 - si * normals[i, 2]
        if _feasible(x0, x1, x2, normals, offsets, n_faces):
            out[0], out[1], out[2] = x0, x1, x2
            return
    for i in range(n_faces):  # edges: x = r - l_i n_i - l_j n_j, Gram [[1, c], [c, 1]]
        si = normals[i, 0] * r0 + normals[i, 1] * r1 + normals[i, 2] * r2 - offsets[i]
        for j in range(i + 1, n_faces):
            sj = normals[j, 0] * r0 + normals[j, 1] * r1 + normals[j, 2] * r2 - offsets[j]
            c = normals[i, 0] * normals[j, 0] + normals[i, 1] * normals[j, 1] + normals[i, 2] * normals[j, 2]
            det = 1.0 - c * c
            if det < 1e-12:
                continue
            li = (si - c * sj) / det
            lj = (sj - c * si) / det
            if li < 0 or lj < 0:
                continue
            x0 = r0 - li * normals[i, 0] - lj * normals[j, 0]
            x1 = r1 - li * normals[i, 1] - lj * normals[j, 1]
            x2 = r2 - li * normals[i, 2] - lj * normals[j, 2]
            if _feasible(x0, x1, x2, normals, offsets, n_faces):
                out[0], out[1], out[2] = x0, x1, x2
                return
    for i in range(n_faces):  # vertices: the intersection of three planes
        for j in range(i + 1, n_faces):
            for k in range(j + 1, n_faces):
                a, b, d = normals[i], normals[j], normals[k]
                # M = [a; b; d], M^-1 = [b x d, d x a, a x b] / det(M)
                bd0, bd1, bd2 = b[1] * d[2] - b[2] * d[1], b[2] * d[0] - b[0] * d[2], b[0] * d[1] - b[1] * d[0]
                da0, da1, da2 = d[1] * a[2] - d[2] * a[1], d[2] * a[0] - d[0] * a[2], d[0] * a[1] - d[1] * a[0]
                ab0, ab1, ab2 = a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
                det = a[0] * bd0 + a[1] * bd1 + a[2] * bd2
                if abs(det) < 1e-10:
                    continue
                oi, oj, ok = offsets[i], offsets[j], offsets[k]
                x0 = (oi * bd0 + oj * da0 + ok * ab0) / det
                x1 = (oi * bd1 + oj * da1 + ok * ab1) / det
                x2 = (oi * bd2 + oj * da2 + ok * ab2) / det
                if not _feasible(x0, x1, x2, normals, offsets, n_faces):
                    continue
                # multipliers: r - x = M^T l  ->  l = M^-T (r - x)
                e0, e1, e2 = r0 - x0, r1 - x1, r2 - x2
                li = (e0 * bd0 + e1 * bd1 + e2 * bd2) / det
                lj = (e0 * da0 + e1 * da1 + e2 * da2) / det
                lk = (e0 * ab0 + e1 * ab1 + e2 * ab2) / det
                if li >= -1e-12 and lj >= -1e-12 and lk >= -1e-12:
                    out[0], out[1], out[2] = x0, x1, x2
                    return
    out[0], out[1], out[2] = np.nan, np.nan, np.nan  # unreachable for a non-empty polytope


@numba.njit(cache=True)
def nearest_point(r, normals, offsets, n_faces):
    """Euclidean projection of r (3,) onto {x : normals x <= offsets} (unit-norm rows)."""
    out = np.empty(3)
    nearest_into(r[0], r[1], r[2], normals, offsets, n_faces, out)
    return out


@numba.njit(cache=True)
def to_nearest_of_set(r0, r1, r2, normals, offsets, n_faces, scratch, out):
    """Vector from r = (r0, r1, r2) to the nearest point of the nearest obstacle of a set,
    written to out (3,) (0 inside an obstacle or without any); returns (its slot, the distance),
    (-1, inf) for an empty set. normals (K, F, 3), offsets (K, F), n_faces (K,) (0 = empty
    slot); scratch (3,) workspace. Ties go to the lower slot."""
    best, best_d = -1, np.inf
    out[0] = out[1] = out[2] = 0.0
    for k in range(n_faces.shape[0]):
        if n_faces[k] == 0:
            continue
        nearest_into(r0, r1, r2, normals[k], offsets[k], n_faces[k], scratch)
        d0, d1, d2 = scratch[0] - r0, scratch[1] - r1, scratch[2] - r2
        d = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2)
        if d < best_d:
            best, best_d = k, d
            out[0], out[1], out[2] = d0, d1, d2
    return best, best_d


@numba.njit(cache=True)
def to_each_of_set(r0, r1, r2, normals, offsets, n_faces, scratch, to_all, dist_all, wanted):
    """For the ``wanted`` nearest obstacles of a set (at least), the vector from r to each one's
    nearest point (to_all (K, 3); 0 inside it) and its length (dist_all (K,)); the others' (and
    empty slots') dist_all is inf. Returns the nearest slot (-1 for an empty set; ties go to the
    lower slot). Arguments as :func:`to_nearest_of_set`.

    The face-plane violation max_i(Theta_i r - theta_i) is a lower bound of the distance, so the
    obstacles are projected in the order of that bound until the next bound exceeds the
    ``wanted``-th distance found: far obstacles cost a few dot products, not a projection.
    """
    K = n_faces.shape[0]
    bound = np.empty(K)
    for k in range(K):
        dist_all[k] = np.inf
        to_all[k, 0] = to_all[k, 1] = to_all[k, 2] = 0.0
        bound[k] = np.inf
        if n_faces[k] > 0:
            bound[k] = max(signed_distance_xyz(r0, r1, r2, normals[k], offsets[k], n_faces[k]), 0.0)
    order = np.argsort(bound, kind="mergesort")
    found = np.empty(K)  # the distances found so far, to know the wanted-th smallest
    best, best_d, n_found = -1, np.inf, 0
    for t in range(K):
        k = order[t]
        if not np.isfinite(bound[k]):
            break  # empty slots sort last
        if n_found >= wanted:
            srt = np.sort(found[:n_found])
            if bound[k] > srt[wanted - 1]:
                break  # this one and the rest are farther than the wanted nearest
        nearest_into(r0, r1, r2, normals[k], offsets[k], n_faces[k], scratch)
        d0, d1, d2 = scratch[0] - r0, scratch[1] - r1, scratch[2] - r2
        to_all[k, 0], to_all[k, 1], to_all[k, 2] = d0, d1, d2
        dist_all[k] = math.sqrt(d0 ** 2 + d1 ** 2 + d2 ** 2)
        found[n_found] = dist_all[k]
        n_found += 1
        if dist_all[k] < best_d or dist_all[k] == best_d and k < best:
            best, best_d = k, dist_all[k]
    return best


@numba.njit(cache=True)
def segment_entry_one(p0, p1, normals, offsets, n_faces, margin):
    """:func:`segment_entry` for one segment p0 -> p1 (3,) and one polytope (compiled):
    t_in in [0, 1] where it meets the polytope inflated by ``margin``, else inf."""
    t_lo, t_hi = 0.0, 1.0
    for f in range(n_faces):
        a = (normals[f, 0] * (p1[0] - p0[0]) + normals[f, 1] * (p1[1] - p0[1])
             + normals[f, 2] * (p1[2] - p0[2]))
        b = offsets[f] + margin - (normals[f, 0] * p0[0] + normals[f, 1] * p0[1] + normals[f, 2] * p0[2])
        if a == 0.0:
            if b < 0.0:
                return np.inf
        elif a < 0.0:
            t_lo = max(t_lo, b / a)
        else:
            t_hi = min(t_hi, b / a)
    return t_lo if t_lo <= t_hi else np.inf


def segment_entry(p0: np.ndarray, p1: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                  margin: float | np.ndarray = 0.0) -> np.ndarray:
    """Where the segments p0 -> p1 first enter the polytopes inflated by ``margin`` (batched).

    Liang-Barsky clipping against the half-spaces Theta_i r <= theta_i + margin: the segment
    p0 + t (p1 - p0), t in [0, 1], meets the inflated polytope on [t_in, t_out].

    Args: p0, p1 (n, 3) m; normals (n, F, 3) unit (padding rows zero); offsets (n, F) m
    (padding rows > 0, so they never bind); margin m, scalar or (n,).
    Returns: (n,) t_in in [0, 1] where the segment meets the inflated polytope, else ``inf``.
    """
    d = p1 - p0
    a = np.einsum("nfc,nc->nf", normals, d)  # rate of approach to each plane along t
    b = offsets + np.reshape(margin, (-1, 1)) - np.einsum("nfc,nc->nf", normals, p0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = b / a
    t_lo = np.max(np.where(a < 0, ratio, -np.inf), axis=1, initial=0.0)
    t_hi = np.min(np.where(a > 0, ratio, np.inf), axis=1, initial=1.0)
    parallel_out = np.any((a == 0) & (b < 0), axis=1)
    hit = (t_lo <= t_hi) & ~parallel_out
    return np.where(hit, t_lo, np.inf)


# the config's obstacle checks (config.py imports no module above it)
provide("parse_obstacle", parse_obstacle)
provide("obstacle_kind", obstacle_kind)
