"""QP backends behind one small interface, for problems of fixed size and sparsity pattern:

    minimize 1/2 x^T P x + q^T x   subject to   l <= A x <= u

``P`` is fixed at setup. Each solve passes new ``q, l, u`` and, optionally, new values for the
rows of ``A`` listed in ``dynamic_rows`` (the MPC's obstacle rows): a value change of those rows
keeps the sparsity pattern, so OSQP updates them in place (``update(Ax=..., Ax_idx=...)``) and
refactorizes only then. Infinite bounds are allowed.

Backends: ``OSQPBackend`` (ADMM, the solver the project started with) and ``DAQPBackend`` (dual active set,
dense, made for small MPC QPs). Both warm-start from the previous solve.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import StrEnum
from typing import Any, Protocol

import numpy as np
import scipy.sparse as sp

from wpmpc_gym.config import ConfigError

INF = 1e30  # what both solvers treat as an infinite bound


class QPStatus(StrEnum):
    OPTIMAL = "optimal"
    INACCURATE = "inaccurate"  # stopped early with a usable point
    INFEASIBLE = "infeasible"
    FAILED = "failed"  # anything else (no usable point)


@dataclass
class QPResult:
    x: np.ndarray | None  # None when no usable solution was found
    status: QPStatus
    iterations: int
    solve_time_s: float


class QPBackend(Protocol):
    """A QP of fixed size and sparsity. Built as ``Backend(P, A, pattern, dynamic_rows,
    settings)``, ``pattern`` a boolean (m, n) mask of A's structural non-zeros."""

    name: str

    def solve(self, q: np.ndarray, l: np.ndarray, u: np.ndarray,
              dynamic_values: np.ndarray | None = None) -> QPResult:
        """Solve with new vectors; ``dynamic_values`` (len(dynamic_rows), n) replaces those rows."""
        ...

    def reset(self) -> None:
        """Forget the warm start (new episode)."""
        ...


#: Settings each backend accepts, with the type each must have (checked at construction, so a
#: mistyped key fails in ``MPCAgent.from_env``, not at the first solve).
_SETTINGS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "osqp": {"eps_abs": float, "eps_rel": float, "eps_prim_inf": float, "eps_dual_inf": float,
             "max_iter": int, "polishing": bool, "adaptive_rho": bool, "verbose": bool,
             "warm_starting": bool, "rho": float, "sigma": float, "alpha": float,
             "scaling": int, "check_termination": int, "time_limit": float,
             "adaptive_rho_interval": int, "polish_refine_iter": int},
    "daqp": {"primal_tol": float, "dual_tol": float, "zero_tol": float, "pivot_tol": float,
             "progress_tol": float, "cycle_tol": int, "iter_limit": int, "fval_bound": float,
             "eps_prox": float, "eta_prox": float, "rho_soft": float, "w_soft": float,
             "rel_subopt": float, "abs_subopt": float, "sing_tol": float, "refactor_tol": float,
             "time_limit": float},
}


#: Tolerances, iteration limits and step sizes: must be > 0.
_POSITIVE = {"eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf", "max_iter", "rho", "sigma",
             "alpha", "primal_tol", "dual_tol", "zero_tol", "pivot_tol", "iter_limit", "cycle_tol"}


def validate_settings(solver: str, settings: Any) -> None:
    """Refuse unknown keys, wrong types and non-positive tolerances/limits of a backend's settings."""
    if not isinstance(settings, dict):
        raise ConfigError(f"mpc.{solver} must be a mapping of solver settings, got {settings!r}")
    known = _SETTINGS[solver]
    for k, v in settings.items():
        if k not in known:
            raise ConfigError(f"unknown {solver} setting {k!r}; known: {sorted(known)}")
        want = known[k]
        if want is bool:
            ok = isinstance(v, (bool, np.bool_))
        elif want is int:
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
        else:
            ok = isinstance(v, (int, float, np.integer, np.floating)) \
                and not isinstance(v, (bool, np.bool_)) and np.isfinite(v)
        if not ok:
            raise ConfigError(f"mpc.{solver}.{k} must be a {getattr(want, '__name__', want)}, "
                              f"got {v!r}")
        if k in _POSITIVE and v <= 0:
            raise ConfigError(f"mpc.{solver}.{k} must be > 0, got {v!r}")


def finite(x: np.ndarray) -> bool:
    """All entries finite (a finite sum implies it; the full test only when the sum is not)."""
    return math.isfinite(float(x.sum())) or bool(np.all(np.isfinite(x)))


def _changed(values: np.ndarray | None, backend: Any) -> bool:
    """Whether the dynamic rows' values differ from those the backend holds. The object passed
    last time, passed again, counts as unchanged: callers build a new array when rows change
    (``CondensedMPC`` does) and never modify one in place after passing it."""
    if values is None or values is getattr(backend, "_last_values", None):
        return False
    if np.array_equal(values, backend._current):
        backend._last_values = values
        return False
    return True


class OSQPBackend:
    name = "osqp"

    def __init__(self, P, A, pattern, dynamic_rows, settings):
        import osqp

        self.m, self.n = A.shape
        # A in CSC from the pattern, not the values: zeros of the current values stay structural,
        # so later value updates of the dynamic rows keep the pattern.
        self.A_csc = sp.csc_matrix(pattern.astype(float))
        self.A_csc.sort_indices()
        self._row_of = self.A_csc.indices.copy()
        self._col_of = np.repeat(np.arange(self.n), np.diff(self.A_csc.indptr))
        self.A_csc.data[:] = A[self._row_of, self._col_of]
        # entries of the dynamic rows: their positions in A_csc.data, and where to read them
        self._dyn_idx = np.nonzero(np.isin(self._row_of, dynamic_rows))[0]
        local = {int(r): i for i, r in enumerate(dynamic_rows)}
        self._dyn_local = np.array([local[int(r)] for r in self._row_of[self._dyn_idx]], dtype=np.int64)
        self._dyn_cols = self._col_of[self._dyn_idx]
        self._current = A[dynamic_rows].copy()
        self.P = sp.triu(sp.csc_matrix(P), format="csc")
        self.settings = dict(settings)
        self._osqp = osqp.OSQP()
        self._osqp.setup(self.P, np.zeros(self.n), self.A_csc, np.full(self.m, -INF),
                         np.full(self.m, INF), **self.settings)

    def solve(self, q, l, u, dynamic_values=None):
        if _changed(dynamic_values, self):
            self._current = dynamic_values.copy()
            self._last_values = dynamic_values
            vals = dynamic_values[self._dyn_local, self._dyn_cols]
            self._osqp.update(q=q, l=l, u=u, Ax=vals, Ax_idx=self._dyn_idx)
        else:
            self._osqp.update(q=q, l=l, u=u)
        t0 = time.perf_counter()
        res = self._osqp.solve(raise_error=False)  # statuses are mapped below, never raised
        dt = time.perf_counter() - t0
        st = res.info.status
        if "interrupt" in st:  # OSQP caught Ctrl-C itself: an interrupted solve is never a result
            raise KeyboardInterrupt("OSQP solve interrupted")
        x = res.x
        ok = x is not None and finite(x)
        if st == "solved" and ok:
            status = QPStatus.OPTIMAL
        elif st in ("solved inaccurate", "maximum iterations reached") and ok:
            status = QPStatus.INACCURATE
        elif "infeasible" in st:
            status = QPStatus.INFEASIBLE
        else:
            status = QPStatus.FAILED
        return QPResult(x.copy() if ok and status != QPStatus.INFEASIBLE else None, status,
                        int(res.info.iter), dt)

    def reset(self):
        self._osqp.warm_start(x=np.zeros(self.n), y=np.zeros(self.m))


class DAQPBackend:
    """DAQP through its persistent workspace (``daqp.Model``): set up once, then only the vectors
    (and A when the dynamic rows change) are updated; the working set of the last solve is the
    warm start."""

    name = "daqp"

    def __init__(self, P, A, pattern, dynamic_rows, settings):
        import daqp

        self.P = np.ascontiguousarray(P, dtype=float)
        self.A = np.ascontiguousarray(A, dtype=float)
        self.dynamic_rows = np.asarray(dynamic_rows)
        self.settings = dict(settings)
        self.m, self.n = A.shape
        self._daqp = daqp
        self._model = None
        self._current = self.A[self.dynamic_rows].copy()

    def _setup(self, q, lo, hi):
        self._model = self._daqp.Model()
        self._model.setup(self.P, q, self.A, hi, lo, np.zeros(self.m, dtype=np.int32))
        st = self._model.settings
        st.update(self.settings)
        self._model.settings = st

    def solve(self, q, l, u, dynamic_values=None):
        lo = np.maximum(l, -INF)
        hi = np.minimum(u, INF)
        changed = _changed(dynamic_values, self)
        if changed:
            self.A[self.dynamic_rows] = dynamic_values
            self._current = dynamic_values.copy()
            self._last_values = dynamic_values
        t0 = time.perf_counter()
        if self._model is None:
            self._setup(q, lo, hi)
        elif changed:
            self._model.update(f=q, A=self.A, bupper=hi, blower=lo)
        else:
            self._model.update(f=q, bupper=hi, blower=lo)
        assert self._model is not None  # built by _setup above
        x, _, flag, info = self._model.solve()
        dt = time.perf_counter() - t0
        ok = flag >= 1 and finite(x)
        if not ok:
            self._model = None  # a failed solve leaves the working set unusable: set up afresh
        status = QPStatus.OPTIMAL if ok else (QPStatus.INFEASIBLE if flag == -1 else QPStatus.FAILED)
        return QPResult(np.asarray(x).copy() if ok else None, status, int(info["iterations"]), dt)

    def reset(self):
        self._model = None


class RaisingBackend:
    """A backend whose every solve raises: fault injection (the MPC must fall back, not crash)."""

    name = "raising"

    def __init__(self, *args: Any, **kwargs: Any):
        pass

    def solve(self, q: np.ndarray, l: np.ndarray, u: np.ndarray,
              dynamic_values: np.ndarray | None = None) -> QPResult:
        raise RuntimeError("injected solver failure")

    def reset(self) -> None:
        pass


BACKENDS: dict[str, Any] = {"osqp": OSQPBackend, "daqp": DAQPBackend}


def make_backend(name: str, P: np.ndarray, A: np.ndarray, pattern: np.ndarray,
                 dynamic_rows: np.ndarray, settings: dict) -> QPBackend:
    if name not in BACKENDS:
        raise ValueError(f"unknown QP solver {name!r}; choose one of {sorted(BACKENDS)}")
    backend: QPBackend = BACKENDS[name](P, A, pattern, dynamic_rows, settings)
    return backend
