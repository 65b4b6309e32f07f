"""The physics kernel as it was before the fourth-order rotor staging and the SIMD/threaded
kernel (wpmpc-gym 0.2.0, ``wpmpc_gym/dynamics.py`` at commit e188fcf), frozen here so that the
speed and accuracy benchmarks measure today's kernel against it side by side in one run.

Not used by the package. Its integrator holds the rotor wrench at the rotor speeds of the end of
each step over the whole RK4 step (first order through motor transients, see
``benchmarks.physics``); its rotor commands in ``advance_open_loop`` are not capped.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wpmpc_gym.attitude import attitude_command, attitude_torque
from wpmpc_gym.obstacle import signed_distance_xyz
from wpmpc_gym.vehicle import P_ARM, P_G, P_JX, P_JY, P_JZ, P_KF, P_KT, P_MASS, P_TAU, P_WMAX, rotor_wrench


@numba.njit(cache=True, inline="always")
def mix(thrust, tx, ty, tz, p, out):
    """The mixer of 0.2 (vehicle.mix then): rotor speed commands (rad/s) written to out (4,)."""
    half_inv_l = 0.5 / p[P_ARM]
    quarter_inv_c = 0.25 * p[P_KF] / p[P_KT]
    inv_kf = 1.0 / p[P_KF]
    w_max = p[P_WMAX]
    f0 = 0.25 * thrust
    f1 = f0 - ty * half_inv_l - tz * quarter_inv_c
    f2 = f0 + tx * half_inv_l + tz * quarter_inv_c
    f3 = f0 + ty * half_inv_l - tz * quarter_inv_c
    f4 = f0 - tx * half_inv_l + tz * quarter_inv_c
    out[0] = min(math.sqrt(max(f1, 0.0) * inv_kf), w_max)
    out[1] = min(math.sqrt(max(f2, 0.0) * inv_kf), w_max)
    out[2] = min(math.sqrt(max(f3, 0.0) * inv_kf), w_max)
    out[3] = min(math.sqrt(max(f4, 0.0) * inv_kf), w_max)


@numba.njit(cache=True)
def _constants(p):
    """Constants of the derivative, inverses precomputed (divisions dominate otherwise)."""
    return np.array([1.0 / p[P_MASS], p[P_G], p[P_JX], p[P_JY], p[P_JZ],
                     1.0 / p[P_JX], 1.0 / p[P_JY], 1.0 / p[P_JZ]])


@numba.njit(cache=True, inline="always")
def _deriv(s, thrust, tx, ty, tz, fdx, fdy, fdz, c, d):
    """d = time derivative of the 13 rigid-body states in s (rotor speeds excluded).

    c = _constants(p): [1/m, g, Jx, Jy, Jz, 1/Jx, 1/Jy, 1/Jz].
    """
    qw, qx, qy, qz = s[6], s[7], s[8], s[9]
    wx, wy, wz = s[10], s[11], s[12]
    inv_m = c[0]
    # R(q) e_z * thrust (third column of the rotation matrix)
    ax = 2.0 * (qx * qz + qw * qy) * thrust
    ay = 2.0 * (qy * qz - qw * qx) * thrust
    az = (1.0 - 2.0 * (qx * qx + qy * qy)) * thrust
    d[0] = s[3]
    d[1] = s[4]
    d[2] = s[5]
    d[3] = (ax + fdx) * inv_m
    d[4] = (ay + fdy) * inv_m
    d[5] = (az + fdz) * inv_m - c[1]
    d[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    d[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    d[8] = 0.5 * (qw * wy - qx * wz + qz * wx)
    d[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    jx, jy, jz = c[2], c[3], c[4]
    d[10] = (tx - (wy * jz * wz - wz * jy * wy)) * c[5]
    d[11] = (ty - (wz * jx * wx - wx * jz * wz)) * c[6]
    d[12] = (tz - (wx * jy * wy - wy * jx * wx)) * c[7]


@numba.njit(cache=True, inline="always")
def _rigid_body_rk4(s, thrust, tx, ty, tz, fdx, fdy, fdz, c, dt, k1, k2, k3, k4, tmp):
    """One RK4 step of the 13 rigid-body states of row s, wrench held constant; renormalizes q."""
    _deriv(s, thrust, tx, ty, tz, fdx, fdy, fdz, c, k1)
    for i in range(13):
        tmp[i] = s[i] + 0.5 * dt * k1[i]
    _deriv(tmp, thrust, tx, ty, tz, fdx, fdy, fdz, c, k2)
    for i in range(13):
        tmp[i] = s[i] + 0.5 * dt * k2[i]
    _deriv(tmp, thrust, tx, ty, tz, fdx, fdy, fdz, c, k3)
    for i in range(13):
        tmp[i] = s[i] + dt * k3[i]
    _deriv(tmp, thrust, tx, ty, tz, fdx, fdy, fdz, c, k4)
    h = dt / 6.0
    for i in range(13):
        s[i] += h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    inv_n = 1.0 / math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8] + s[9] * s[9])
    for i in range(6, 10):
        s[i] *= inv_n


@numba.njit(cache=True, inline="always")
def _motors(s, w_cmd, lag):
    """Exact solution of the first-order motor lag over one physics step."""
    for i in range(4):
        s[13 + i] = w_cmd[i] + (s[13 + i] - w_cmd[i]) * lag


@numba.njit(cache=True)
def advance(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces,
            box_lo, box_hi, record):
    """Advance every vehicle by ``n_sub`` physics steps of ``dt`` s under the inner loop.

    Args:
        state: (n, 17) states, updated in place.
        thrust_cmd: (n, 3) commanded thrust vectors f_bar in G (N), held over the n_sub steps.
        dist_force: (n, 3) disturbance forces f_d in G (N).
        p: (13,) vehicle parameter vector (vehicle.param_vector).
        normals, offsets, n_faces: (n, F, 3), (n, F), (n,) padded unit-normal obstacle
            half-spaces; n_faces[i] = 0 means no obstacle for vehicle i.
        box_lo, box_hi: (3,) position box (m).
        record: (n, 4) output: min over the steps of the obstacle signed distance (m), number of
            steps inside the obstacle, max penetration depth (m), 1 if the box was left.
    """
    n = state.shape[0]
    lag = math.exp(-dt / p[P_TAU])
    c = _constants(p)
    qd = np.empty(4)
    w_cmd = np.empty(4)
    k1 = np.empty(13)
    k2 = np.empty(13)
    k3 = np.empty(13)
    k4 = np.empty(13)
    tmp = np.empty(13)
    for v in range(n):
        s = state[v]
        f = thrust_cmd[v]
        t_cmd = attitude_command(f[0], f[1], f[2], qd)
        min_sd = np.inf
        inside = 0.0
        pen = 0.0
        left = 0.0
        nf = n_faces[v]
        fdx, fdy, fdz = dist_force[v, 0], dist_force[v, 1], dist_force[v, 2]
        for _ in range(n_sub):
            tx, ty, tz = attitude_torque(s[6:10], s[10:13], qd, p)
            mix(t_cmd, tx, ty, tz, p, w_cmd)
            _motors(s, w_cmd, lag)
            thrust, mx, my, mz = rotor_wrench(s[13:17], p)
            _rigid_body_rk4(s, thrust, mx, my, mz, fdx, fdy, fdz, c, dt, k1, k2, k3, k4, tmp)
            if nf > 0:
                sd = signed_distance_xyz(s[0], s[1], s[2], normals[v], offsets[v], nf)
                if sd < min_sd:
                    min_sd = sd
                if sd < 0.0:
                    inside += 1.0
                    if -sd > pen:
                        pen = -sd
            for i in range(3):
                if s[i] < box_lo[i] or s[i] > box_hi[i]:
                    left = 1.0
        record[v, 0] = min_sd
        record[v, 1] = inside
        record[v, 2] = pen
        record[v, 3] = left


@numba.njit(cache=True)
def advance_open_loop(state, rotor_cmd, dist_force, p, n_sub, dt):
    """Advance by n_sub physics steps with rotor speed commands (n, 4) (rad/s), no inner loop.

    For tests of the bare rigid body and motors (hover, free fall, torque-free rotation).
    """
    lag = math.exp(-dt / p[P_TAU])
    c = _constants(p)
    k1 = np.empty(13)
    k2 = np.empty(13)
    k3 = np.empty(13)
    k4 = np.empty(13)
    tmp = np.empty(13)
    for v in range(state.shape[0]):
        s = state[v]
        fdx, fdy, fdz = dist_force[v, 0], dist_force[v, 1], dist_force[v, 2]
        for _ in range(n_sub):
            _motors(s, rotor_cmd[v], lag)
            thrust, mx, my, mz = rotor_wrench(s[13:17], p)
            _rigid_body_rk4(s, thrust, mx, my, mz, fdx, fdy, fdz, c, dt, k1, k2, k3, k4, tmp)
