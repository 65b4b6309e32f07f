"""The design model and its prediction matrices (eqs. 6-21), the thrust-lag model, the velocity-form state."""

from __future__ import annotations

import math

import numba
import numpy as np

from wpmpc_gym import observation as ob
from wpmpc_gym.config import EnvConfig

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


_PREV_THRUST0 = ob.OBS_PREV_THRUST.start


@numba.njit(cache=True)
def velocity_form_state(o, prev_x, has_prev, mass, g, lag_gain, lag, u_prev, z):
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


def magnitude_coupling(o: np.ndarray, mass_kg: float, g: np.ndarray, u: np.ndarray,
                       lag_s: np.ndarray) -> np.ndarray:
    """The jump of the realized acceleration (m/s^2, frame G; (3,)) when input u (m/s^2, eq. (7))
    is applied, on the axes the design model lags (``lag_s`` > 0; zero on the others).

    The inner loop changes the thrust magnitude at once (the 10 ms motor lag) along the body
    axis b the vehicle has, and turns b towards the command's direction with the attitude lag.
    To first order in that lag the realized horizontal force after a command of magnitude
    |f| = m |u - g_G| is |f| b_h e^(-t/tau) + f_h (1 - e^(-t/tau)), where the design model's
    per-axis lag has f_h,prev e^(-t/tau) + f_h (1 - e^(-t/tau)), f_h,prev = |f_prev| b_h: their
    difference is (|f| - |f_prev|) b_h / m e^(-t/tau), a jump of the lag state at the step's start.
    Added to the velocity form's Delta a (the state after the jump) it makes the design model
    predict it; e.g. a vertical thrust jump 2 -> 7 N at 22 degrees of tilt pushes the vehicle
    sideways at 1.8 m/s^2 (``results/safety_filter/README.md``). The vertical axis (no lag state)
    keeps its smaller error |f| (b_z - d_z)."""
    return magnitude_jump(coupling_basis(o, mass_kg, lag_s), u, g)


def coupling_basis(o: np.ndarray, mass_kg: float, lag_s: np.ndarray) -> tuple[np.ndarray, float]:
    """What :func:`magnitude_coupling` reads from the observation: the body z axis R(q) e_z on
    the lagged axes (3,) (zero on the others) and the thrust magnitude now over m, |f_prev| / m
    (m/s^2); the jump for input u is then (|u - g_G| - |f_prev| / m) times the axis."""
    t0 = _PREV_THRUST0
    qw, qx, qy, qz = (float(c) for c in o[6:10])  # OBS_QUATERNION
    b = np.array([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy)])
    mag_prev = math.sqrt(float(o[t0] ** 2 + o[t0 + 1] ** 2 + o[t0 + 2] ** 2)) / mass_kg
    return np.where(np.asarray(lag_s) > 0, b, 0.0), mag_prev


def magnitude_jump(basis: tuple[np.ndarray, float], u: np.ndarray, g: np.ndarray) -> np.ndarray:
    """:func:`magnitude_coupling` from its ``coupling_basis`` (read once per step): the jump
    (|u - g_G| - |f_prev| / m) times the body axis (m/s^2, (3,))."""
    axis, mag_prev = basis
    return (float(np.linalg.norm(np.asarray(u, dtype=float) - g)) - mag_prev) * axis


def kalman_gain(T: float, position_std_m: float, velocity_std_m_s: float,
                acceleration_std_m_s2: float) -> np.ndarray:
    """The steady-state Kalman gain (2, 2) of one axis of x = [r; v], x+ = [[1, T], [0, 1]] x +
    [T^2/2; T] a, a known up to white noise of std ``acceleration_std_m_s2``, both r and v
    measured with the stated stds (the discrete algebraic Riccati equation, scipy)."""
    from scipy.linalg import solve_discrete_are

    A = np.array([[1.0, T], [0.0, 1.0]])
    G = np.array([[0.5 * T * T], [T]])
    Q = G @ G.T * acceleration_std_m_s2 ** 2
    R = np.diag([position_std_m ** 2, velocity_std_m_s ** 2])
    P = solve_discrete_are(A.T, np.eye(2), Q + 1e-12 * np.eye(2), R)  # the prior covariance
    return P @ np.linalg.inv(P + R)
