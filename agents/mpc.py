"""The paper's incremental condensed MPC (Section 3) as a deterministic agent with SB3's predict().

Design model, eqs. (6)-(10): u = f_bar / m + g_G, x = [r; r'], double integrator with period T:
    A = [[I, T I], [0, I]],  B = [[T^2/2 I], [T I]],  C = [I, 0].
Velocity form, eqs. (11)-(13): z_k = [Delta x_k; y_k],
    A~ = [[A, 0], [C A, I]],  B~ = [[B], [C B]],  C~ = [0, I].
Condensed prediction, eqs. (18)-(21): Y_k = calA z_k + calB Delta U_k.
Constraints, eqs. (22)-(31): position box on every predicted output, the chosen face
-Theta_i y <= -theta_i on every predicted output, the thrust box on every predicted input through
U_k = [u_{k-1}]_N + T_N Delta U_k (eq. (27)).
Cost, eq. (36): J = |Y_k - Ybar_k|^2 + rho |Delta U_k|^2, and u*_k = u_{k-1} + Delta u*_k.
Reference, eqs. (33)-(34): a straight line from y_k towards the current waypoint at v_ref T per
step, never past it; after the last waypoint is reached, the last waypoint itself.
Obstacle, Section 3.3: ignored while d*_k > beta; within beta, a face i with both the vehicle and
the current waypoint on its exterior side. Choice among several ("for some i"): ``face_rule``.

What the agent reads: the observation (layout in wpmpc_gym.core / the env docstring) and its
config: never the env's state. Memory per env: the previous state x_{k-1} (for Delta x_k) and the
QP warm start; both are reset by ``episode_start``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from wpmpc_gym import core as layout
from wpmpc_gym.actions import to_normalized
from wpmpc_gym.config import ConfigError, EnvConfig, load_yaml

from .envinfo import config_path_of, env_config_of
from .qp import INF, QPBackend, make_backend

FACE_RULES = ("max_margin", "nearest")
NO_FACE_RULES = ("vehicle_face", "ignore")


@dataclass(frozen=True)
class MPCConfig:
    """The controller's parameters (Table 1 and Section 3), the ``mpc`` section of a config."""

    horizon: int = 20  # N
    control_weight: float = 20.0  # rho of eq. (36)
    perception_radius_m: float = 1.0  # beta of eq. (16)
    obstacle_avoidance: bool = True  # False: the paper's "without deviation" column
    face_rule: str = "max_margin"  # which qualifying face: see select_face
    no_face_rule: str = "vehicle_face"  # what to do when no face qualifies: see select_face
    solver: str = "osqp"  # "osqp" or "daqp"
    osqp: dict = field(default_factory=lambda: {
        "eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 20000, "polishing": False,
        "adaptive_rho": True, "verbose": False, "warm_starting": True})
    daqp: dict = field(default_factory=lambda: {"primal_tol": 1e-9})
    soft_weight_linear: float = 1e3  # slack penalty (per m) of the softened fallback QP
    soft_weight_quadratic: float = 1e3  # slack penalty (per m^2) of the softened fallback QP

    def validate(self) -> None:
        if not isinstance(self.horizon, int) or self.horizon < 1:
            raise ConfigError(f"mpc.horizon must be an int >= 1, got {self.horizon!r}")
        for k in ("control_weight", "soft_weight_linear", "soft_weight_quadratic"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f"mpc.{k} must be a finite number > 0, got {v!r}")
        b = self.perception_radius_m
        if not (isinstance(b, (int, float)) and math.isfinite(b) and b >= 0):
            raise ConfigError(f"mpc.perception_radius_m must be finite and >= 0, got {b!r}")
        if self.face_rule not in FACE_RULES:
            raise ConfigError(f"mpc.face_rule must be one of {FACE_RULES}, got {self.face_rule!r}")
        if self.no_face_rule not in NO_FACE_RULES:
            raise ConfigError(f"mpc.no_face_rule must be one of {NO_FACE_RULES}, "
                              f"got {self.no_face_rule!r}")
        if self.solver not in ("osqp", "daqp"):
            raise ConfigError(f"mpc.solver must be 'osqp' or 'daqp', got {self.solver!r}")

    @classmethod
    def from_dict(cls, d: dict) -> "MPCConfig":
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} in section 'mpc'; known: {sorted(names)}")
        base = cls()
        d = dict(d)
        for k in ("osqp", "daqp"):
            if k in d:
                d[k] = {**getattr(base, k), **d[k]}
        cfg = cls(**d)
        cfg.validate()
        return cfg


# ------------------------------------------------------------------ model and prediction


def prediction_matrices(T: float, N: int) -> dict[str, np.ndarray]:
    """Eqs. (8)-(13), (20)-(21), (27)-(28): the condensed incremental model.

    Returns A~ (9, 9), B~ (9, 3), C~ (3, 9), calA (3N, 9), calB (3N, 3N), T_N (3N, 3N).
    """
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    A = np.block([[I3, T * I3], [Z3, I3]])
    B = np.vstack([0.5 * T * T * I3, T * I3])
    C = np.hstack([I3, Z3])
    At = np.block([[A, np.zeros((6, 3))], [C @ A, I3]])
    Bt = np.vstack([B, C @ B])
    Ct = np.hstack([np.zeros((3, 6)), I3])
    calA = np.zeros((3 * N, 9))
    calB = np.zeros((3 * N, 3 * N))
    Ap = np.eye(9)
    powers = []  # C~ A~^k B~, k = 0..N-1
    for k in range(N):
        powers.append(Ct @ Ap @ Bt)
        Ap = At @ Ap
        calA[3 * k:3 * k + 3] = Ct @ Ap
    for i in range(N):
        for j in range(i + 1):
            calB[3 * i:3 * i + 3, 3 * j:3 * j + 3] = powers[i - j]
    TN = np.kron(np.tril(np.ones((N, N))), I3)
    return {"At": At, "Bt": Bt, "Ct": Ct, "calA": calA, "calB": calB, "TN": TN}


def reference(y: np.ndarray, waypoint: np.ndarray, v_ref: float, T: float, N: int,
              hold: bool) -> np.ndarray:
    """Eqs. (33)-(34): (N, 3) reference outputs ybar_{k+1..k+N|k} from ybar_{k|k} = y_k."""
    if hold:
        return np.broadcast_to(waypoint, (N, 3)).copy()
    d = waypoint - y
    dist = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if dist == 0.0:
        return np.broadcast_to(waypoint, (N, 3)).copy()
    steps = (v_ref * T) * _STEPS[N]
    ref = y + steps[:, None] * (d / dist)
    ref[steps > dist] = waypoint  # eq. (34): never past the waypoint
    return ref


class _Steps(dict):
    """1, 2, ..., N as float arrays, built once per horizon."""

    def __missing__(self, n: int) -> np.ndarray:
        self[n] = np.arange(1.0, n + 1.0)
        return self[n]


_STEPS = _Steps()


def select_face(r: np.ndarray, w: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                distance: float, beta: float, face_rule: str = "max_margin",
                no_face_rule: str = "vehicle_face") -> tuple[int, str]:
    """Section 3.3: the face whose exterior half-space constrains the predicted outputs.

    Args: vehicle position r (3,), current waypoint w (3,), unit-normal faces (n_s, 3), (n_s,),
    distance d*_k from r to the obstacle (m), perception radius beta (m).
    Returns (face index or -1, reason), reason one of "beyond_beta", "qualified", "no_face",
    "inside".

    * ``d*_k > beta``: no face (eq. (16)).
    * Qualifying faces: Theta_i r >= theta_i and Theta_i w >= theta_i (r, w in I_i).
      ``max_margin`` (default) picks the one maximizing min(Theta_i r - theta_i, Theta_i w - theta_i):
      the plane separating both points from the obstacle with the most room, i.e. the constraint
      that cuts off the least around the vehicle and its goal. ``nearest`` picks the face whose
      plane is farthest from r among qualifying ones, i.e. the face the nearest point lies on.
    * None qualifies (the waypoint is behind the obstacle as seen from the vehicle):
      ``vehicle_face`` (default) keeps the vehicle out with the face of largest Theta_i r - theta_i
      (safety first; the vehicle may then stall at the face), ``ignore`` drops the obstacle.
    * The vehicle inside the obstacle (no face holds it): no face; the constraint could not hold.
    """
    if distance > beta:
        return -1, "beyond_beta"
    sr = normals @ r - offsets
    sw = normals @ w - offsets
    ok = (sr >= 0) & (sw >= 0)
    if np.any(ok):
        score = np.minimum(sr, sw) if face_rule == "max_margin" else sr
        score = np.where(ok, score, -np.inf)
        return int(np.argmax(score)), "qualified"
    if not np.any(sr >= 0):
        return -1, "inside"
    if no_face_rule == "vehicle_face":
        return int(np.argmax(sr)), "no_face"
    return -1, "no_face"


@dataclass
class Plan:
    """What the MPC decided at one instant (one env): for evaluation and plots."""

    Y: np.ndarray  # (N, 3) predicted outputs y_{k+1..k+N|k}, m
    Ybar: np.ndarray  # (N, 3) reference, m
    face: int  # active obstacle face, -1 for none
    face_reason: str
    status: str  # "optimal", "inaccurate", "soft_fallback", "hold_fallback"
    qp_status: str  # the hard QP's solver status
    iterations: int
    solve_time_s: float  # QP solve time(s) of this step, s
    thrust_n: np.ndarray  # (3,) commanded thrust vector f_bar, N, frame G


# ------------------------------------------------------------------ the QP


class CondensedMPC:
    """The QP of eqs. (30), (36) for one vehicle, built once and updated in place each step."""

    def __init__(self, mpc: MPCConfig, T: float, mass_kg: float, gravity_m_s2: float,
                 position_min: np.ndarray, position_max: np.ndarray,
                 thrust_min: np.ndarray, thrust_max: np.ndarray):
        self.cfg = mpc
        N = self.N = mpc.horizon
        self.T, self.m = T, mass_kg
        self.g = np.array([0.0, 0.0, -gravity_m_s2])  # g_G
        M = prediction_matrices(T, N)
        self.calA, self.calB, self.TN = M["calA"], M["calB"], M["TN"]
        self.H = 2.0 * (self.calB.T @ self.calB + mpc.control_weight * np.eye(3 * N))
        self._qz = 2.0 * self.calB.T @ self.calA  # q = _qz z - _qy Ybar
        self._qy = 2.0 * self.calB.T
        self.rmin_N = np.tile(position_min, N)
        self.rmax_N = np.tile(position_max, N)
        self.umin_N = np.tile(np.asarray(thrust_min) / mass_kg + self.g, N)  # eq. (15)
        self.umax_N = np.tile(np.asarray(thrust_max) / mass_kg + self.g, N)
        nv = 3 * N
        # Hard QP rows: [position box (3N); obstacle face (N); input box (3N)].
        blocks_pattern = np.kron(np.tril(np.ones((N, N))), np.ones((1, 3))) > 0  # (N, 3N)
        self.A_hard = np.vstack([self.calB, np.zeros((N, nv)), self.TN])
        pat_hard = np.vstack([self.calB != 0, blocks_pattern, self.TN != 0])
        self.obs_rows = np.arange(3 * N, 4 * N)
        # Soft QP: variables [dU (3N); s_box (3N); s_obs (N)], rows
        # [calB dU - s_box <= rmax - calA z; calB dU + s_box >= rmin - calA z;
        #  O calB dU + s_obs >= theta - O calA z; T_N dU in input box; s >= 0].
        I, Z = np.eye, np.zeros
        self.A_soft = np.block([
            [self.calB, -I(nv), Z((nv, N))],
            [self.calB, I(nv), Z((nv, N))],
            [Z((N, nv)), Z((N, nv)), I(N)],
            [self.TN, Z((nv, nv)), Z((nv, N))],
            [Z((4 * N, nv)), I(4 * N)],
        ])
        pat_soft = self.A_soft != 0
        pat_soft[2 * nv:2 * nv + N, :nv] = blocks_pattern
        self.soft_obs_rows = np.arange(2 * nv, 2 * nv + N)
        self.H_soft = np.zeros((7 * N, 7 * N))
        self.H_soft[:nv, :nv] = self.H
        self.H_soft[nv:, nv:] = 2.0 * mpc.soft_weight_quadratic * np.eye(4 * N)
        self._q_soft_tail = np.full(4 * N, mpc.soft_weight_linear)
        settings = dict(getattr(mpc, mpc.solver))
        self.hard: QPBackend = make_backend(mpc.solver, self.H, self.A_hard, pat_hard,
                                            self.obs_rows, settings)
        self._soft_args = (mpc.solver, self.H_soft, self.A_soft, pat_soft, self.soft_obs_rows,
                           settings)
        self.soft: QPBackend | None = None  # built on first need
        self._obs_block = np.zeros((N, nv))
        self._obs_normal: np.ndarray | None = None

    def reset(self) -> None:
        self.hard.reset()
        if self.soft is not None:
            self.soft.reset()

    def _face_rows(self, normal: np.ndarray | None) -> np.ndarray:
        """O calB of eq. (26) for the face's unit normal (zeros when no face: rows unbounded)."""
        if normal is None:
            return self._obs_block  # values kept as they are; bounds make the rows inactive
        if self._obs_normal is not None and np.array_equal(normal, self._obs_normal):
            return self._obs_block  # same face as the last step: nothing to rebuild
        self._obs_normal = normal.copy()
        N = self.N
        rows = np.zeros((N, 3 * N))
        Bb = self.calB.reshape(N, 3, N, 3)
        # row i: Theta_f . calB[3i:3i+3, :]
        rows[:] = np.einsum("c,icjd->ijd", normal, Bb).reshape(N, 3 * N)
        self._obs_block = rows
        return rows

    def solve(self, z: np.ndarray, u_prev: np.ndarray, ybar: np.ndarray,
              face: tuple[np.ndarray, float] | None) -> tuple[np.ndarray, np.ndarray, str, str, int, float]:
        """Solve at state z (9,) with u_{k-1} (3,), reference (N, 3), face (normal, offset) or None.

        Returns (dU (3N,), Y (N, 3), status, hard status, iterations, solve time s).
        """
        N = self.N
        Az = self.calA @ z
        q = self._qz @ z - self._qy @ ybar.ravel()
        ub = np.empty(7 * N)
        lb = np.empty(7 * N)
        lb[:3 * N] = self.rmin_N - Az
        ub[:3 * N] = self.rmax_N - Az
        if face is None:
            rows = self._face_rows(None)
            lb[3 * N:4 * N] = -INF
        else:
            rows = self._face_rows(face[0])
            lb[3 * N:4 * N] = face[1] - Az.reshape(N, 3) @ face[0]
        ub[3 * N:4 * N] = INF
        lb[4 * N:] = (self.umin_N.reshape(N, 3) - u_prev).ravel()
        ub[4 * N:] = (self.umax_N.reshape(N, 3) - u_prev).ravel()
        res = self.hard.solve(q, lb, ub, rows)
        iters, t = res.iterations, res.solve_time_s
        if res.x is not None:
            dU, status = res.x, res.status
        else:
            dU, status, it2, t2 = self._solve_soft(q, lb, ub, rows)
            iters, t = iters + it2, t + t2
        Y = (Az + self.calB @ dU).reshape(N, 3)
        return dU, Y, status, res.status, iters, t

    def _solve_soft(self, q, lb, ub, rows):
        """Slack-softened re-solve (position box and face rows soft, thrust box hard)."""
        N, nv = self.N, 3 * self.N
        if self.soft is None:
            self.soft = make_backend(*self._soft_args)
        qs = np.concatenate([q, self._q_soft_tail])
        l = np.empty(14 * N)
        u = np.empty(14 * N)
        l[:nv], u[:nv] = -INF, ub[:nv]
        l[nv:2 * nv], u[nv:2 * nv] = lb[:nv], INF
        l[2 * nv:2 * nv + N], u[2 * nv:2 * nv + N] = lb[nv:nv + N], INF
        l[2 * nv + N:3 * nv + N], u[2 * nv + N:3 * nv + N] = lb[4 * N:], ub[4 * N:]
        l[3 * nv + N:], u[3 * nv + N:] = 0.0, INF
        soft_rows = np.hstack([rows, np.zeros((N, nv)), np.eye(N)])
        res = self.soft.solve(qs, l, u, soft_rows)
        if res.x is not None:
            return res.x[:nv], "soft_fallback", res.iterations, res.solve_time_s
        return np.zeros(nv), "hold_fallback", res.iterations, res.solve_time_s


# ------------------------------------------------------------------ the agent


class MPCAgent:
    """The paper's MPC with Stable-Baselines3's ``predict()`` API.

    Build it with :meth:`from_env` (reads the env's configuration, never its state). Call
    ``predict(obs)`` with one observation (obs_dim,) or a VecEnv batch (n, obs_dim); pass
    ``episode_start`` (as SB3's ``evaluate_policy`` does) or call :meth:`reset` at new episodes.
    After each call, ``last_plans[i]`` holds env i's :class:`Plan` and ``counters[i]`` its step
    counts by status.
    """

    def __init__(self, env_cfg: EnvConfig, mpc_cfg: MPCConfig | None = None):
        self.env_cfg = env_cfg
        self.cfg = mpc_cfg or MPCConfig()
        self.cfg.validate()
        self.normalized = env_cfg.normalize_actions
        self.f_min = np.array(env_cfg.thrust_min_n, dtype=float)
        self.f_max = np.array(env_cfg.thrust_max_n, dtype=float)
        self.mass = env_cfg.vehicle.mass_kg
        self.g = np.array([0.0, 0.0, -env_cfg.vehicle.gravity_m_s2])
        self.T = env_cfg.control_period_s
        self.F = env_cfg.max_obstacle_faces
        self._mpcs: list[CondensedMPC] = []
        self._prev_x: list[np.ndarray | None] = []
        self.last_plans: list[Plan | None] = []
        self.counters: list[dict[str, int]] = []
        self.predict_times_s: list[float] = []

    @classmethod
    def from_env(cls, env: Any, config: str | None = None, **overrides: Any) -> "MPCAgent":
        """An agent for ``env`` (a gym env, wrapper or VecEnv): vehicle, boxes, T and action space
        from the env's config; MPC parameters from the ``mpc`` section of ``config`` (default: the
        file the env was built from, if any), then ``overrides``."""
        env_cfg = env_config_of(env)
        path = config if config is not None else config_path_of(env)
        section = load_yaml(path).get("mpc", {}) if path is not None else {}
        return cls(env_cfg, MPCConfig.from_dict({**section, **overrides}))

    def _ensure(self, n: int) -> None:
        if len(self._mpcs) == n:
            return
        e = self.env_cfg
        self._mpcs = [CondensedMPC(self.cfg, self.T, self.mass, e.vehicle.gravity_m_s2,
                                   np.array(e.position_min_m), np.array(e.position_max_m),
                                   self.f_min, self.f_max) for _ in range(n)]
        self._prev_x = [None] * n
        self.last_plans = [None] * n
        self.counters = [_new_counter() for _ in range(n)]

    def reset(self, index: int | None = None) -> None:
        """Forget the memory (x_{k-1}, warm start) of env ``index`` or of all envs."""
        for i in range(len(self._mpcs)) if index is None else [index]:
            self._prev_x[i] = None
            self._mpcs[i].reset()

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style: (action(s) in the env's action space, None). Deterministic always."""
        t0 = time.perf_counter()
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = np.atleast_2d(obs)
        dim = layout.obs_dim(self.F)
        if obs.shape[1] != dim:
            raise ValueError(f"observation must have {dim} entries (max_obstacle_faces={self.F}), "
                             f"got shape {np.shape(observation)}")
        if not np.all(np.isfinite(obs)):
            raise ValueError("observation holds NaN or inf")
        n = obs.shape[0]
        self._ensure(n)
        if episode_start is not None:
            for i, s in enumerate(np.atleast_1d(episode_start)):
                if s:
                    self.reset(i)
        actions = np.empty((n, 3))
        for i in range(n):
            actions[i] = self._act(i, obs[i])
        self.predict_times_s.append(time.perf_counter() - t0)
        return (actions[0] if single else actions), None

    def _act(self, i: int, o: np.ndarray) -> np.ndarray:
        x = o[0:6]
        y = o[layout.OBS_POSITION]
        prev = self._prev_x[i]
        dx = np.zeros(6) if prev is None else x - prev  # at rest before the first step
        self._prev_x[i] = x.copy()
        z = np.concatenate([dx, y])
        f_prev = o[layout.OBS_PREV_THRUST]
        u_prev = f_prev / self.mass + self.g  # eq. (7)
        w = o[layout.OBS_WAYPOINT]
        hold = bool(o[layout.OBS_LAST_REACHED])
        mpc = self._mpcs[i]
        ybar = reference(y, w, float(o[layout.OBS_REFERENCE_SPEED]), self.T, mpc.N, hold)
        face, reason = -1, "off"
        face_arg = None
        if self.cfg.obstacle_avoidance and o[layout.OBS_HAS_OBSTACLE] > 0:
            fa = o[layout.OBS_FACES:].reshape(self.F, 4)
            real = np.abs(fa[:, :3]).sum(axis=1) > 0.5  # unit normals vs [0, 0, 0] padding
            normals, offsets = fa[real, :3], fa[real, 3]
            dist = float(np.linalg.norm(o[layout.OBS_TO_OBSTACLE]))
            face, reason = select_face(y, w, normals, offsets, dist, self.cfg.perception_radius_m,
                                       self.cfg.face_rule, self.cfg.no_face_rule)
            if face >= 0:
                face_arg = (normals[face], float(offsets[face]))
        dU, Y, status, qp_status, iters, t = mpc.solve(z, u_prev, ybar, face_arg)
        u = u_prev + dU[:3]
        f = self.mass * (u - self.g)  # eq. (7) inverted
        f = np.clip(f, self.f_min, self.f_max)  # solver tolerance only
        c = self.counters[i]
        c["steps"] += 1
        c[status] += 1
        c["face_" + reason] += 1
        self.last_plans[i] = Plan(Y, ybar, face, reason, status, qp_status, iters, t, f.copy())
        return to_normalized(f, self.f_min, self.f_max) if self.normalized else f


def _new_counter() -> dict[str, int]:
    keys = ["steps", "optimal", "inaccurate", "soft_fallback", "hold_fallback", "face_off",
            "face_beyond_beta", "face_qualified", "face_no_face", "face_inside"]
    return {k: 0 for k in keys}
