"""The condensed QP of eqs. (18)-(30), built once and updated in place each step."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numba
import numpy as np

from ..qp import INF, QPBackend, QPResult, QPStatus, finite, make_backend
from .config import MPCConfig
from .model import prediction_matrices
from .status import FaceReason, SolveStatus


class Guidance(NamedTuple):
    """What one step hands the QP besides the state: the reference ybar (N, 3), the face of the
    plan (-1: none) and why, the obstacle planes per row block (each ((N, 3) normals, (N,)
    offsets) or None; a tuple: block 0's) or None, the predictive mode's detour point, terminal
    rows and per-face alternative plans for block 0 (or None)."""

    ybar: np.ndarray
    face: int
    reason: FaceReason
    planes: Any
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


#: the statuses of a plan that keeps every hard row (``certify``)
_CERTIFIED = (SolveStatus.OPTIMAL, SolveStatus.INACCURATE, SolveStatus.ALTERNATIVE)


def absolute_inputs(u_prev: np.ndarray, dU: np.ndarray) -> np.ndarray:
    """A plan's inputs u_k..u_{k+N-1} (N, 3), m/s^2, from u_{k-1} (3,) and its increments
    Delta U (3N,) (the velocity form's variables)."""
    return u_prev + np.cumsum(dU.reshape(-1, 3), axis=0)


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

#: One obstacle block's planes: (N, 3) unit normals and (N,) offsets, n_i . y_{k+i} >= c_i.
Planes = tuple[np.ndarray, np.ndarray]
#: One obstacle block's terminal condition (n, c, a, s_top) (:meth:`CondensedMPC.terminal_rows`).
Terminal = tuple[np.ndarray, float, float, float]


def as_blocks(value: Any, n_blocks: int) -> list:
    """A per-block list of length ``n_blocks`` from None (every block inactive), one block's
    value (a tuple: block 0's, the rest inactive) or a list (one entry per block, None inactive)."""
    if value is None:
        return [None] * n_blocks
    if isinstance(value, tuple):
        return [value] + [None] * (n_blocks - 1)
    if len(value) != n_blocks:
        raise ValueError(f"{len(value)} obstacle blocks given, the QP has {n_blocks}")
    return list(value)


# ------------------------------------------------------------------ the QP

_EMPTY = np.zeros(0)
_ZERO3 = np.zeros(3)


@numba.njit(cache=True)
def _qp_vectors(Cz, qy, z, ybar, box, u_prev, normals, offsets, active, out):
    """The QP's vectors at one step, in one pass (the per-step update of eqs. (18)-(30)).

    ``Cz`` = [calA | qz] (3N, 2 nz) with qz = 2 calB^T calA, ``qy`` = 2 calB^T (3N, 3N), ``box``
    = [rmin; rmax; umin; umax] tiled over the horizon (4, 3N). Writes ``out`` = [q; Az; lb; ub]:
    q = qz z - qy Ybar (3N), Az = calA z (3N), and the bounds of the rows [position box (3N);
    obstacle blocks (P N): block p's row i n_pi . (calB dU)_i >= c_pi - n_pi . (Az)_i; input box
    (3N); any further rows (left to the caller)]. ``normals`` (P, N, 3) or (P, 1, 3) for one face
    on every step, ``offsets`` (P, N) or (P, 1); ``active`` (P,): False leaves block p's rows
    inactive.
    """
    m = Cz.shape[0]
    nz = Cz.shape[1] // 2
    N = m // 3
    P = normals.shape[0]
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
    one = normals.shape[1] == 1
    for p in range(P):
        for i in range(N):
            row = m + p * N + i
            if active[p]:
                j = 0 if one else i
                out[lb0 + row] = offsets[p, j] - (normals[p, j, 0] * out[m + 3 * i]
                                                  + normals[p, j, 1] * out[m + 3 * i + 1]
                                                  + normals[p, j, 2] * out[m + 3 * i + 2])
            else:
                out[lb0 + row] = -INF
            out[ub0 + row] = INF
    for r in range(m):
        out[lb0 + m + P * N + r] = box[2, r] - u_prev[r % 3]
        out[ub0 + m + P * N + r] = box[3, r] - u_prev[r % 3]


@numba.njit(cache=True)
def _certify_vectors(lb, ub, q_track, weight, d, tube, term_tube, du, o0, i0, t0,
                     lb_t, ub_t, lb_p, ub_p, q):
    """The safety filter's vectors at one step, in one pass (``CondensedMPC.certify``).

    From the MPC's bounds ``lb``, ``ub`` (rows [position box; obstacle blocks from ``o0``;
    input box from ``i0``; terminal rows from ``t0``]): the certified set's ``lb_t``, ``ub_t``
    (the obstacle rows raised by ``tube`` (P N), the terminal rows by ``term_tube``, the input
    rows of steps 1..N-1 narrowed by ``du`` (3N - 3) on each side), and the pinned check's
    ``lb_p``, ``ub_p`` (those, with u_0's increment fixed to ``d`` clipped into its rows) and
    linear cost ``q`` = weight q_track - 2 d on u_0 (the gradient of ||dU_0 - d||^2 at 0).
    Returns whether d lies inside u_0's rows (1e-12 m/s^2 of tolerance). The same arithmetic,
    element by element, as the numpy it replaces (a filtered episode is unchanged to the bit).
    """
    n = lb.shape[0]
    for k in range(n):
        lb_t[k] = lb[k]
        ub_t[k] = ub[k]
    if tube.shape[0] > 0:  # an empty tube: no tightening (not + 0.0, which turns -0.0 to 0.0)
        for k in range(tube.shape[0]):
            lb_t[o0 + k] = lb[o0 + k] + tube[k]
        for k in range(t0, n):
            lb_t[k] = lb[k] + term_tube
    for k in range(du.shape[0]):
        lb_t[i0 + 3 + k] = lb[i0 + 3 + k] + du[k]
        ub_t[i0 + 3 + k] = ub[i0 + 3 + k] - du[k]
    for k in range(q_track.shape[0]):
        q[k] = weight * q_track[k]
    inside = True
    for k in range(3):
        q[k] = q[k] - 2.0 * d[k]
        lo, hi = lb_t[i0 + k], ub_t[i0 + k]
        if not (d[k] >= lo - 1e-12 and d[k] <= hi + 1e-12):
            inside = False
    for k in range(n):
        lb_p[k] = lb_t[k]
        ub_p[k] = ub_t[k]
    for k in range(3):
        v = min(max(d[k], lb_t[i0 + k]), ub_t[i0 + k])
        lb_p[i0 + k] = v
        ub_p[i0 + k] = v
    return inside


class CondensedMPC:
    """The QP of eqs. (30), (36) for one vehicle, built once and updated in place each step.

    Obstacle rows: ``n_obstacles`` = P blocks of one row per predicted output; block p's row i
    = n_pi^T calB[3i:3i+3, :] with its own unit normal n_pi and bound n_pi . y_{k+i} >= c_pi (the
    paper's single face is n_i = Theta_f for all i; several obstacles, one block each). Their
    sparsity (block lower triangular) is fixed; only values change, and a block without an
    obstacle has infinite bounds. The QP's variables never change with P: only rows grow.
    """

    def __init__(self, mpc: MPCConfig, T: float, mass_kg: float, gravity_m_s2: float,
                 position_min: np.ndarray, position_max: np.ndarray,
                 thrust_min: np.ndarray, thrust_max: np.ndarray,
                 backend_factory: BackendFactory | None = None,
                 lag_s: np.ndarray | None = None, terminal: bool = False, n_obstacles: int = 1,
                 cost: str = "tracking", filter_regularization: float = 1e-3,
                 soft_cost: str | None = None):
        self.cfg = mpc
        if cost not in ("tracking", "filter"):
            raise ValueError(f"cost must be 'tracking' or 'filter', got {cost!r}")
        self.cost = cost
        N = self.N = mpc.horizon
        P = self.P = int(n_obstacles)
        if P < 1:
            raise ValueError(f"n_obstacles must be >= 1, got {n_obstacles!r}")
        self.T, self.m = T, mass_kg
        self.g = np.array([0.0, 0.0, -gravity_m_s2])  # g_G
        M = prediction_matrices(T, N, lag_s)
        self.calA, self.calB, self.TN = M["calA"], M["calB"], M["TN"]
        self.Vz, self.VB = M["Vz"], M["VB"]
        self.nz = self.calA.shape[1]
        self.terminal = terminal
        nt = self.n_term = mpc.terminal_segments + 1 if terminal else 0  # terminal rows per block
        self._Bb = self.calB.reshape(N, 3, N, 3)
        self.H = 2.0 * (self.calB.T @ self.calB + mpc.control_weight * np.eye(3 * N))  # eq. (36)
        H_track = self.H_track = self.H
        #: the softened fallback's cost: eq. (36)'s ("tracking", the MPC's own) or the QP's own
        self.soft_cost = soft_cost or cost
        if self.soft_cost not in ("tracking", "filter"):
            raise ValueError(f"soft_cost must be 'tracking' or 'filter', got {soft_cost!r}")
        #: the weight of eq. (36)'s cost in the filter's (1 for the tracking QP)
        self.tracking_weight = 1.0 if cost == "tracking" else float(filter_regularization)
        if cost == "filter":  # ||u_0 - u_L||^2 + eps (eq. (36)'s cost): q set per step
            self.H = self.tracking_weight * self.H
            self.H[:3, :3] += 2.0 * np.eye(3)
        self._qz = 2.0 * self.calB.T @ self.calA  # q = _qz z - _qy Ybar
        self._qy = 2.0 * self.calB.T
        self._Cz = np.ascontiguousarray(np.hstack([self.calA, self._qz]))  # [calA | qz], packed
        self.rmin_N = np.tile(position_min, N)
        self.rmax_N = np.tile(position_max, N)
        self.umin_N = np.tile(np.asarray(thrust_min) / mass_kg + self.g, N)  # eq. (15)
        self.umax_N = np.tile(np.asarray(thrust_max) / mass_kg + self.g, N)
        self._box = np.ascontiguousarray(np.vstack([self.rmin_N, self.rmax_N, self.umin_N, self.umax_N]))
        nv = 3 * N
        PN = P * N
        #: first rows of the hard QP's parts: [position box (3N); obstacle blocks (P N);
        #: input box (3N); terminal rows (P (K + 1), if on)]
        self._obs0, self._inp0, self._term0 = nv, nv + PN, 2 * nv + PN
        blocks_pattern = np.tile(np.kron(np.tril(np.ones((N, N))), np.ones((1, 3))) > 0, (P, 1))
        self.A_hard = np.vstack([self.calB, np.zeros((PN, nv)), self.TN, np.zeros((P * nt, nv))])
        pat_hard = np.vstack([self.calB != 0, blocks_pattern, self.TN != 0,
                              np.ones((P * nt, nv), dtype=bool)])
        # rows whose values change: the obstacle rows, then the terminal rows
        self.obs_rows = np.r_[np.arange(self._obs0, self._obs0 + PN),
                              np.arange(self._term0, self._term0 + P * nt)]
        # Soft QP: variables [dU (3N); s_box (3N); s_obs (P N); s_term (P, if terminal rows)],
        # rows [calB dU - s_box <= rmax - calA z; calB dU + s_box >= rmin - calA z;
        #  O calB dU + s_obs >= theta - O calA z; T_N dU in input box; s >= 0;
        #  block p's terminal rows + s_term_p >= their bounds]. The terminal rows stay in,
        # softened: the fallback must still brake for the obstacle, not drop the condition.
        I, Z = np.eye, np.zeros
        pt = P if terminal else 0  # terminal slacks
        ns = nv + PN + pt  # slack variables
        self._term_slack = np.kron(I(P), np.ones((nt, 1))) if terminal else Z((0, 0))
        self.A_soft = np.block([
            [self.calB, -I(nv), Z((nv, ns - nv))],
            [self.calB, I(nv), Z((nv, ns - nv))],
            [Z((PN, 2 * nv)), I(PN), Z((PN, pt))],
            [self.TN, Z((nv, ns))],
            [Z((ns, nv)), I(ns)],
            [Z((P * nt, nv)), Z((P * nt, ns - pt)), self._term_slack.reshape(P * nt, pt)],
        ])
        pat_soft = self.A_soft != 0
        pat_soft[2 * nv:2 * nv + PN, :nv] = blocks_pattern
        term0 = 3 * nv + PN + ns  # first terminal row of the soft QP
        pat_soft[term0:, :nv] = True
        self.soft_obs_rows = np.r_[np.arange(2 * nv, 2 * nv + PN), np.arange(term0, term0 + P * nt)]
        self.H_soft = np.zeros((nv + ns, nv + ns))
        self.H_soft[:nv, :nv] = H_track if self.soft_cost == "tracking" else self.H
        self.H_soft[nv:, nv:] = 2.0 * mpc.soft_weight_quadratic * np.eye(ns)
        self._q_soft_tail = np.full(ns, mpc.soft_weight_linear)
        settings = dict(getattr(mpc, mpc.solver))
        self._factory: BackendFactory = backend_factory or make_backend
        self._hard_args = (mpc.solver, self.H, self.A_hard, pat_hard, self.obs_rows, settings)
        self._soft_args = (mpc.solver, self.H_soft, self.A_soft, pat_soft, self.soft_obs_rows,
                           settings)
        self.hard: QPBackend = self._factory(*self._hard_args)
        self.soft: QPBackend | None = None  # built on first need
        #: eq. (36)'s QP on a filter-cost QP's rows (:meth:`track`), and its softened QP when
        #: ``soft_cost`` is the filter's, built on first need
        self.tracker: QPBackend | None = None
        self.soft_tracker: QPBackend | None = None
        self.solver_errors = 0  # solver exceptions turned into failed solves
        self.last_solver_error = ""  # the last one, as "Type: message" (diagnostics)
        self._no_normals = np.zeros((P, 1, 3))
        self._no_offsets = np.zeros((P, 1))
        self._no_active = np.zeros(P, dtype=np.bool_)
        self._tube_cache: tuple[tuple[float, float], np.ndarray, float] | None = None
        self._clear_rows()

    def _clear_rows(self) -> None:
        N, P, nt = self.N, self.P, self.n_term
        self._obs_blocks = [np.zeros((N, 3 * N)) for _ in range(P)]
        self._obs_normals: list[np.ndarray | None] = [None] * P
        self._obs_stack = self._obs_blocks[0] if P == 1 else np.vstack(self._obs_blocks)
        self._term_rows = np.zeros((P * nt, 3 * N))
        self._dyn_src: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._term_off = np.full(nt, -INF)  # inactive terminal rows (one block)
        #: the safety filter's last certified plan: u_{k-1} (3,) and Delta U (3N,) (its absolute
        #: inputs, ``absolute_inputs``, built only when the backup is used), and how many of them
        #: have been applied since (``certify``'s backup), or None
        self._backup: tuple[np.ndarray, np.ndarray, int] | None = None

    def terminal_rows(self, z: np.ndarray, v_now: np.ndarray,
                      terminal: Terminal | None) -> tuple[np.ndarray, np.ndarray]:
        """One block's K + 1 terminal rows and their lower bounds for (n, c, a, s_top), or the
        inactive bounds (None).

        With y_N, v_N the predicted terminal position and velocity: K chords of the stopping
        distance s^2 / (2 a), s = -n . v_N, over the knots j s_top / K, and s <= s_top
        (derivation: ``MPCAgent._predictive``). Rows (K + 1, 3N), bounds (K + 1,).
        """
        K = self.cfg.terminal_segments
        if terminal is None:
            return self._term_rows[:K + 1], self._term_off
        n, c, a, s_top = terminal
        N = self.N
        vB = n @ self.VB
        yB = n @ self.calB[3 * N - 3:]
        y_free = float(n @ (self.calA[3 * N - 3:] @ z))  # n . y_N without input changes
        v_free = float(n @ (v_now + self.Vz @ z))
        knots = np.linspace(0.0, s_top, K + 1)
        alpha = (knots[:-1] + knots[1:]) / (2.0 * a)
        beta = knots[:-1] * knots[1:] / (2.0 * a)
        rows = np.vstack([yB[None, :] + alpha[:, None] * vB[None, :], vB[None, :]])
        lb = np.concatenate((c - beta - y_free - alpha * v_free, (-s_top - v_free,)))
        return rows, lb

    def _terminal_blocks(self, z: np.ndarray, v_now: np.ndarray, terminal: list,
                         lb_out: np.ndarray) -> None:
        """Every block's terminal rows (into ``_term_rows``: a new array when any block is
        active, rows of inactive blocks kept) and bounds (into ``lb_out``, (P (K + 1),))."""
        nt = self.n_term
        if all(t is None for t in terminal):
            lb_out[:] = -INF
            return
        rows = self._term_rows.copy()
        if self.P == 1:
            rows[:], lb_out[:] = self.terminal_rows(z, v_now, terminal[0])
            self._term_rows = rows
            return
        # several blocks: terminal_rows for all active ones at once (one pass of array operations)
        act = [p for p, t in enumerate(terminal) if t is not None]
        n = np.array([terminal[p][0] for p in act])  # (A, 3)
        c, a, s_top = (np.array([float(terminal[p][k]) for p in act]) for k in (1, 2, 3))
        N, K = self.N, self.cfg.terminal_segments
        vB = n @ self.VB  # (A, 3N)
        yB = n @ self.calB[3 * N - 3:]
        y_free = n @ (self.calA[3 * N - 3:] @ z)  # (A,)
        v_free = n @ (v_now + self.Vz @ z)
        knots = s_top[:, None] * (np.arange(K + 1) / K)[None, :]  # (A, K + 1)
        alpha = (knots[:, :-1] + knots[:, 1:]) / (2.0 * a[:, None])
        beta = knots[:, :-1] * knots[:, 1:] / (2.0 * a[:, None])
        blk = rows.reshape(self.P, nt, 3 * N)
        lbs = lb_out.reshape(self.P, nt)
        lbs[:] = -INF
        blk[act, :K] = yB[:, None, :] + alpha[:, :, None] * vB[:, None, :]
        blk[act, K] = vB
        lbs[act, :K] = c[:, None] - beta - y_free[:, None] - alpha * v_free[:, None]
        lbs[act, K] = -s_top - v_free
        self._term_rows = rows

    def reset(self) -> None:
        """A fresh solver state, as after construction (OSQP's adapted rho included)."""
        self.hard = self._factory(*self._hard_args)
        self.soft = None
        self.tracker = self.soft_tracker = None
        self.solver_errors = 0
        self.last_solver_error = ""
        self._clear_rows()

    def _obstacle_rows(self, normals: list[np.ndarray | None]) -> np.ndarray:
        """The obstacle rows (P N, 3N) for each block's (N, 3) unit normals (None: that block's
        values kept as they are; its bounds make it inactive). The same array object while no
        block changed (the backends then skip the matrix update)."""
        changed = []
        N = self.N
        for p, nrm in enumerate(normals):
            old = self._obs_normals[p]
            if nrm is None or (old is not None and np.array_equal(nrm, old)):
                continue  # same planes as the last step: nothing to rebuild
            self._obs_normals[p] = nrm.copy()
            changed.append(p)
            if self.P > 1:
                continue  # built together below
            if nrm.strides[0] == 0:
                # one face on every step (the paper): row i = Theta_f . calB[3i:3i+3, :]
                rows = np.einsum("c,icjd->ijd", nrm[0], self._Bb).reshape(N, 3 * N)
            else:
                rows = np.einsum("ic,icjd->ijd", nrm, self._Bb).reshape(N, 3 * N)
            self._obs_blocks[p] = rows
        if changed and self.P > 1:  # the changed blocks in one product
            stack = np.array([self._obs_normals[p] for p in changed])  # (C, N, 3)
            rows_c = np.einsum("pic,icjd->pijd", stack, self._Bb).reshape(len(changed), N, 3 * N)
            for k, p in enumerate(changed):
                self._obs_blocks[p] = rows_c[k]
        if changed:
            self._obs_stack = self._obs_blocks[0] if self.P == 1 else np.vstack(self._obs_blocks)
        return self._obs_stack

    def solve(self, z: np.ndarray, u_prev: np.ndarray, ybar: np.ndarray,
              planes: Planes | list[Planes | None] | None,
              alternatives: list[Planes] | Callable[[], list[Planes]] | None = None,
              terminal: Terminal | list[Terminal | None] | None = None,
              v_now: np.ndarray | None = None) -> Solution:
        """Solve at state z (nz,) with u_{k-1} (3,), reference (N, 3) and obstacle planes: per
        block ((N, 3) unit normals, (N,) offsets: n_i . y_{k+i} >= c_i) or None (a list of P; a
        tuple: block 0's; None: no obstacle rows).

        ``alternatives`` (a list, or a function building it, called only when needed): other
        plane sets for block 0 tried, only when the hard QP with ``planes`` is
        infeasible; the feasible one with the lowest cost is used (status ``alternative``)
        before the softened fallback. ``terminal``: per block (n, c, a, s_top) of the terminal
        rows (:meth:`terminal_rows`, only when built with ``terminal=True``; a list of P, a tuple
        for block 0, or None), ``v_now`` the current velocity (m/s) they need."""
        q, Az, lb, ub, rows, normals_list = self._step_qp(z, u_prev, ybar, planes, terminal, v_now)
        return self._solve_chain(q, Az, lb, ub, rows, normals_list, alternatives)

    def certify(self, z: np.ndarray, u_prev: np.ndarray, u_target: np.ndarray, ybar: np.ndarray,
                planes: Planes | list[Planes | None] | None,
                alternatives: list[Planes] | Callable[[], list[Planes]] | None = None,
                terminal: Terminal | list[Terminal | None] | None = None,
                v_now: np.ndarray | None = None, margin_m: float = 0.0,
                authority: float = 1.0, backup: bool = False,
                ramp_m_s2: float = 0.0,
                coupling: Callable[[np.ndarray], np.ndarray] | None = None,
                couple_proposal: bool = True, margin_cap_m: float = math.inf) -> tuple[Solution, bool]:
        """The safety filter's step (a QP built with ``cost="filter"``): the constraint set of
        :meth:`solve` at state z, for the proposed input ``u_target`` (3,) (m/s^2, eq. (7)).

        The filter's cost: ||u_0 - u_target||^2 + eps J, J eq. (36)'s tracking cost of the
        reference ``ybar`` (N, 3) and eps = ``filter_regularization``: the rest of the plan is the
        MPC's own continuation (towards the waypoint, round the obstacles), which the next
        step's separating planes are derived from. First the QP with u_0 pinned to ``u_target``
        (the first input rows' bounds equal): if it is feasible, ``u_target`` admits a plan that
        keeps every row, and (Solution of that plan, True) is returned: its dU[:3] is
        ``u_target - u_prev``. Otherwise the filter's cost over the same rows, and (Solution,
        False). The certified set is tighter than the MPC's: the obstacle rows of step i (1..N)
        by i ``margin_m`` (m), the terminal rows by (N + 1) ``margin_m``, and the input box of
        steps 1..N-1 shrunk to ``authority`` of its width about its centre. The growing
        tightening is a robust MPC's tube: the plan certified at one step, shifted, keeps
        ``margin_m`` of slack on every row at the next, for the model's error in between (a
        plan on the edge of a uniform set turns infeasible at the next step's first mm of
        error, where the lag leaves no authority to correct it). When the certified set is
        empty, the MPC's own rows (then the per-face alternatives, then the softened QP); with
        ``backup``, a step where no plan keeps the MPC's rows applies the next input of the last
        certified plan instead of the softened QP's (status ``backup``; the predictive safety
        filter's fallback of Wabersich & Zeilinger), for at most N - 1 steps.

        ``ramp_m_s2`` > 0 (m/s^2 per step): the vertical input of step k may differ from the
        plan's first input by at most k ``ramp_m_s2`` (the pinned check), or from u_{k-1} by
        (k + 1) ``ramp_m_s2`` (every other QP of the step, the softened one included): a ramp
        envelope on the input box's vertical rows. Why: the inner loop applies a thrust
        magnitude change at once along the body axis it has, while the design model's lag is
        per axis; a jump of the vertical thrust while tilted accelerates the vehicle sideways
        along the old tilt (4 m/s^2 measured against the 1 m/s^2 horizontal box,
        ``results/safety_filter/README.md``), which no decoupled model predicts. Plans that
        ramp keep the model's error small.

        ``coupling`` (u -> (nz,) shift of z): the design model's state after input u (m/s^2)
        is applied, for a model error that depends on the input itself (the safety filter's
        thrust-magnitude coupling, ``model.magnitude_coupling``). With ``couple_proposal`` the
        pinned check, and the first solve of a step it fails, are at the shift of ``u_target``
        (exact for the pinned check); otherwise at z. A step the pinned check fails is then
        solved again at the shift of that solution's first input (one fixed-point step of the
        linearization); the second solution is kept when it is certified (or the first was not).

        ``margin_cap_m``: the tube's tightening of any row at most this (m; the default: none)."""
        if self.cost != "filter":
            raise ValueError("certify() needs a QP built with cost='filter'")
        u_target = np.asarray(u_target, dtype=float)
        d = u_target - u_prev
        z_t = z + coupling(u_target) if coupling is not None and couple_proposal else z
        q_track, Az, lb, ub, lb_t, ub_t, rows, normals_list, tightened, q, pinned = self._certify_rows(
            z_t, u_prev, ybar, planes, terminal, v_now, margin_m, authority, margin_cap_m, d)
        iters, t = 0, 0.0
        if pinned is not None:  # d inside u_0's rows: the pinned check
            res = self._pinned(q, pinned, rows, ramp_m_s2)
            if res.x is not None:
                dU = res.x.copy()
                dU[:3] = d  # pinned: the solver's value up to its tolerance; the input itself
                Y = (Az + self.calB @ dU).reshape(self.N, 3)
                self._keep_backup(u_prev, dU)
                return Solution(dU, Y, SolveStatus.OPTIMAL, res.status, res.iterations,
                                res.solve_time_s), True
            iters, t = res.iterations, res.solve_time_s
        sol = self._nearest(q, u_prev, q_track, Az, lb, ub, lb_t, ub_t, rows, normals_list,
                            alternatives, tightened, backup, ramp_m_s2)
        if coupling is not None:  # once more at the state shift of the input it chose
            iters, t = iters + sol.iterations, t + sol.solve_time_s
            z2 = z + coupling(u_prev + sol.dU[:3])
            q_track, Az, lb, ub, lb_t, ub_t, rows, normals_list, tightened, q, _ = self._certify_rows(
                z2, u_prev, ybar, planes, terminal, v_now, margin_m, authority, margin_cap_m, d)
            again = self._nearest(q, u_prev, q_track, Az, lb, ub, lb_t, ub_t, rows, normals_list,
                                  alternatives, tightened, False, ramp_m_s2)
            if again.status in _CERTIFIED or sol.status not in _CERTIFIED:
                sol = again
        sol.iterations += iters
        sol.solve_time_s += t
        return sol, False

    def admits(self, z: np.ndarray, u_prev: np.ndarray, u_target: np.ndarray, ybar: np.ndarray,
               planes: Planes | list[Planes | None] | None,
               terminal: Terminal | list[Terminal | None] | None = None,
               v_now: np.ndarray | None = None, margin_m: float = 0.0, authority: float = 1.0,
               ramp_m_s2: float = 0.0, z_shift: np.ndarray | None = None,
               margin_cap_m: float = math.inf) -> bool:
        """Whether ``certify`` would pass ``u_target`` (3,) (m/s^2): its pinned check alone, no
        other QP, no plan kept (``z_shift``: the coupling's shift of z for the proposal, or None).
        The safety filter's stall rule asks it during a takeover, whose steps the MPC flies."""
        if self.cost != "filter":
            raise ValueError("admits() needs a QP built with cost='filter'")
        d = np.asarray(u_target, dtype=float) - u_prev
        _, _, _, _, _, _, rows, _, _, q, pinned = self._certify_rows(
            z if z_shift is None else z + z_shift, u_prev, ybar, planes, terminal, v_now, margin_m,
            authority, margin_cap_m, d)
        return pinned is not None and self._pinned(q, pinned, rows, ramp_m_s2).x is not None

    def _pinned(self, q: np.ndarray, pinned: tuple[np.ndarray, np.ndarray], rows: np.ndarray,
                ramp_m_s2: float) -> QPResult:
        """The pinned check's solve: bounds ``pinned`` (lb_p, ub_p, ``_certify_rows``), with step k
        within k ramps of the pinned first input when ``ramp_m_s2`` > 0."""
        lb_p, ub_p = pinned
        if ramp_m_s2 > 0:
            self._ramp(lb_p, ub_p, float(ub_p[self._inp0 + 2]), ramp_m_s2, 0)
        return self._guarded(self.hard, q, lb_p, ub_p, rows)

    def track(self, z: np.ndarray, u_prev: np.ndarray, ybar: np.ndarray,
              planes: Planes | list[Planes | None] | None,
              alternatives: list[Planes] | Callable[[], list[Planes]] | None = None,
              terminal: Terminal | list[Terminal | None] | None = None,
              v_now: np.ndarray | None = None) -> Solution:
        """The MPC's own step on a QP built with ``cost="filter"``: :meth:`solve`'s chain (eq.
        (36)'s cost over the MPC's rows, untightened; the alternatives; the softened QP with eq.
        (36)'s cost) on backends with eq. (36)'s Hessian, built on first use. The safety
        filter's stall rule (``FilterConfig.stall_refusals``): the MPC flies while the filter
        keeps refusing. A plan that keeps the MPC's rows becomes ``certify``'s backup (the last
        one would start from a state left behind)."""
        if self.cost != "filter":
            return self.solve(z, u_prev, ybar, planes, alternatives, terminal, v_now)
        if self.tracker is None:
            self.tracker = self._factory(self.cfg.solver, self.H_track, *self._hard_args[2:])
        if self.soft_cost != "tracking" and self.soft_tracker is None:
            H = self.H_soft.copy()
            H[:self.H_track.shape[0], :self.H_track.shape[0]] = self.H_track
            self.soft_tracker = self._factory(self.cfg.solver, H, *self._soft_args[2:])
        q, Az, lb, ub, rows, normals_list = self._step_qp(z, u_prev, ybar, planes, terminal, v_now)
        sol = self._solve_chain(q, Az, lb, ub, rows, normals_list, alternatives,
                                backend=self.tracker, H=self.H_track,
                                soft=None if self.soft_cost == "tracking" else self.soft_tracker)
        if sol.status in _CERTIFIED:  # the plan flown now is the backup ``certify`` falls back on
            self._keep_backup(u_prev, sol.dU)
        return sol

    def _certify_rows(self, z: np.ndarray, u_prev: np.ndarray, ybar: np.ndarray,
                      planes: Planes | list[Planes | None] | None,
                      terminal: Terminal | list[Terminal | None] | None, v_now: np.ndarray | None,
                      margin_m: float, authority: float, margin_cap_m: float = math.inf,
                      d: np.ndarray = _ZERO3) -> tuple:
        """The step's QP (``_step_qp``) with the certified set's bounds: (q_track, calA z, lb, ub,
        lb_t, ub_t, rows, normals, tightened, q, pinned), lb_t / ub_t the tightened bounds
        (``certify``), q the filter's linear cost for u_0's target increment ``d`` (3,) and pinned
        the pinned check's bounds (lb_p, ub_p), or None when d lies outside u_0's rows. One
        compiled pass (``_certify_vectors``)."""
        q_track, Az, lb, ub, rows, normals_list = self._step_qp(z, u_prev, ybar, planes, terminal, v_now)
        # the certified set: the rows tightened, so that a plan accepted at its edge stays
        # feasible under the model error of the next step (module docstring of the filter)
        tightened = margin_m > 0 or authority < 1.0
        tube, term_tube = self._tube(margin_m, margin_cap_m) if margin_m > 0 else (_EMPTY, 0.0)
        du = _EMPTY if authority >= 1.0 else \
            0.5 * (1.0 - authority) * (self.umax_N[3:] - self.umin_N[3:])
        n = lb.shape[0]
        lb_t, ub_t, lb_p, ub_p = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        q = np.empty(q_track.shape[0])
        inside = _certify_vectors(lb, ub, q_track, self.tracking_weight, d,
                                  tube, term_tube, du, self._obs0, self._inp0, self._term0,
                                  lb_t, ub_t, lb_p, ub_p, q)
        if not tightened:
            lb_t, ub_t = lb, ub
        return q_track, Az, lb, ub, lb_t, ub_t, rows, normals_list, tightened, q, \
            ((lb_p, ub_p) if inside else None)

    def _tube(self, margin_m: float, margin_cap_m: float) -> tuple[np.ndarray, float]:
        """The tube's tightening of the obstacle rows (P N,: step i by i margin_m) and of the
        terminal rows ((N + 1) margin_m), each at most margin_cap_m; built once per pair (the
        filter asks the same every step)."""
        key = (margin_m, margin_cap_m)
        if self._tube_cache is None or self._tube_cache[0] != key:
            rows = np.tile(np.minimum(margin_m * np.arange(1, self.N + 1), margin_cap_m), self.P)
            self._tube_cache = (key, rows, min(margin_m * (self.N + 1), margin_cap_m))
        return self._tube_cache[1], self._tube_cache[2]

    def _nearest(self, q: np.ndarray, u_prev: np.ndarray, q_track: np.ndarray, Az: np.ndarray,
                 lb: np.ndarray, ub: np.ndarray, lb_t: np.ndarray, ub_t: np.ndarray, rows: np.ndarray,
                 normals_list: list, alternatives: list[Planes] | Callable[[], list[Planes]] | None,
                 tightened: bool, backup: bool, ramp_m_s2: float) -> Solution:
        """``certify`` after its pinned check failed: the nearest input of the certified set,
        else the MPC's own chain (alternatives, the softened QP), else the backup plan. ``q``: the
        filter's linear cost (``_certify_rows``); ``q_track`` the tracking cost's."""
        iters, t = 0, 0.0
        if ramp_m_s2 > 0:  # step k within k + 1 ramps of u_{k-1}: every later QP of the step
            lb, ub = lb.copy(), ub.copy()
            self._ramp(lb, ub, 0.0, ramp_m_s2, 1)
            if tightened:
                self._ramp(lb_t, ub_t, 0.0, ramp_m_s2, 1)
            else:
                lb_t, ub_t = lb, ub
        if tightened:  # the nearest input of the certified set
            res = self._guarded(self.hard, q, lb_t, ub_t, rows)
            iters, t = iters + res.iterations, t + res.solve_time_s
            if res.x is not None:
                Y = (Az + self.calB @ res.x).reshape(self.N, 3)
                st = SolveStatus.OPTIMAL if res.status == QPStatus.OPTIMAL else SolveStatus.INACCURATE
                self._keep_backup(u_prev, res.x)
                return Solution(res.x, Y, st, res.status, iters, t)
        sol = self._solve_chain(q, Az, lb, ub, rows, normals_list, alternatives,
                                q_track if self.soft_cost == "tracking" else None)
        sol.iterations += iters
        sol.solve_time_s += t
        if sol.status in (SolveStatus.SOFT_FALLBACK, SolveStatus.HOLD_FALLBACK) and backup:
            b = self._backup
            if b is not None and b[2] + 1 < self.N:
                # the last certified plan's next input, and its continuation (the last input held)
                U, j = absolute_inputs(b[0], b[1]), b[2] + 1
                U_next = np.vstack([U[j:], np.repeat(U[-1:], j, axis=0)])
                dU = np.diff(np.vstack([u_prev[None], U_next]), axis=0).reshape(-1)
                self._backup = (b[0], b[1], j)
                Y = (Az + self.calB @ dU).reshape(self.N, 3)
                return Solution(dU, Y, SolveStatus.BACKUP, sol.qp_status, sol.iterations,
                                sol.solve_time_s)
        elif sol.status in _CERTIFIED:
            self._keep_backup(u_prev, sol.dU)
        return sol

    def _ramp(self, lb: np.ndarray, ub: np.ndarray, centre: float, ramp: float, first: int) -> None:
        """Narrow the vertical input rows in place: step k's increment from u_{k-1} within
        ``centre`` +- (k + ``first``) ``ramp`` (m/s^2), inside the box it had."""
        rows = self._inp0 + 3 * np.arange(self.N) + 2
        r = ramp * (np.arange(self.N) + first)
        lb[rows] = np.minimum(np.maximum(lb[rows], centre - r), ub[rows])
        ub[rows] = np.maximum(np.minimum(ub[rows], centre + r), lb[rows])

    def _keep_backup(self, u_prev: np.ndarray, dU: np.ndarray) -> None:
        """Keep a certified plan as the backup (its inputs are built when it is used)."""
        self._backup = (u_prev, dU, 0)

    def _step_qp(self, z: np.ndarray, u_prev: np.ndarray, ybar: np.ndarray,
                 planes: Planes | list[Planes | None] | None,
                 terminal: Terminal | list[Terminal | None] | None, v_now: np.ndarray | None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list]:
        """The QP of one step: q (3N), calA z (3N), the bounds, the dynamic rows' values and
        each block's normals (for the alternatives)."""
        N, P = self.N, self.P
        # the compiled kernel indexes without bounds checks: a wrong shape would read past the array
        if z.shape != (self.nz,) or u_prev.shape != (3,) or ybar.shape != (N, 3):
            raise ValueError(f"CondensedMPC: z must be ({self.nz},), u_prev (3,), ybar ({N}, 3); got "
                             f"{z.shape}, {u_prev.shape}, {ybar.shape}")
        blocks = as_blocks(planes, P)
        n_rows = self.A_hard.shape[0]
        buf = np.empty(6 * N + 2 * n_rows)  # [q (3N); Az (3N); lb; ub], filled in one call
        if all(b is None for b in blocks):
            normals_list: list[np.ndarray | None] = [None] * P
            _qp_vectors(self._Cz, self._qy, z, ybar.reshape(-1), self._box, u_prev,
                        self._no_normals, self._no_offsets, self._no_active, buf)
        else:
            normals_list = [None if b is None else b[0] for b in blocks]
            nrm, off, act = self._plane_arrays(blocks)
            _qp_vectors(self._Cz, self._qy, z, ybar.reshape(-1), self._box, u_prev, nrm, off, act, buf)
        rows = self._obstacle_rows(normals_list)
        q, Az = buf[:3 * N], buf[3 * N:6 * N]
        lb, ub = buf[6 * N:6 * N + n_rows], buf[6 * N + n_rows:]
        if self.terminal:
            self._terminal_blocks(z, np.zeros(3) if v_now is None else v_now,
                                  as_blocks(terminal, P), lb[self._term0:])
            ub[self._term0:] = INF
            rows = self._dynamic(rows)
        return q, Az, lb, ub, rows, normals_list

    def _solve_chain(self, q: np.ndarray, Az: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                     rows: np.ndarray, normals_list: list,
                     alternatives: list[Planes] | Callable[[], list[Planes]] | None,
                     q_soft: np.ndarray | None = None, backend: QPBackend | None = None,
                     H: np.ndarray | None = None, soft: QPBackend | None = None) -> Solution:
        """The hard QP, then the alternatives (if it is infeasible), then the softened QP (with
        ``q_soft`` as its linear cost when given, else ``q``); on ``backend`` with Hessian ``H``
        and the softened QP on ``soft`` (default: the QP's own, ``hard``, ``H`` and ``soft``)."""
        N = self.N
        hard = self.hard if backend is None else backend
        H = self.H if H is None else H
        res = self._guarded(hard, q, lb, ub, rows)
        iters, t = res.iterations, res.solve_time_s
        alts = (alternatives() if callable(alternatives) else alternatives) if res.x is None else None
        if alts:
            best = None
            o0 = self._obs0
            for alt in alts:
                lb_a = lb.copy()
                lb_a[o0:o0 + N] = alt[1] - np.einsum("ic,ic->i", Az.reshape(N, 3), alt[0])
                r_a = self._guarded(hard, q, lb_a, ub,
                                    self._dynamic(self._obstacle_rows([alt[0], *normals_list[1:]])))
                iters, t = iters + r_a.iterations, t + r_a.solve_time_s
                if r_a.x is not None:
                    cost = 0.5 * r_a.x @ H @ r_a.x + q @ r_a.x
                    if best is None or cost < best[0]:
                        best = (cost, r_a.x, lb_a, alt)
            if best is not None:
                if best[3] is not alts[-1]:  # leave the solver warm on the chosen rows
                    self._guarded(hard, q, best[2], ub,
                                  self._dynamic(self._obstacle_rows([best[3][0], *normals_list[1:]])))
                Y = (Az + self.calB @ best[1]).reshape(N, 3)
                return Solution(best[1], Y, SolveStatus.ALTERNATIVE, res.status, iters, t)
            rows = self._dynamic(self._obstacle_rows(normals_list))
        if res.x is not None:
            dU = res.x
            status = SolveStatus.OPTIMAL if res.status == QPStatus.OPTIMAL else SolveStatus.INACCURATE
        else:
            dU, status, it2, t2 = self._solve_soft(q if q_soft is None else q_soft, lb, ub, rows, soft)
            iters, t = iters + it2, t + t2
        Y = (Az + self.calB @ dU).reshape(N, 3)
        return Solution(dU, Y, status, res.status, iters, t)

    def _plane_arrays(self, blocks: list[Planes | None]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(P, N, 3) normals, (P, N) offsets and (P,) active flags of the blocks, packed for
        ``_qp_vectors``."""
        nrm = np.zeros((self.P, self.N, 3))
        off = np.zeros((self.P, self.N))
        act = np.zeros(self.P, dtype=np.bool_)
        for p, b in enumerate(blocks):
            if b is not None:
                nrm[p], off[p], act[p] = b[0], b[1], True
        return nrm, off, act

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
        except Exception as e:  # any solver failure takes the fallback path, by design
            self.solver_errors += 1
            self.last_solver_error = f"{type(e).__name__}: {e}"
            backend.reset()
            return QPResult(None, QPStatus.FAILED, 0, 0.0)
        if res.x is not None and not finite(res.x):
            return QPResult(None, QPStatus.FAILED, res.iterations, res.solve_time_s)
        return res

    def _solve_soft(self, q, lb, ub, rows, backend: QPBackend | None = None
                    ) -> tuple[np.ndarray, SolveStatus, int, float]:
        """Slack-softened re-solve: position box, obstacle and terminal rows soft, thrust box
        hard. ``lb``, ``ub``: the hard QP's bounds; ``rows``: its dynamic rows' values;
        ``backend``: another softened QP of the same rows (default: ``soft``)."""
        N, nv, P = self.N, 3 * self.N, self.P
        PN = P * N
        if backend is None and self.soft is None:
            self.soft = self._factory(*self._soft_args)
        m, n = self.A_soft.shape
        ns = n - nv
        pt = P if self.terminal else 0
        o0, i0, t0 = self._obs0, self._inp0, self._term0
        qs = np.concatenate([q, self._q_soft_tail])
        lo = np.empty(m)
        hi = np.empty(m)
        lo[:nv], hi[:nv] = -INF, ub[:nv]
        lo[nv:2 * nv], hi[nv:2 * nv] = lb[:nv], INF
        lo[2 * nv:2 * nv + PN], hi[2 * nv:2 * nv + PN] = lb[o0:o0 + PN], INF
        lo[2 * nv + PN:3 * nv + PN], hi[2 * nv + PN:3 * nv + PN] = lb[i0:i0 + nv], ub[i0:i0 + nv]
        lo[3 * nv + PN:3 * nv + PN + ns], hi[3 * nv + PN:3 * nv + PN + ns] = 0.0, INF
        lo[3 * nv + PN + ns:], hi[3 * nv + PN + ns:] = lb[t0:], INF
        n_term = len(lb) - t0
        soft_rows = np.vstack([
            np.hstack([rows[:PN], np.zeros((PN, nv)), np.eye(PN), np.zeros((PN, pt))]),
            np.hstack([rows[PN:], np.zeros((n_term, ns - pt)), self._term_slack]),
        ])
        soft = self.soft if backend is None else backend
        assert soft is not None  # built above
        res = self._guarded(soft, qs, lo, hi, soft_rows)
        if res.x is not None:
            return res.x[:nv], SolveStatus.SOFT_FALLBACK, res.iterations, res.solve_time_s
        return np.zeros(nv), SolveStatus.HOLD_FALLBACK, res.iterations, res.solve_time_s


# ------------------------------------------------------------------ the agent
