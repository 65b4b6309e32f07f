"""The paper's incremental condensed MPC (Section 3) as a deterministic agent with SB3's predict().

| paper | what | here |
|---|---|---|
| (6)-(10) | design model: u = f_bar / m + g_G, x = [r; r'], A = [[I, T I], [0, I]], B = [[T^2/2 I], [T I]], C = [I, 0] | ``prediction_matrices`` |
| (11)-(13) | velocity form z_k = [Delta x_k; y_k], A~ = [[A, 0], [C A, I]], B~ = [[B], [C B]], C~ = [0, I] | ``prediction_matrices`` |
| (18)-(21) | condensed prediction Y_k = calA z_k + calB Delta U_k | ``prediction_matrices``, ``CondensedMPC.solve`` |
| (3), (22) | position box on every predicted output | ``CondensedMPC`` rows 0:3N |
| (4), (16)-(17) | obstacle: inactive while d*_k > beta; within beta a face i with r and w in its exterior half-space, -Theta_i y <= -theta_i on every predicted output | ``select_face``, rows 3N:4N |
| (5), (15), (27)-(28) | thrust box on every predicted input through U_k = [u_{k-1}]_N + T_N Delta U_k | rows 4N:7N |
| (30), (36) | QP: J = abs(Y_k - Ybar_k)^2 + rho abs(Delta U_k)^2, u*_k = u_{k-1} + Delta u*_k | ``CondensedMPC``, ``MPCAgent._act`` |
| (33)-(34) | reference: a straight line from y_k towards the current waypoint at v_ref T per step, never past it; the last waypoint itself in the hold phase | ``reference`` |
| (35) | waypoint switching | the environment (``wpmpc_gym.mission``) |

``avoidance="paper"`` is Section 3.3 as written (face choice among several, "for some i":
``face_rule``; none qualifying: ``no_face_rule``). ``avoidance="predictive"`` is this project's
addition (per-step planes, speed-dependent activation, safety margin, detour): ``agents.avoidance``.

What the agent reads: the observation (``wpmpc_gym.observation``, paper layout) and its config,
never the env's state. Memory per env: the previous state x_{k-1} (for Delta x_k), the previous
plan and detour point (predictive mode) and the QP warm start; ``reset``/``episode_start`` clear
them all, so a reset agent acts exactly as a freshly built one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, NamedTuple

import numba
import numpy as np

from wpmpc_gym import observation as ob
from wpmpc_gym.actions import hover_thrust, to_normalized
from wpmpc_gym.config import ConfigError, EnvConfig, build_section, check_bool, check_choice, is_real, load_yaml

from . import avoidance as av
from .envinfo import config_path_of, env_config_of
from .qp import INF, QPBackend, QPResult, QPStatus, finite, make_backend, validate_settings

FACE_RULES = ("max_margin", "nearest")
#: Longest horizon accepted: 200 steps (20 s at T = 0.1 s) make a 600 x 600 QP per vehicle.
MAX_HORIZON = 200
#: Terminal rows: the highest terminal approach speed they cover, above max(speed, v_ref) (m/s).
TERMINAL_SPEED_HEADROOM_M_S = 1.0
NO_FACE_RULES = ("vehicle_face", "ignore")
AVOIDANCE_MODES = ("paper", "predictive")


class SolveStatus(StrEnum):
    """How the applied input was obtained."""

    OPTIMAL = "optimal"  # the hard QP, solved to tolerance
    INACCURATE = "inaccurate"  # the hard QP, solver stopped early (OSQP max_iter / inaccurate)
    ALTERNATIVE = "alternative"  # predictive mode: the planned rows infeasible, another face used
    SOFT_FALLBACK = "soft_fallback"  # the hard QP failed; the slack-softened QP was used
    HOLD_FALLBACK = "hold_fallback"  # both failed: Delta u = 0 (keep the previous input)


class FaceReason(StrEnum):
    """Why the obstacle rows are what they are at a step."""

    OFF = "off"  # avoidance disabled or no obstacle
    BEYOND_BETA = "beyond_beta"  # d*_k > beta (eq. (16)): rows inactive
    QUALIFIED = "qualified"  # a face holds both the vehicle and the waypoint (paper mode)
    NO_FACE = "no_face"  # none does: no_face_rule applies (paper mode)
    INSIDE = "inside"  # the vehicle is inside the obstacle (paper mode: rows inactive)
    PLANES = "planes"  # per-step separating planes active (predictive mode)


@dataclass(frozen=True)
class MPCConfig:
    """The controller's parameters (Table 1 and Section 3), the ``mpc`` section of a config."""

    horizon: int = 20  # N
    control_weight: float = 20.0  # rho of eq. (36)
    perception_radius_m: float = 1.0  # beta of eq. (16)
    obstacle_avoidance: bool = True  # False: the paper's "without deviation" column
    avoidance: str = "paper"  # "paper" (Section 3.3) or "predictive" (agents.avoidance)
    face_rule: str = "max_margin"  # paper mode: which qualifying face (select_face)
    no_face_rule: str = "vehicle_face"  # paper mode: when no face qualifies (select_face)
    # predictive mode (agents.avoidance); each component can be switched off for ablations
    per_step_planes: bool = True  # one plane per predicted step from the previous plan
    speed_activation: bool = True  # beta(v) = beta_0 + v^2/(2a) + v t_r instead of beta
    activation_base_m: float = 1.0  # beta_0
    reaction_time_s: float = 0.5  # t_r
    safety_margin_m: float = 0.2  # d_safe: planes pushed out by it (0: off)
    detour: bool = True  # reference around the obstacle when the leg to w(j) crosses it
    detour_margin_m: float = 0.5  # inflation of the obstacle for the detour test and points
    face_alternatives: bool = True  # planned rows infeasible: try each exterior face first
    # predictive mode, braking awareness (CondensedMPC, agents.avoidance.governed_reference)
    terminal_braking: bool = True  # the plan must end where it can still stop short of its plane
    terminal_segments: int = 8  # K: chords of the stopping-distance parabola (K + 1 rows)
    braking_fraction: float = 0.8  # share of the thrust box's braking the terminal condition uses
    speed_governor: bool = True  # slow into waypoints whose overshoot ray meets the obstacle
    governor_braking_fraction: float = 0.5  # share of the weakest braking the governor's profile uses
    governor_margin_m: float = 0.5  # inflation of the obstacle for the governor's overshoot ray
    # the inner loop's lag in the design model: None = on in the predictive mode, off in the paper's
    lag_model: bool | None = None
    lag_time_constant_s: float | None = None  # horizontal thrust lag; None: K_d / K_p of the vehicle
    solver: str = "osqp"  # "osqp" or "daqp"
    osqp: dict = field(default_factory=lambda: {
        "eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 20000, "polishing": False,
        "adaptive_rho": True, "verbose": False, "warm_starting": True})
    daqp: dict = field(default_factory=lambda: {"primal_tol": 1e-9})
    soft_weight_linear: float = 1e3  # slack penalty (per m) of the softened fallback QP
    soft_weight_quadratic: float = 1e3  # slack penalty (per m^2) of the softened fallback QP

    def validate(self) -> None:
        h = self.horizon
        if isinstance(h, (bool, np.bool_)) or not isinstance(h, (int, np.integer)) or not 1 <= h <= MAX_HORIZON:
            raise ConfigError(f"mpc.horizon must be an int in [1, {MAX_HORIZON}], got {h!r} (the "
                              "condensed QP holds (3N)^2 numbers per vehicle)")
        K = self.terminal_segments
        if isinstance(K, (bool, np.bool_)) or not isinstance(K, (int, np.integer)) or not 1 <= K <= 64:
            raise ConfigError(f"mpc.terminal_segments must be an int in [1, 64], got {K!r}")
        for k in ("control_weight", "soft_weight_linear", "soft_weight_quadratic"):
            if not _finite(getattr(self, k)) or getattr(self, k) <= 0:
                raise ConfigError(f"mpc.{k} must be a finite number > 0, got {getattr(self, k)!r}")
        for k in ("perception_radius_m", "activation_base_m", "reaction_time_s",
                  "safety_margin_m", "detour_margin_m", "governor_margin_m"):
            if not _finite(getattr(self, k)) or getattr(self, k) < 0:
                raise ConfigError(f"mpc.{k} must be a finite number >= 0, got {getattr(self, k)!r}")
        for k in ("obstacle_avoidance", "per_step_planes", "speed_activation", "detour",
                  "face_alternatives", "terminal_braking", "speed_governor"):
            check_bool(getattr(self, k), f"mpc.{k}")
        for k in ("braking_fraction", "governor_braking_fraction"):
            v = getattr(self, k)
            if not _finite(v) or not 0 < v <= 1:
                raise ConfigError(f"mpc.{k} must be a number in (0, 1], got {v!r}")
        if self.lag_model is not None:
            check_bool(self.lag_model, "mpc.lag_model")
        tau = self.lag_time_constant_s
        if tau is not None and (not _finite(tau) or not 0 < tau <= 10):
            raise ConfigError(f"mpc.lag_time_constant_s must be a number in (0, 10] s or null, got {tau!r}")
        check_choice(self.avoidance, "mpc.avoidance", AVOIDANCE_MODES)
        check_choice(self.face_rule, "mpc.face_rule", FACE_RULES)
        check_choice(self.no_face_rule, "mpc.no_face_rule", NO_FACE_RULES)
        check_choice(self.solver, "mpc.solver", ("osqp", "daqp"))
        for name in ("osqp", "daqp"):
            validate_settings(name, getattr(self, name))
        if self.detour and self.detour_margin_m <= 0 and self.avoidance == "predictive":
            raise ConfigError("mpc.detour_margin_m must be > 0 when mpc.detour is on")

    @classmethod
    def from_dict(cls, d: Any) -> MPCConfig:
        if not isinstance(d, dict):
            raise ConfigError(f"the mpc section must be a mapping, got {d!r}")
        base = cls()
        d = dict(d)
        for k in ("osqp", "daqp"):
            if k in d:
                if not isinstance(d[k], dict):
                    raise ConfigError(f"mpc.{k} must be a mapping of solver settings, got {d[k]!r}")
                d[k] = {**getattr(base, k), **d[k]}
        cfg = build_section(cls, d, "mpc")  # unknown keys refused as in every other section
        cfg.validate()
        return cfg


def _finite(v: Any) -> bool:
    return is_real(v) and math.isfinite(v)


# ------------------------------------------------------------------ model and prediction


def lag_decay(T: float, tau: np.ndarray) -> np.ndarray:
    """exp(-T / tau) per axis: what is left of a first-order lag's gap after T (0 for tau = 0)."""
    tau = np.asarray(tau, dtype=float)
    return np.where(tau > 0, np.exp(-T / np.where(tau > 0, tau, 1.0)), 0.0)


def design_model(T: float, lag_s: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The discrete design model (A, B, C), input u = f_bar / m + g_G (eq. (7)).

    ``lag_s`` None: eqs. (6)-(10), x = [r; r'] (6), the input acting at once (Assumption 2).
    ``lag_s`` (3,) time constants tau per axis: x = [r; r'; a] (9), the realized acceleration a
    following the commanded u through a first-order lag tau a' = u - a, discretized exactly
    with u held over T (e = exp(-T / tau)):

        a+ = e a + (1 - e) u,   v+ = v + tau (1 - e) a + (T - tau (1 - e)) u,
        r+ = r + T v + tau (T - tau (1 - e)) a + (T^2 / 2 - tau (T - tau (1 - e))) u.
    """
    I3, Z3 = np.eye(3), np.zeros((3, 3))
    if lag_s is None:
        A = np.block([[I3, T * I3], [Z3, I3]])
        B = np.vstack([0.5 * T * T * I3, T * I3])
        return A, B, np.hstack([I3, Z3])
    tau = np.asarray(lag_s, dtype=float)
    e = lag_decay(T, tau)
    g1 = tau * (1 - e)  # integral of the lag's step response deficit over T
    g2 = tau * (T - g1)
    A = np.block([[I3, T * I3, np.diag(g2)], [Z3, I3, np.diag(g1)], [Z3, Z3, np.diag(e)]])
    B = np.vstack([np.diag(0.5 * T * T - g2), np.diag(T - g1), np.diag(1 - e)])
    return A, B, np.hstack([I3, Z3, Z3])


def prediction_matrices(T: float, N: int, lag_s: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Eqs. (8)-(13), (20)-(21), (27)-(28): the condensed incremental model of ``design_model``.

    Returns A~, B~, C~, calA (3N, nz), calB (3N, 3N), T_N (3N, 3N) with nz = 9 (12 with the lag),
    and the terminal velocity map: v_{k+N} = v_k + Vz z_k + VB Delta U_k, Vz (3, nz), VB (3, 3N)
    (the sum of the predicted velocity increments).
    """
    A, B, C = design_model(T, lag_s)
    nx = A.shape[0]
    I3 = np.eye(3)
    At = np.block([[A, np.zeros((nx, 3))], [C @ A, I3]])
    Bt = np.vstack([B, C @ B])
    Ct = np.hstack([np.zeros((3, nx)), I3])
    nz = nx + 3
    calA = np.zeros((3 * N, nz))
    calB = np.zeros((3 * N, 3 * N))
    Ap = np.eye(nz)
    powers = []  # C~ A~^k B~, k = 0..N-1
    for k in range(N):
        powers.append(Ct @ Ap @ Bt)
        Ap = At @ Ap
        calA[3 * k:3 * k + 3] = Ct @ Ap
    for i in range(N):
        for j in range(i + 1):
            calB[3 * i:3 * i + 3, 3 * j:3 * j + 3] = powers[i - j]
    TN = np.kron(np.tril(np.ones((N, N))), I3)
    # velocity increments: Delta v_{k+j} = S (A^j Delta x_k + sum_{i<j} A^{j-1-i} B Delta u_{k+i})
    S = np.zeros((3, nx))
    S[:, 3:6] = I3
    Vz = np.zeros((3, nz))
    VB = np.zeros((3, 3 * N))
    Aj = np.eye(nx)
    SAB = []  # S A^m B, m = 0..N-1
    for _ in range(N):
        SAB.append(S @ Aj @ B)
        Aj = A @ Aj
        Vz[:, :nx] += S @ Aj
    for i in range(N):
        VB[:, 3 * i:3 * i + 3] = sum(SAB[m] for m in range(N - i))
    return {"At": At, "Bt": Bt, "Ct": Ct, "calA": calA, "calB": calB, "TN": TN, "Vz": Vz,
            "VB": VB}


def reference(y: np.ndarray, waypoint: np.ndarray, v_ref: float, T: float, N: int,
              hold: bool) -> np.ndarray:
    """(N, 3) reference outputs ybar_{k+1..k+N|k} from ybar_{k|k} = y_k (eqs. (33)-(34)):
    points v_ref T apart on the line from y_k towards the waypoint, never past it; the waypoint
    itself in the hold phase."""
    out = np.empty((N, 3))
    _reference(np.asarray(y, dtype=float), np.asarray(waypoint, dtype=float), float(v_ref),
               float(T), bool(hold), out)
    return out


@numba.njit(cache=True)
def _reference(y, w, v_ref, T, hold, out):
    d0, d1, d2 = w[0] - y[0], w[1] - y[1], w[2] - y[2]
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    for i in range(out.shape[0]):
        step = (v_ref * T) * (i + 1.0)
        if hold or dist == 0.0 or step > dist:
            out[i, 0], out[i, 1], out[i, 2] = w[0], w[1], w[2]
        else:
            out[i, 0] = y[0] + step * (d0 / dist)
            out[i, 1] = y[1] + step * (d1 / dist)
            out[i, 2] = y[2] + step * (d2 / dist)


def select_face(r: np.ndarray, w: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                distance: float, beta: float, face_rule: str = "max_margin",
                no_face_rule: str = "vehicle_face") -> tuple[int, FaceReason]:
    """Section 3.3: the face whose exterior half-space constrains the predicted outputs.

    Args: vehicle position r (3,), current waypoint w (3,), unit-normal faces (n_s, 3), (n_s,),
    distance d*_k from r to the obstacle (m), perception radius beta (m).
    Returns (face index or -1, reason).

    * ``d*_k > beta``: no face.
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
    face, code = _select_face(np.asarray(r, dtype=float), np.asarray(w, dtype=float),
                              np.ascontiguousarray(normals, dtype=float),
                              np.ascontiguousarray(offsets, dtype=float), float(distance),
                              float(beta), face_rule == "max_margin", no_face_rule == "vehicle_face")
    return face, _FACE_CODES[code]


_FACE_CODES = (FaceReason.BEYOND_BETA, FaceReason.QUALIFIED, FaceReason.INSIDE, FaceReason.NO_FACE)


@numba.njit(cache=True)
def _select_face(r, w, normals, offsets, distance, beta, max_margin, vehicle_face):
    """select_face, compiled: (face or -1, index into _FACE_CODES); ties go to the first face."""
    if distance > beta:
        return -1, 0
    best, best_score = -1, -np.inf
    any_r, best_r, best_r_val = False, -1, -np.inf
    for i in range(normals.shape[0]):
        sr = normals[i, 0] * r[0] + normals[i, 1] * r[1] + normals[i, 2] * r[2] - offsets[i]
        sw = normals[i, 0] * w[0] + normals[i, 1] * w[1] + normals[i, 2] * w[2] - offsets[i]
        if sr >= 0:
            any_r = True
        if sr > best_r_val:
            best_r, best_r_val = i, sr
        if sr >= 0 and sw >= 0:
            score = min(sr, sw) if max_margin else sr
            if score > best_score:
                best, best_score = i, score
    if best >= 0:
        return best, 1
    if not any_r:
        return -1, 2
    if vehicle_face:
        return best_r, 3
    return -1, 3


class Guidance(NamedTuple):
    """What one step hands the QP besides the state: the reference ybar (N, 3), the face of the
    plan (-1: none) and why, the obstacle planes ((N, 3) normals, (N,) offsets) or None, the
    predictive mode's detour point, terminal rows and per-face alternative plans (or None)."""

    ybar: np.ndarray
    face: int
    reason: FaceReason
    planes: tuple[np.ndarray, np.ndarray] | None
    detour: np.ndarray | None = None
    terminal: Any = None
    alternatives: Any = None


@dataclass
class Plan:
    """What the MPC decided at one instant (one env): for evaluation and plots."""

    Y: np.ndarray  # (N, 3) predicted outputs y_{k+1..k+N|k}, m
    Ybar: np.ndarray  # (N, 3) reference, m
    face: int  # active obstacle face (paper mode) or the vehicle's nearest face, -1 for none
    face_reason: FaceReason
    status: SolveStatus
    qp_status: QPStatus  # the hard QP's solver status
    iterations: int
    solve_time_s: float  # QP solve time(s) of this step, s
    thrust_n: np.ndarray  # (3,) commanded thrust vector f_bar, N, frame G
    detour: np.ndarray | None = None  # (3,) intermediate target (predictive mode), m


@dataclass
class Solution:
    """One MPC solve: the input increments, the predicted outputs and how they were obtained."""

    dU: np.ndarray  # (3N,) Delta U_k
    Y: np.ndarray  # (N, 3) predicted outputs, m
    status: SolveStatus
    qp_status: QPStatus  # the hard QP's status
    iterations: int
    solve_time_s: float


#: (name, P, A, pattern, dynamic_rows, settings) -> QPBackend; the default is qp.make_backend.
BackendFactory = Callable[[str, np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict], QPBackend]


# ------------------------------------------------------------------ the QP


_NO_PLANES = np.zeros((1, 3))
_NO_OFFSETS = np.zeros(1)


@numba.njit(cache=True)
def _qp_vectors(Cz, qy, z, ybar, box, u_prev, normals, offsets, has_planes, out):
    """The QP's vectors at one step, in one pass (the per-step update of eqs. (18)-(30)).

    ``Cz`` = [calA | qz] (3N, 2 nz) with qz = 2 calB^T calA, ``qy`` = 2 calB^T (3N, 3N), ``box``
    = [rmin; rmax; umin; umax] tiled over the horizon (4, 3N). Writes ``out`` = [q; Az; lb; ub]:
    q = qz z - qy Ybar (3N), Az = calA z (3N), and the bounds of the rows [position box (3N);
    obstacle (N): n_i . (calB dU)_i >= c_i - n_i . (Az)_i; input box (3N); any further rows
    (left to the caller)]. ``normals`` (N, 3) or (1, 3) for one face on every step, ``offsets``
    (N,) or (1,); ``has_planes`` False: obstacle rows inactive.
    """
    m = Cz.shape[0]
    nz = Cz.shape[1] // 2
    N = m // 3
    n_rows = (out.shape[0] - 2 * m) // 2
    lb0 = 2 * m
    ub0 = 2 * m + n_rows
    for r in range(m):
        a = 0.0
        b = 0.0
        for c in range(nz):
            a += Cz[r, c] * z[c]
            b += Cz[r, nz + c] * z[c]
        for c in range(m):
            b -= qy[r, c] * ybar[c]
        out[r] = b
        out[m + r] = a
        out[lb0 + r] = box[0, r] - a
        out[ub0 + r] = box[1, r] - a
    one = normals.shape[0] == 1
    for i in range(N):
        if has_planes:
            j = 0 if one else i
            out[lb0 + m + i] = offsets[j] - (normals[j, 0] * out[m + 3 * i]
                                             + normals[j, 1] * out[m + 3 * i + 1]
                                             + normals[j, 2] * out[m + 3 * i + 2])
        else:
            out[lb0 + m + i] = -INF
        out[ub0 + m + i] = INF
    for r in range(m):
        out[lb0 + m + N + r] = box[2, r] - u_prev[r % 3]
        out[ub0 + m + N + r] = box[3, r] - u_prev[r % 3]


class CondensedMPC:
    """The QP of eqs. (30), (36) for one vehicle, built once and updated in place each step.

    Obstacle rows: one per predicted output, row i = n_i^T calB[3i:3i+3, :] with its own unit
    normal n_i and bound n_i . y_{k+i} >= c_i (the paper's single face is n_i = Theta_f for all i).
    Their sparsity (block lower triangular) is fixed; only values change.
    """

    def __init__(self, mpc: MPCConfig, T: float, mass_kg: float, gravity_m_s2: float,
                 position_min: np.ndarray, position_max: np.ndarray,
                 thrust_min: np.ndarray, thrust_max: np.ndarray,
                 backend_factory: BackendFactory | None = None,
                 lag_s: np.ndarray | None = None, terminal: bool = False):
        self.cfg = mpc
        N = self.N = mpc.horizon
        self.T, self.m = T, mass_kg
        self.g = np.array([0.0, 0.0, -gravity_m_s2])  # g_G
        M = prediction_matrices(T, N, lag_s)
        self.calA, self.calB, self.TN = M["calA"], M["calB"], M["TN"]
        self.Vz, self.VB = M["Vz"], M["VB"]
        self.nz = self.calA.shape[1]
        self.terminal = terminal
        n_term = mpc.terminal_segments + 1 if terminal else 0
        self._Bb = self.calB.reshape(N, 3, N, 3)
        self.H = 2.0 * (self.calB.T @ self.calB + mpc.control_weight * np.eye(3 * N))
        self._qz = 2.0 * self.calB.T @ self.calA  # q = _qz z - _qy Ybar
        self._qy = 2.0 * self.calB.T
        self._Cz = np.ascontiguousarray(np.hstack([self.calA, self._qz]))  # [calA | qz], packed
        self.rmin_N = np.tile(position_min, N)
        self.rmax_N = np.tile(position_max, N)
        self.umin_N = np.tile(np.asarray(thrust_min) / mass_kg + self.g, N)  # eq. (15)
        self.umax_N = np.tile(np.asarray(thrust_max) / mass_kg + self.g, N)
        self._box = np.ascontiguousarray(np.vstack([self.rmin_N, self.rmax_N, self.umin_N, self.umax_N]))
        nv = 3 * N
        # Hard QP rows: [position box (3N); obstacle (N); input box (3N); terminal (K + 1, if on)].
        blocks_pattern = np.kron(np.tril(np.ones((N, N))), np.ones((1, 3))) > 0  # (N, 3N)
        self.A_hard = np.vstack([self.calB, np.zeros((N, nv)), self.TN, np.zeros((n_term, nv))])
        pat_hard = np.vstack([self.calB != 0, blocks_pattern, self.TN != 0,
                              np.ones((n_term, nv), dtype=bool)])
        # rows whose values change: the obstacle rows, then the terminal rows
        self.obs_rows = np.r_[np.arange(3 * N, 4 * N), np.arange(7 * N, 7 * N + n_term)]
        # Soft QP: variables [dU (3N); s_box (3N); s_obs (N); s_term (1, if terminal rows)], rows
        # [calB dU - s_box <= rmax - calA z; calB dU + s_box >= rmin - calA z;
        #  O calB dU + s_obs >= theta - O calA z; T_N dU in input box; s >= 0;
        #  terminal rows + s_term >= their bounds]. The terminal rows stay in, softened: the
        # fallback must still brake for the obstacle, not drop the condition.
        I, Z = np.eye, np.zeros
        ns = 4 * N + (1 if terminal else 0)  # slack variables
        self.A_soft = np.block([
            [self.calB, -I(nv), Z((nv, ns - nv))],
            [self.calB, I(nv), Z((nv, ns - nv))],
            [Z((N, 2 * nv)), I(N), Z((N, ns - 4 * N))],
            [self.TN, Z((nv, ns))],
            [Z((ns, nv)), I(ns)],
            [Z((n_term, nv)), Z((n_term, ns - 1)), np.ones((n_term, 1))],
        ])
        pat_soft = self.A_soft != 0
        pat_soft[2 * nv:2 * nv + N, :nv] = blocks_pattern
        term0 = 3 * nv + N + ns  # first terminal row of the soft QP
        pat_soft[term0:, :nv] = True
        self.soft_obs_rows = np.r_[np.arange(2 * nv, 2 * nv + N), np.arange(term0, term0 + n_term)]
        self.H_soft = np.zeros((nv + ns, nv + ns))
        self.H_soft[:nv, :nv] = self.H
        self.H_soft[nv:, nv:] = 2.0 * mpc.soft_weight_quadratic * np.eye(ns)
        self._q_soft_tail = np.full(ns, mpc.soft_weight_linear)
        settings = dict(getattr(mpc, mpc.solver))
        self._factory: BackendFactory = backend_factory or make_backend
        self._hard_args = (mpc.solver, self.H, self.A_hard, pat_hard, self.obs_rows, settings)
        self._soft_args = (mpc.solver, self.H_soft, self.A_soft, pat_soft, self.soft_obs_rows,
                           settings)
        self.hard: QPBackend = self._factory(*self._hard_args)
        self.soft: QPBackend | None = None  # built on first need
        self.solver_errors = 0  # solver exceptions turned into failed solves
        self._clear_rows()

    def _clear_rows(self) -> None:
        self._obs_block = np.zeros((self.N, 3 * self.N))
        self._obs_normals: np.ndarray | None = None
        self._term_rows = np.zeros((self.cfg.terminal_segments + 1 if self.terminal else 0, 3 * self.N))
        self._dyn_src: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._term_off = np.full(self.cfg.terminal_segments + 1, -INF)  # inactive terminal rows

    def terminal_rows(self, z: np.ndarray, v_now: np.ndarray,
                      terminal: tuple[np.ndarray, float, float, float] | None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """The K + 1 terminal rows and their lower bounds for (n, c, a, s_top), or inactive.

        With y_N, v_N the predicted terminal position and velocity: K chords of the stopping
        distance s^2 / (2 a), s = -n . v_N, over the knots j s_top / K, and s <= s_top
        (derivation: ``MPCAgent._predictive``). Rows (K + 1, 3N), bounds (K + 1,).
        """
        K = self.cfg.terminal_segments
        if terminal is None:
            return self._term_rows, self._term_off
        n, c, a, s_top = terminal
        N = self.N
        vB = n @ self.VB
        yB = n @ self.calB[3 * N - 3:]
        y_free = float(n @ (self.calA[3 * N - 3:] @ z))  # n . y_N without input changes
        v_free = float(n @ (v_now + self.Vz @ z))
        knots = np.linspace(0.0, s_top, K + 1)
        alpha = (knots[:-1] + knots[1:]) / (2.0 * a)
        beta = knots[:-1] * knots[1:] / (2.0 * a)
        self._term_rows = np.vstack([yB[None, :] + alpha[:, None] * vB[None, :], vB[None, :]])
        lb = np.concatenate((c - beta - y_free - alpha * v_free, (-s_top - v_free,)))
        return self._term_rows, lb

    def reset(self) -> None:
        """A fresh solver state, as after construction (OSQP's adapted rho included)."""
        self.hard = self._factory(*self._hard_args)
        self.soft = None
        self.solver_errors = 0
        self._clear_rows()

    def _face_rows(self, normals: np.ndarray | None) -> np.ndarray:
        """The obstacle rows n_i^T calB_i for (N, 3) unit normals (None: rows left inactive)."""
        if normals is None:
            return self._obs_block  # values kept as they are; bounds make the rows inactive
        if self._obs_normals is not None and np.array_equal(normals, self._obs_normals):
            return self._obs_block  # same planes as the last step: nothing to rebuild
        self._obs_normals = normals.copy()
        N = self.N
        if normals.strides[0] == 0:
            # one face on every step (the paper): row i = Theta_f . calB[3i:3i+3, :]
            rows = np.einsum("c,icjd->ijd", normals[0], self._Bb).reshape(N, 3 * N)
        else:
            rows = np.einsum("ic,icjd->ijd", normals, self._Bb).reshape(N, 3 * N)
        self._obs_block = rows
        return rows

    def solve(self, z: np.ndarray, u_prev: np.ndarray, ybar: np.ndarray,
              planes: tuple[np.ndarray, np.ndarray] | None,
              alternatives: list[tuple[np.ndarray, np.ndarray]]
              | Callable[[], list[tuple[np.ndarray, np.ndarray]]] | None = None,
              terminal: tuple[np.ndarray, float, float, float] | None = None,
              v_now: np.ndarray | None = None) -> Solution:
        """Solve at state z (nz,) with u_{k-1} (3,), reference (N, 3) and obstacle planes
        ((N, 3) unit normals, (N,) offsets: n_i . y_{k+i} >= c_i) or None.

        ``alternatives`` (a list, or a function building it, called only when needed): other
        plane sets tried, only when the hard QP with ``planes`` is
        infeasible; the feasible one with the lowest cost is used (status ``alternative``)
        before the softened fallback. ``terminal``: (n, c, a, s_top) of the terminal rows
        (:meth:`terminal_rows`, only when built with ``terminal=True``), ``v_now`` the current
        velocity (m/s) they need."""
        N = self.N
        n_rows = self.A_hard.shape[0]
        buf = np.empty(6 * N + 2 * n_rows)  # [q (3N); Az (3N); lb; ub], filled in one call
        if planes is None:
            rows = self._face_rows(None)
            _qp_vectors(self._Cz, self._qy, z, ybar.reshape(-1), self._box, u_prev,
                        _NO_PLANES, _NO_OFFSETS, False, buf)
        else:
            normals, offsets = planes
            rows = self._face_rows(normals)
            _qp_vectors(self._Cz, self._qy, z, ybar.reshape(-1), self._box, u_prev,
                        np.ascontiguousarray(normals), np.ascontiguousarray(offsets, dtype=float),
                        True, buf)
        q, Az = buf[:3 * N], buf[3 * N:6 * N]
        lb, ub = buf[6 * N:6 * N + n_rows], buf[6 * N + n_rows:]
        if self.terminal:
            _, lb[7 * N:] = self.terminal_rows(z, np.zeros(3) if v_now is None else v_now, terminal)
            ub[7 * N:] = INF
            rows = self._dynamic(rows)
        res = self._guarded(self.hard, q, lb, ub, rows)
        iters, t = res.iterations, res.solve_time_s
        alts = (alternatives() if callable(alternatives) else alternatives) if res.x is None else None
        if alts:
            best = None
            for alt in alts:
                lb_a = lb.copy()
                lb_a[3 * N:4 * N] = alt[1] - np.einsum("ic,ic->i", Az.reshape(N, 3), alt[0])
                r_a = self._guarded(self.hard, q, lb_a, ub, self._dynamic(self._face_rows(alt[0])))
                iters, t = iters + r_a.iterations, t + r_a.solve_time_s
                if r_a.x is not None:
                    cost = 0.5 * r_a.x @ self.H @ r_a.x + q @ r_a.x
                    if best is None or cost < best[0]:
                        best = (cost, r_a.x, lb_a, alt)
            if best is not None:
                if best[3] is not alts[-1]:  # leave the solver warm on the chosen rows
                    self._guarded(self.hard, q, best[2], ub, self._dynamic(self._face_rows(best[3][0])))
                Y = (Az + self.calB @ best[1]).reshape(N, 3)
                return Solution(best[1], Y, SolveStatus.ALTERNATIVE, res.status, iters, t)
            rows = self._dynamic(self._face_rows(planes[0])) if planes is not None else rows
        if res.x is not None:
            dU = res.x
            status = SolveStatus.OPTIMAL if res.status == QPStatus.OPTIMAL else SolveStatus.INACCURATE
        else:
            dU, status, it2, t2 = self._solve_soft(q, lb, ub, rows)
            iters, t = iters + it2, t + t2
        Y = (Az + self.calB @ dU).reshape(N, 3)
        return Solution(dU, Y, status, res.status, iters, t)

    def _dynamic(self, obs_rows: np.ndarray) -> np.ndarray:
        """The values of all dynamic rows: the obstacle rows, then the terminal rows if on (the
        same stacked array while neither part changed, so the backend sees it unchanged)."""
        if not self.terminal:
            return obs_rows
        src = self._dyn_src
        if src is not None and src[0] is obs_rows and src[1] is self._term_rows:
            return src[2]
        stacked = np.vstack([obs_rows, self._term_rows])
        self._dyn_src = (obs_rows, self._term_rows, stacked)
        return stacked

    def _guarded(self, backend: QPBackend, q: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 rows: np.ndarray) -> QPResult:
        """A backend solve that never raises: a solver exception is a failed solve (counted in
        ``solver_errors``), so the documented fallbacks apply instead of a crash."""
        try:
            res = backend.solve(q, lo, hi, rows)
        except Exception:  # any solver failure takes the fallback path, by design
            self.solver_errors += 1
            backend.reset()
            return QPResult(None, QPStatus.FAILED, 0, 0.0)
        if res.x is not None and not finite(res.x):
            return QPResult(None, QPStatus.FAILED, res.iterations, res.solve_time_s)
        return res

    def _solve_soft(self, q, lb, ub, rows) -> tuple[np.ndarray, SolveStatus, int, float]:
        """Slack-softened re-solve: position box, obstacle and terminal rows soft, thrust box
        hard. ``lb``, ``ub``: the hard QP's bounds; ``rows``: its dynamic rows' values."""
        N, nv = self.N, 3 * self.N
        if self.soft is None:
            self.soft = self._factory(*self._soft_args)
        m, n = self.A_soft.shape
        ns = n - nv
        n_term = len(lb) - 7 * N
        qs = np.concatenate([q, self._q_soft_tail])
        lo = np.empty(m)
        hi = np.empty(m)
        lo[:nv], hi[:nv] = -INF, ub[:nv]
        lo[nv:2 * nv], hi[nv:2 * nv] = lb[:nv], INF
        lo[2 * nv:2 * nv + N], hi[2 * nv:2 * nv + N] = lb[nv:nv + N], INF
        lo[2 * nv + N:3 * nv + N], hi[2 * nv + N:3 * nv + N] = lb[4 * N:7 * N], ub[4 * N:7 * N]
        lo[3 * nv + N:3 * nv + N + ns], hi[3 * nv + N:3 * nv + N + ns] = 0.0, INF
        lo[3 * nv + N + ns:], hi[3 * nv + N + ns:] = lb[7 * N:], INF
        soft_rows = np.vstack([
            np.hstack([rows[:N], np.zeros((N, nv)), np.eye(N), np.zeros((N, ns - 4 * N))]),
            np.hstack([rows[N:], np.zeros((n_term, ns - 1)), np.ones((n_term, 1))]),
        ])
        res = self._guarded(self.soft, qs, lo, hi, soft_rows)
        if res.x is not None:
            return res.x[:nv], SolveStatus.SOFT_FALLBACK, res.iterations, res.solve_time_s
        return np.zeros(nv), SolveStatus.HOLD_FALLBACK, res.iterations, res.solve_time_s


# ------------------------------------------------------------------ the agent


class MPCAgent:
    """The paper's MPC with Stable-Baselines3's ``predict()`` API (a ``PolicyPredictor``).

    Build it with :meth:`from_env` (reads the env's configuration, never its state). Call
    ``predict(obs)`` with one observation (obs_dim,) or a VecEnv batch (n, obs_dim); pass
    ``episode_start`` (as SB3's ``evaluate_policy`` does) or call :meth:`reset` at new episodes.
    After each call, ``last_plans[i]`` holds env i's :class:`Plan`, ``counters[i]`` its step
    counts by status and ``last_row_times_s[i]`` its compute time. ``backend_factory`` replaces the QP backend constructor (benchmarks wrap
    the solver with it).
    """

    def __init__(self, env_cfg: EnvConfig, mpc_cfg: MPCConfig | None = None,
                 backend_factory: BackendFactory | None = None):
        if env_cfg.observation != "paper":
            raise ConfigError(f"the MPC reads the paper observation; the env has "
                              f"observation={env_cfg.observation!r}")
        self.env_cfg = env_cfg
        self.cfg = mpc_cfg or MPCConfig()
        self.cfg.validate()
        self.backend_factory = backend_factory
        self.normalized = env_cfg.normalize_actions
        self.f_min = np.array(env_cfg.thrust_min_n, dtype=float)
        self.f_max = np.array(env_cfg.thrust_max_n, dtype=float)
        self.mass = env_cfg.vehicle.mass_kg
        self.g = np.array([0.0, 0.0, -env_cfg.vehicle.gravity_m_s2])
        self.f_hover = hover_thrust(self.mass, env_cfg.vehicle.gravity_m_s2)
        self.T = env_cfg.control_period_s
        self.F = env_cfg.max_obstacle_faces
        self.braking = av.weakest_braking(self.f_min, self.f_max, self.mass,
                                          env_cfg.vehicle.gravity_m_s2)
        self.u_min = self.f_min / self.mass + self.g  # eq. (15): the input box, m/s^2
        self.u_max = self.f_max / self.mass + self.g
        predictive = self.cfg.avoidance == "predictive"
        lag_on = self.cfg.lag_model if self.cfg.lag_model is not None else predictive
        #: (3,) lag time constants of the design model (s), or None (Assumption 2: f = f_bar)
        self.lag_s = lag_time_constants(env_cfg, self.cfg.lag_time_constant_s) if lag_on else None
        if self.lag_s is not None:
            e = lag_decay(self.T, self.lag_s)
            self._lag_gain = np.where(e > 0, (1 - e) / np.where(e > 0, e, 1.0), 0.0)
        self.terminal = predictive and self.cfg.obstacle_avoidance and self.cfg.terminal_braking
        self.qps: list[CondensedMPC] = []
        self._prev_x: list[np.ndarray | None] = []
        self._prev_plan: list[np.ndarray | None] = []
        self._detour: list[np.ndarray | None] = []
        self._face_cache: list[tuple[bytes, np.ndarray, np.ndarray] | None] = []
        self.last_plans: list[Plan | None] = []
        self.counters: list[dict[str, int]] = []
        #: (n,) wall time (s) of each row of the last predict() call: its share of the batch
        self.last_row_times_s: np.ndarray = np.zeros(0)

    @classmethod
    def from_env(cls, env: Any, config: str | None = None,
                 backend_factory: BackendFactory | None = None, **overrides: Any) -> MPCAgent:
        """An agent for ``env`` (a gym env, wrapper or VecEnv): vehicle, boxes, T and action space
        from the env's config; MPC parameters from the ``mpc`` section of ``config`` (default: the
        file the env was built from, if any), then ``overrides``, all validated here."""
        env_cfg = env_config_of(env)
        path = config if config is not None else config_path_of(env)
        section = load_yaml(path).get("mpc", {}) if path is not None else {}
        return cls(env_cfg, MPCConfig.from_dict({**section, **overrides}), backend_factory)

    def setup(self, n: int) -> None:
        """Build the QPs for n envs (done by the first predict() of a batch of n)."""
        if len(self.qps) == n:
            return
        e = self.env_cfg
        self.qps = [CondensedMPC(self.cfg, self.T, self.mass, e.vehicle.gravity_m_s2,
                                 np.array(e.position_min_m), np.array(e.position_max_m),
                                 self.f_min, self.f_max, self.backend_factory, self.lag_s,
                                 self.terminal) for _ in range(n)]
        self._prev_x = [None] * n
        self._prev_plan = [None] * n
        self._detour = [None] * n
        self._face_cache = [None] * n
        self.last_plans = [None] * n
        self.counters = [_new_counter() for _ in range(n)]

    def diagnostics(self, i: int = 0) -> dict[str, int]:
        """Env i's named per-episode counts (``agents.protocol``), from ``counters[i]``: steps
        solved by a fallback (softened or hold), steps the solver stopped early, steps with no
        face selected, steps on an alternative plan."""
        c = self.counters[i]
        return {"qp_fallback_steps": c.get("soft_fallback", 0) + c.get("hold_fallback", 0),
                "qp_inaccurate_steps": c.get("inaccurate", 0), "no_face_steps": c.get("face_no_face", 0),
                "alternative_steps": c.get("alternative", 0)}

    def decision(self, i: int = 0) -> dict | None:
        """Env i's decision at the last ``predict()`` (``agents.protocol``): the face of the
        plan (-1: none), why, and the solve status; None before the first call."""
        p = self.last_plans[i] if i < len(self.last_plans) else None
        return None if p is None else {"face": p.face, "reason": p.face_reason, "status": p.status}

    def reset(self, index: int | None = None) -> None:
        """Forget the memory of env ``index`` or of all envs: x_{k-1}, the previous plan, the
        detour point, the solver state and the step counters (as in a newly built agent)."""
        for i in range(len(self.qps)) if index is None else [index]:
            self._prev_x[i] = None
            self._prev_plan[i] = None
            self._detour[i] = None
            self.qps[i].reset()
            self.counters[i] = _new_counter()

    def predict(self, observation: np.ndarray | dict[str, np.ndarray],
                state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3-style: (action(s) in the env's action space, None). Deterministic always."""
        t0 = time.perf_counter()
        if isinstance(observation, dict):
            raise ValueError("the MPC takes the paper observation array, not a dict")
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = np.atleast_2d(obs)
        dim = ob.obs_dim(self.F)
        if obs.ndim != 2 or obs.shape[1] != dim:
            raise ValueError(f"observation must have {dim} entries (max_obstacle_faces={self.F}), "
                             f"got shape {np.shape(observation)}")
        if not math.isfinite(float(obs.sum())) and not np.all(np.isfinite(obs)):
            raise ValueError("observation holds NaN or inf")  # a finite sum: all finite
        n = obs.shape[0]
        self.setup(n)
        if episode_start is not None:
            starts = np.atleast_1d(np.asarray(episode_start))
            if starts.shape != (n,):
                raise ValueError(f"episode_start must have one entry per observation ({n}), got "
                                 f"shape {starts.shape}")
            for j in np.nonzero(starts)[0].tolist():
                self.reset(j)
        actions = np.empty((n, 3))
        times = np.empty(n)
        for i in range(n):
            actions[i] = self._act(i, obs[i])
            t1 = time.perf_counter()
            times[i] = t1 - t0  # row 0 carries the call's checks
            t0 = t1
        self.last_row_times_s = times
        return (actions[0] if single else actions), None

    def _act(self, i: int, o: np.ndarray) -> np.ndarray:
        y = o[ob.OBS_POSITION]
        prev = self._prev_x[i]
        lag = self.lag_s is not None
        u_prev = np.empty(3)
        z = np.empty(12 if lag else 9)
        # u_{k-1} by eq. (7) and z = [x_k - x_{k-1}; Delta a_k (lag model); y_k] (eq. (6), at rest
        # before the first step), in one compiled pass: _velocity_form_state
        _velocity_form_state(o, _ZERO6 if prev is None else prev, prev is not None, self.mass, self.g,
                             self._lag_gain if lag else _ZERO3, lag, u_prev, z)
        self._prev_x[i] = o[0:6].copy()  # [r; r'] of eq. (6): OBS_POSITION then OBS_VELOCITY
        w = o[ob.OBS_WAYPOINT]
        hold = bool(o[ob.OBS_LAST_REACHED])
        v_ref = float(o[ob.OBS_REFERENCE_SPEED])
        qp = self.qps[i]
        g = self._guidance(i, o, y, w, hold, v_ref, qp.N)
        ybar, face, reason = g.ybar, g.face, g.reason
        sol = qp.solve(z, u_prev, ybar, g.planes, g.alternatives, g.terminal, o[ob.OBS_VELOCITY])
        self._prev_plan[i] = sol.Y
        u = u_prev + sol.dU[:3]
        f = self.mass * (u - self.g)  # eq. (7) inverted
        f = np.minimum(np.maximum(f, self.f_min), self.f_max)  # solver tolerance only
        c = self.counters[i]
        c["steps"] += 1
        c["solver_errors"] = qp.solver_errors
        c[_STATUS_KEY[sol.status]] += 1
        c[_FACE_KEY[reason]] += 1
        self.last_plans[i] = Plan(sol.Y, ybar, face, reason, sol.status, sol.qp_status,
                                  sol.iterations, sol.solve_time_s, f.copy(), g.detour)
        return to_normalized(f, self.f_min, self.f_max, self.f_hover) if self.normalized else f

    def _guidance(self, i: int, o: np.ndarray, y: np.ndarray, w: np.ndarray, hold: bool,
                  v_ref: float, N: int) -> Guidance:
        """The reference and obstacle rows of this step: eqs. (33)-(34) and the paper's face
        rule (Section 3.3), or the predictive mode's planes (``_predictive``)."""
        has_obstacle = self.cfg.obstacle_avoidance and o[ob.OBS_HAS_OBSTACLE] > 0
        if has_obstacle:
            normals, offsets = self._faces(i, o)
            to = o[ob.OBS_TO_OBSTACLE]
            dist = math.sqrt(to[0] * to[0] + to[1] * to[1] + to[2] * to[2])
        if has_obstacle and self.cfg.avoidance == "predictive":
            g = self._predictive(i, y, o[ob.OBS_VELOCITY], w, hold, v_ref, normals, offsets, dist, N)
            if g.planes is not None and self.cfg.face_alternatives:
                # built only if the planned rows turn out infeasible (rarely: most steps solve)
                g = g._replace(alternatives=lambda: self._face_alternatives(y, normals, offsets, N))
            return g
        ybar = np.empty((N, 3))
        _reference(y, w, v_ref, self.T, hold, ybar)
        if not has_obstacle:
            return Guidance(ybar, -1, FaceReason.OFF, None)
        face, code = _select_face(y, w, normals, offsets, dist, self.cfg.perception_radius_m,
                                  self.cfg.face_rule == "max_margin",
                                  self.cfg.no_face_rule == "vehicle_face")
        planes = (np.broadcast_to(normals[face], (N, 3)), np.full(N, float(offsets[face]))) \
            if face >= 0 else None
        return Guidance(ybar, face, _FACE_CODES[code], planes)

    def _faces(self, i: int, o: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The obstacle's real faces (unit normals (n_s, 3), offsets (n_s,)) from the padded face
        rows of the observation; parsed once per distinct obstacle of env i."""
        block = o[ob.OBS_FACES:]
        key = block.tobytes()
        cached = self._face_cache[i]
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        fa = block.reshape(self.F, 4)
        real = np.abs(fa[:, :3]).sum(axis=1) > 0.5  # unit normals vs [0, 0, 0] padding
        normals = np.ascontiguousarray(fa[real, :3])
        offsets = np.ascontiguousarray(fa[real, 3])
        self._face_cache[i] = (key, normals, offsets)
        return normals, offsets

    def _predictive(self, i: int, y: np.ndarray, v: np.ndarray, w: np.ndarray, hold: bool,
                    v_ref: float, normals: np.ndarray, offsets: np.ndarray, dist: float, N: int
                    ) -> Guidance:
        """Reference, obstacle rows and terminal condition of the predictive mode.

        Returns (ybar, face, reason, planes or None, detour point or None, terminal or None).

        Terminal condition (``terminal_braking``), safe by construction under the design model:
        let the plan's last point y_N with velocity v_N face the plane n . y >= c (the per-step
        separating plane of step N, margin included), d = n . y_N - c its distance and
        s = -n . v_N its speed towards the plane. With the best acceleration a away from the
        plane that the thrust box gives (its support function in the direction n, times
        ``braking_fraction``), the vehicle can stop short of the plane after the horizon iff
        d >= f(s) = s_+^2 / (2 a), and that set is invariant under full braking (d - s^2/(2a)
        stays constant while braking): a plan ending in it has a safe continuation, braking at a.
        The set is convex but not polyhedral. Its inner approximation by K linear rows: f is
        convex, so the chords between the knots s_j = j s_top / K lie above it on their own
        interval, and their maximum is f's piecewise-linear interpolant, >= f on [0, s_top];
        with s <= s_top as one more row,
            n . y_N + alpha_j (n . v_N) >= c - beta_j,  alpha_j = (s_j + s_j+1) / (2 a),
            beta_j = s_j s_j+1 / (2 a),  j < K;   -n . v_N <= s_top
        define a subset of the safe set, conservative by at most (s_top / K)^2 / (8 a)
        (4 cm at s_top = 5 m/s, K = 8, a = 0.8 m/s^2). s_top = max(speed, v_ref) + 1 m/s
        (``TERMINAL_SPEED_HEADROOM_M_S``), so the last row binds only in a plan that speeds up.
        The QP keeps its variables and its other rows; K + 1 dense rows are added.
        The guarantee is for a fixed plane and the model; the planes are re-derived from the
        previous plan each step and the vehicle lags its model, so collisions remain possible
        and are measured (results/adversarial/).

        Reference governor (``speed_governor``): the reference of eqs. (33)-(34) runs at v_ref
        but slows into its end point p (the waypoint, or the detour point) to
        v_end = sqrt(2 a_g (D - 0.1 m)), D the distance from p along the approach direction to
        the obstacle inflated by ``governor_margin_m`` (v_ref when that ray misses it), so the
        overshoot past p at the governor's braking a_g (``governor_braking_fraction`` of the
        weakest braking) stays short of the obstacle: the slow-down happens only where the
        geometry demands it.
        """
        cfg = self.cfg
        detour = None
        through = True
        if cfg.detour and not hold:
            detour, through = av.detour_point(y, w, normals, offsets, cfg.detour_margin_m,
                                              self._detour[i], dist)
        self._detour[i] = detour
        targets = [w] if detour is None else ([detour, w] if through else [detour])
        if cfg.speed_governor and not hold:
            a_g = cfg.governor_braking_fraction * self.braking
            start = y if len(targets) == 1 else targets[-2]
            v_end = av.overshoot_speed(start, targets[-1], normals, offsets, cfg.governor_margin_m,
                                       v_ref, a_g)
            if detour is None and v_end >= v_ref:  # nothing to slow for: eqs. (33)-(34) as is
                ybar = np.empty((N, 3))
                _reference(y, w, v_ref, self.T, hold, ybar)
            else:
                ybar = av.polyline_reference(y, targets, v_ref, self.T, N, v_end, a_g)
        elif detour is None:
            ybar = reference(y, w, v_ref, self.T, N, hold)
        else:  # on to w only when that leg clears the obstacle; else stop at the detour point
            ybar = av.polyline_reference(y, targets, v_ref, self.T, N)
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if not cfg.speed_activation:
            beta = cfg.perception_radius_m
        elif self.terminal:  # early enough for the terminal rows: their braking, plus the lag
            lag = 0.0 if self.lag_s is None else float(self.lag_s[0])
            beta = av.activation_distance(speed, cfg.activation_base_m,
                                          cfg.braking_fraction * self.braking,
                                          cfg.reaction_time_s + lag)
        else:
            beta = av.activation_distance(speed, cfg.activation_base_m, self.braking,
                                          cfg.reaction_time_s)
        if dist > beta:
            return Guidance(ybar, -1, FaceReason.BEYOND_BETA, None, detour)
        face = int(np.argmax(normals @ y - offsets))
        prev = self._prev_plan[i]
        if cfg.per_step_planes:
            # the previous plan shifted by one step (its last point repeated); the reference
            # before there is a plan
            pts = ybar if prev is None else np.vstack([prev[1:], prev[-1:]])
            n_i, c_i = av.separating_planes(pts, normals, offsets)
        else:
            n1, c1 = av.separating_planes(y[None], normals, offsets)
            n_i, c_i = np.repeat(n1, N, axis=0), np.repeat(c1, N)
        c_i = c_i + cfg.safety_margin_m
        terminal = None
        if self.terminal:
            n_t = n_i[-1]
            a_n = cfg.braking_fraction * float(np.sum(np.maximum(n_t * self.u_min, n_t * self.u_max)))
            s_top = max(speed, v_ref) + TERMINAL_SPEED_HEADROOM_M_S
            terminal = (n_t, float(c_i[-1]), max(a_n, 0.05), s_top)
        return Guidance(ybar, face, FaceReason.PLANES, (n_i, c_i), detour, terminal)

    def _face_alternatives(self, y: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                           N: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """One face on every step, for each face whose exterior holds the vehicle (tried, in face
        order, only when the planned rows are infeasible; the cheapest feasible one is used)."""
        sr = normals @ y - offsets
        alts = []
        for j in np.nonzero(sr >= 0)[0]:
            alts.append((np.broadcast_to(normals[j], (N, 3)),
                         np.full(N, float(offsets[j]) + self.cfg.safety_margin_m)))
        return alts


def _new_counter() -> dict[str, int]:
    """Env i's step counters: one per solve status and face reason, steps, solver errors."""
    keys = ([s.value for s in SolveStatus] + ["steps", "solver_errors"]
            + ["face_" + r.value for r in FaceReason])
    return {k: 0 for k in keys}


def lag_time_constants(env_cfg: EnvConfig, horizontal_s: float | None = None) -> np.ndarray:
    """(3,) time constants (s) of the design model's first-order thrust lag, from the config.

    Horizontal: the tilt loop. For small angles the horizontal thrust follows the attitude,
    whose J-scaled PD loop gives f_x / f_x,cmd = K_p / (s^2 + K_d s + K_p); the first-order lag
    with the same mean delay (the integral of the step response's deficit) has tau = K_d / K_p:
    0.4 s with the paper's gains (the measured 63 % time is 0.44 s, results/inner_loop.md),
    0.1 s with the fast variant (0.102 s). ``horizontal_s`` overrides it. Vertical: the thrust
    magnitude follows the rotors within the motor lag (10 ms, a tenth of T): no lag (tau = 0).
    """
    v = env_cfg.vehicle
    tau_h = horizontal_s if horizontal_s is not None else v.attitude_kd_1_s / v.attitude_kp_1_s2
    return np.array([tau_h, tau_h, 0.0])


_ZERO3, _ZERO6 = np.zeros(3), np.zeros(6)
_PREV_THRUST0 = ob.OBS_PREV_THRUST.start


@numba.njit(cache=True)
def _velocity_form_state(o, prev_x, has_prev, mass, g, lag_gain, lag, u_prev, z):
    """u_{k-1} = f_{k-1} / m + g_G (eq. (7)) into ``u_prev`` (3,), and the velocity-form state
    z = [x_k - x_{k-1} (6); Delta a_k (3, with the lag model); y_k (3)] into ``z``.

    The lag model gives a_k = e a_{k-1} + (1 - e) u_{k-1}, so its increment is a function of the
    gap between the realized acceleration (:func:`realized_acceleration`) and the commanded one:
    Delta a_k = -((1 - e) / e) (a_k - u_{k-1}) (``lag_gain`` = (1 - e) / e). Differencing two
    estimates of a instead would read the inner loop's second-order start (slower than the
    model's first order) as a gap that is not there, and predict no braking where it will close.
    """
    t0 = _PREV_THRUST0
    for c in range(3):
        u_prev[c] = o[t0 + c] / mass + g[c]
    for c in range(6):
        z[c] = o[c] - prev_x[c] if has_prev else 0.0
    k = 6
    if lag:
        a_now = np.empty(3)
        _realized_acceleration(o, mass, g, a_now)
        for c in range(3):
            z[6 + c] = -lag_gain[c] * (a_now[c] - u_prev[c])
        k = 9
    for c in range(3):
        z[k + c] = o[c]


@numba.njit(cache=True)
def _realized_acceleration(o, mass, g, out):
    t0 = _PREV_THRUST0
    qw, qx, qy, qz = o[6], o[7], o[8], o[9]  # OBS_QUATERNION
    b = (2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
    fn = math.sqrt(o[t0] * o[t0] + o[t0 + 1] * o[t0 + 1] + o[t0 + 2] * o[t0 + 2])
    for c in range(3):
        out[c] = b[c] * fn / mass + g[c]


def realized_acceleration(o: np.ndarray, mass_kg: float, g: np.ndarray) -> np.ndarray:
    """The acceleration the rotors realize now, from the observation only (m/s^2, frame G).

    Direction: the body z axis R(q) e_z of the observed attitude; magnitude: the previous
    command's (the rotors follow it within the 10 ms motor lag); plus g_G. The disturbance is
    not in it (the velocity form's increments carry it, as in the paper). Compiled; the MPC's
    velocity-form state uses the same kernel.
    """
    out = np.empty(3)
    _realized_acceleration(np.ascontiguousarray(o, dtype=float), float(mass_kg),
                           np.ascontiguousarray(g, dtype=float), out)
    return out


#: Counter keys of each status and face reason (looked up per step).
_STATUS_KEY = {s: s.value for s in SolveStatus}
_FACE_KEY = {r: "face_" + r.value for r in FaceReason}
