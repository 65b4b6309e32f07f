"""The physics kernel as it was before per-vehicle parameters and obstacle sets (wpmpc-gym at
commit 126e0c9: one (13,) parameter vector shared by the batch, held in registers, and one
padded obstacle per vehicle), frozen here so that ``benchmarks.physics`` measures today's
per-vehicle kernel against it side by side in one run. Not used by the package.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from wpmpc_gym import threads
from wpmpc_gym.attitude import attitude_command, attitude_torque_xyz
from wpmpc_gym.vehicle import P_ARM, P_G, P_JX, P_JY, P_JZ, P_KF, P_KT, P_MASS, P_TAU, P_WMAX

STATE_DIM = 17
REC_MIN_SIGNED_DIST, REC_INSIDE_STEPS, REC_MAX_PENETRATION, REC_LEFT_BOX = range(4)
BLOCK = 8
PARALLEL_MIN_VEHICLES = 32


@numba.njit(cache=True, inline="always")
def param_tuple(p):
    """The parameter vector as a tuple, indexed with the same P_* constants.

    Compiled kernels read the parameters from this tuple rather than from the array: tuple
    elements are registers, so LLVM needs no alias checks against the state arrays and can
    vectorize the physics loop across vehicles.
    """
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12])


@numba.njit(cache=True, inline="always")
def mix4(thrust, tx, ty, tz, p):
    """Rotor speed commands (rad/s) for total thrust (N) and body torques (N m), M^-1 above.

    Rotor thrusts are clipped at 0 (rotors do not reverse) and speeds at w_max. Scalar and
    branch-free: the physics kernel vectorizes it across vehicles.
    """
    half_inv_l = 0.5 / p[P_ARM]
    quarter_inv_c = 0.25 * p[P_KF] / p[P_KT]  # 1 / (4 c), c = kt / kf
    inv_kf = 1.0 / p[P_KF]
    w_max = p[P_WMAX]
    f0 = 0.25 * thrust
    f1 = f0 - ty * half_inv_l - tz * quarter_inv_c
    f2 = f0 + tx * half_inv_l + tz * quarter_inv_c
    f3 = f0 + ty * half_inv_l - tz * quarter_inv_c
    f4 = f0 - tx * half_inv_l + tz * quarter_inv_c
    return (min(math.sqrt(max(f1, 0.0) * inv_kf), w_max), min(math.sqrt(max(f2, 0.0) * inv_kf), w_max),
            min(math.sqrt(max(f3, 0.0) * inv_kf), w_max), min(math.sqrt(max(f4, 0.0) * inv_kf), w_max))


@numba.njit(cache=True, inline="always")
def _deriv(vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, thrust, tx, ty, tz, fdx, fdy, fdz, p):
    """Time derivative of the 13 rigid-body states (position derivative = v, not repeated).

    Returns (v', q', w_B') as 10 scalars for the state (v, q, w_B) under the rotor wrench
    (thrust along z_B in N, torques tau_B in N m) and the disturbance f_d in G (N).
    """
    # multiplications by inverses (hoisted out of the loops): divisions would dominate the step
    inv_m = 1.0 / p[P_MASS]
    jx, jy, jz = p[P_JX], p[P_JY], p[P_JZ]
    ijx, ijy, ijz = 1.0 / jx, 1.0 / jy, 1.0 / jz
    # R(q) e_z * thrust: the third column of the rotation matrix
    ax = 2.0 * (qx * qz + qw * qy) * thrust
    ay = 2.0 * (qy * qz - qw * qx) * thrust
    az = (1.0 - 2.0 * (qx * qx + qy * qy)) * thrust
    dvx = (ax + fdx) * inv_m
    dvy = (ay + fdy) * inv_m
    dvz = (az + fdz) * inv_m - p[P_G]
    dqw = 0.5 * (-qx * wx - qy * wy - qz * wz)
    dqx = 0.5 * (qw * wx + qy * wz - qz * wy)
    dqy = 0.5 * (qw * wy - qx * wz + qz * wx)
    dqz = 0.5 * (qw * wz + qx * wy - qy * wx)
    # J w' = tau - w x J w (J diagonal)
    dwx = (tx - (wy * jz * wz - wz * jy * wy)) * ijx
    dwy = (ty - (wz * jx * wx - wx * jz * wz)) * ijy
    dwz = (tz - (wx * jy * wy - wy * jx * wx)) * ijz
    return dvx, dvy, dvz, dqw, dqx, dqy, dqz, dwx, dwy, dwz


@numba.njit(cache=True, inline="always")
def _wrench(w1, w2, w3, w4, p):
    """Rotor wrench (T in N along z_B; tau_B in N m) of rotor speeds (rad/s): vehicle.rotor_wrench."""
    kf = p[P_KF]
    f1 = kf * w1 * w1
    f2 = kf * w2 * w2
    f3 = kf * w3 * w3
    f4 = kf * w4 * w4
    l = p[P_ARM]
    c = p[P_KT] / kf
    return f1 + f2 + f3 + f4, l * (f2 - f4), l * (f3 - f1), c * (-f1 + f2 - f3 + f4)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rk4_step(rx, ry, rz, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, o1, o2, o3, o4,
              c1, c2, c3, c4, fdx, fdy, fdz, p, dt, lag_half, lag_full):
    """One fourth-order step of the 17 states under held rotor commands c1..c4 (rad/s).

    The rotor speeds at t, t + dt/2 and t + dt are the motor lag's exact solution; each RK4 stage
    uses the wrench of its own time. Returns the 17 new states, the quaternion renormalized.
    """
    h1, h2, h3, h4 = (c1 + (o1 - c1) * lag_half, c2 + (o2 - c2) * lag_half,
                      c3 + (o3 - c3) * lag_half, c4 + (o4 - c4) * lag_half)
    e1, e2, e3, e4 = (c1 + (o1 - c1) * lag_full, c2 + (o2 - c2) * lag_full,
                      c3 + (o3 - c3) * lag_full, c4 + (o4 - c4) * lag_full)
    t0, x0, y0, z0 = _wrench(o1, o2, o3, o4, p)
    th, xh, yh, zh = _wrench(h1, h2, h3, h4, p)
    t1, x1, y1, z1 = _wrench(e1, e2, e3, e4, p)
    a = 0.5 * dt
    # stage 1 at t
    k1 = _deriv(vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, t0, x0, y0, z0, fdx, fdy, fdz, p)
    # stage 2 at t + dt/2
    v2x, v2y, v2z = vx + a * k1[0], vy + a * k1[1], vz + a * k1[2]
    k2 = _deriv(v2x, v2y, v2z, qw + a * k1[3], qx + a * k1[4], qy + a * k1[5], qz + a * k1[6],
                wx + a * k1[7], wy + a * k1[8], wz + a * k1[9], th, xh, yh, zh, fdx, fdy, fdz, p)
    # stage 3 at t + dt/2
    v3x, v3y, v3z = vx + a * k2[0], vy + a * k2[1], vz + a * k2[2]
    k3 = _deriv(v3x, v3y, v3z, qw + a * k2[3], qx + a * k2[4], qy + a * k2[5], qz + a * k2[6],
                wx + a * k2[7], wy + a * k2[8], wz + a * k2[9], th, xh, yh, zh, fdx, fdy, fdz, p)
    # stage 4 at t + dt
    v4x, v4y, v4z = vx + dt * k3[0], vy + dt * k3[1], vz + dt * k3[2]
    k4 = _deriv(v4x, v4y, v4z, qw + dt * k3[3], qx + dt * k3[4], qy + dt * k3[5], qz + dt * k3[6],
                wx + dt * k3[7], wy + dt * k3[8], wz + dt * k3[9], t1, x1, y1, z1, fdx, fdy, fdz, p)
    b = dt / 6.0
    # the position's stage derivatives are the stage velocities
    rx += b * (vx + 2.0 * v2x + 2.0 * v3x + v4x)
    ry += b * (vy + 2.0 * v2y + 2.0 * v3y + v4y)
    rz += b * (vz + 2.0 * v2z + 2.0 * v3z + v4z)
    vx += b * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    vy += b * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    vz += b * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
    qw += b * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    qx += b * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
    qy += b * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    qz += b * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6])
    wx += b * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7])
    wy += b * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8])
    wz += b * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9])
    inv_n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return (rx, ry, rz, vx, vy, vz, qw * inv_n, qx * inv_n, qy * inv_n, qz * inv_n, wx, wy, wz,
            e1, e2, e3, e4)


@numba.njit(cache=True, error_model="numpy")
def _advance_block(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces,
                   box_lo, box_hi, record, v0, v1):
    """``advance`` for vehicles v0 <= v < v1 (at most BLOCK), in structure-of-arrays form."""
    m = v1 - v0
    p = param_tuple(p)  # registers, not memory: see vehicle.param_tuple
    n_face_max = normals.shape[1]
    w_max = p[P_WMAX]
    lag_half = math.exp(-0.5 * dt / p[P_TAU])
    lag_full = math.exp(-dt / p[P_TAU])
    x = np.empty((STATE_DIM, BLOCK))  # the block's states, vehicle index innermost
    qd = np.empty((4, BLOCK))         # desired attitude, held over the control period
    t_cmd = np.empty(BLOCK)           # thrust magnitude command (N)
    fd = np.empty((3, BLOCK))
    nrm = np.zeros((n_face_max, 3, BLOCK))
    off = np.zeros((n_face_max, BLOCK))
    nf = np.empty(BLOCK, dtype=np.int64)
    min_sd = np.full(BLOCK, np.inf)
    inside = np.zeros(BLOCK)
    pen = np.zeros(BLOCK)
    left = np.zeros(BLOCK)
    sd = np.empty(BLOCK)
    q_tmp = np.empty(4)
    for j in range(m):
        v = v0 + j
        for k in range(STATE_DIM):
            x[k, j] = state[v, k]
        for k in range(13, 17):  # rotor speeds live in [0, w_max]
            x[k, j] = min(max(x[k, j], 0.0), w_max)
        f = thrust_cmd[v]
        t_cmd[j] = attitude_command(f[0], f[1], f[2], q_tmp)
        for k in range(4):
            qd[k, j] = q_tmp[k]
        for k in range(3):
            fd[k, j] = dist_force[v, k]
        nf[j] = n_faces[v]
        for i in range(n_face_max):
            off[i, j] = offsets[v, i]
            for k in range(3):
                nrm[i, k, j] = normals[v, i, k]
    for _ in range(n_sub):
        # the physics step: one branch-free loop over the block's vehicles (SIMD across them)
        for j in range(m):
            qw, qx, qy, qz = x[6, j], x[7, j], x[8, j], x[9, j]
            wx, wy, wz = x[10, j], x[11, j], x[12, j]
            tx, ty, tz = attitude_torque_xyz(qw, qx, qy, qz, wx, wy, wz,
                                             qd[0, j], qd[1, j], qd[2, j], qd[3, j], p)
            c1, c2, c3, c4 = mix4(t_cmd[j], tx, ty, tz, p)
            s = _rk4_step(x[0, j], x[1, j], x[2, j], x[3, j], x[4, j], x[5, j],
                          qw, qx, qy, qz, wx, wy, wz, x[13, j], x[14, j], x[15, j], x[16, j],
                          c1, c2, c3, c4, fd[0, j], fd[1, j], fd[2, j], p, dt, lag_half, lag_full)
            # unrolled: a loop over the tuple would keep LLVM from vectorizing the loop over j
            x[0, j], x[1, j], x[2, j], x[3, j], x[4, j], x[5, j] = s[0], s[1], s[2], s[3], s[4], s[5]
            x[6, j], x[7, j], x[8, j], x[9, j] = s[6], s[7], s[8], s[9]
            x[10, j], x[11, j], x[12, j] = s[10], s[11], s[12]
            x[13, j], x[14, j], x[15, j], x[16, j] = s[13], s[14], s[15], s[16]
        # collision record: signed distance max_i(Theta_i r - theta_i) over the vehicle's faces
        for j in range(m):
            sd[j] = -np.inf
        for i in range(n_face_max):
            for j in range(m):
                val = nrm[i, 0, j] * x[0, j] + nrm[i, 1, j] * x[1, j] + nrm[i, 2, j] * x[2, j] - off[i, j]
                if i < nf[j] and val > sd[j]:
                    sd[j] = val
        for j in range(m):
            if nf[j] > 0:
                min_sd[j] = min(min_sd[j], sd[j])
                if sd[j] < 0.0:
                    inside[j] += 1.0
                    pen[j] = max(pen[j], -sd[j])
            for k in range(3):
                if x[k, j] < box_lo[k] or x[k, j] > box_hi[k]:
                    left[j] = 1.0
    for j in range(m):
        v = v0 + j
        for k in range(STATE_DIM):
            state[v, k] = x[k, j]
        record[v, REC_MIN_SIGNED_DIST] = min_sd[j]
        record[v, REC_INSIDE_STEPS] = inside[j]
        record[v, REC_MAX_PENETRATION] = pen[j]
        record[v, REC_LEFT_BOX] = left[j]


@numba.njit(cache=True)
def _advance_serial(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces,
                    box_lo, box_hi, record):
    n = state.shape[0]
    for b in range((n + BLOCK - 1) // BLOCK):
        _advance_block(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces,
                       box_lo, box_hi, record, b * BLOCK, min(n, (b + 1) * BLOCK))


@numba.njit(cache=True, parallel=True)
def _advance_parallel(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces,
                      box_lo, box_hi, record):
    n = state.shape[0]
    for b in numba.prange((n + BLOCK - 1) // BLOCK):
        _advance_block(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces,
                       box_lo, box_hi, record, b * BLOCK, min(n, (b + 1) * BLOCK))


def advance(state: np.ndarray, thrust_cmd: np.ndarray, dist_force: np.ndarray, p: np.ndarray,
            n_sub: int, dt: float, normals: np.ndarray, offsets: np.ndarray, n_faces: np.ndarray,
            box_lo: np.ndarray, box_hi: np.ndarray, record: np.ndarray) -> None:
    """Advance every vehicle by ``n_sub`` physics steps of ``dt`` s under the inner loop.

    Args:
        state: (n, 17) float64 states, updated in place.
        thrust_cmd: (n, 3) commanded thrust vectors f_bar in G (N), held over the n_sub steps;
            f_bar must be non-zero (the env clips it to a box with f_z >= f_min,z > 0).
        dist_force: (n, 3) disturbance forces f_d in G (N).
        p: (13,) vehicle parameter vector (vehicle.param_vector).
        normals, offsets, n_faces: (n, F, 3), (n, F), (n,) padded unit-normal obstacle
            half-spaces; n_faces[i] = 0 means no obstacle for vehicle i.
        box_lo, box_hi: (3,) position box (m).
        record: (n, 4) output: min over the steps of the obstacle signed distance (m), number of
            steps inside the obstacle, max penetration depth (m), 1 if the box was left.
    """
    if state.shape[0] >= PARALLEL_MIN_VEHICLES:
        threads.ensure()
        kernel = _advance_parallel
    else:
        kernel = _advance_serial
    kernel(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces, box_lo, box_hi,
           record)
