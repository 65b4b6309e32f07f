"""Batched 6-DOF rigid-body physics with motors and the inner loop, compiled with numba.

State of one vehicle, a row of the (n, 17) float64 array ``state``:

    [0:3]   r_G    position of the centre of mass in G (m)
    [3:6]   v_G    velocity in G (m/s)
    [6:10]  q      unit quaternion [w, x, y, z] rotating B -> G (v_G = R(q) v_B)
    [10:13] w_B    body rates in B (rad/s)
    [13:17] w_rot  rotor speeds (rad/s)

Equations (eq. (1) of the paper plus the rotational dynamics):

    r' = v,   m v' = R(q) [0, 0, T]^T + f_d + m g_G,   q' = 1/2 q (x) [0, w_B],
    J w_B' = tau_B - w_B x J w_B,   tau_rot w_rot' = w_cmd - w_rot,

with [T, tau_B] the rotor wrench of the speeds w_rot (``vehicle.py``).

Integration, one physics step of length dt (1 ms by default):

* The inner loop (``attitude.py``) and the mixer run at the start of the step, on the state of
  that instant: a digital attitude controller at the physics rate whose rotor speed commands
  w_cmd are held over the step (zero-order hold) and capped to [0, w_max].
* The motor lag is linear and decoupled from the rigid body, so its exact solution is used at
  the three RK4 stage times: w_rot(t + h) = w_cmd + (w_rot(t) - w_cmd) exp(-h / tau_rot) for
  h = 0, dt/2, dt. The rotor wrench enters each RK4 stage at the rotor speeds of that stage's
  time, so the step is a classical fourth-order step of the full 17-state ODE under a held
  command (measured order 4.0 through motor transients: ``benchmarks.physics``). Holding the
  end-of-step wrench over the step instead, as wpmpc-gym 0.2 did, makes thrust changes act half a
  step early and the integrator first order (``benchmarks/legacy_kernel.py``).
* The quaternion is renormalized after each step. Collision with the polytope and the position
  box are checked after every physics step, so a thin obstacle crossed between two control
  samples is still caught.

Layout of the kernel: vehicles are processed in blocks of ``BLOCK``; inside a block the state is
transposed to structure-of-arrays (vehicle index innermost) and every physics step is one
branch-free loop over the block's vehicles, which LLVM vectorizes across vehicles (SIMD lanes).
Blocks are spread over the cores with ``numba.prange`` when there are at least
``PARALLEL_MIN_VEHICLES`` vehicles (``NUMBA_NUM_THREADS`` caps the threads). No fast-math: every
lane computes exactly what a scalar evaluation would, so the results do not depend on the number
of vehicles, their position in the batch or the number of threads (a test checks bit equality
between the batched and the single env). ``tests/reference_dynamics.py`` is a plain numpy
implementation of the same model that the kernel is checked against.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import threads
from .attitude import attitude_command, attitude_torque_xyz
from .vehicle import P_ARM, P_G, P_JX, P_JY, P_JZ, P_KF, P_KT, P_MASS, P_TAU, P_WMAX, mix4, param_tuple

STATE_DIM = 17
# Columns of the per-step collision record written by ``advance``.
REC_MIN_SIGNED_DIST, REC_INSIDE_STEPS, REC_MAX_PENETRATION, REC_LEFT_BOX = range(4)
REC_DIM = 4
#: Vehicles per SIMD block (8 float64 lanes of an AVX-512 register, two of AVX2).
BLOCK = 8
#: From this many vehicles on, blocks are stepped on all of numba's threads.
PARALLEL_MIN_VEHICLES = 32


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
        threads.ensure()  # numba's pool with the package's wait policy, before its first region
        kernel = _advance_parallel
    else:
        kernel = _advance_serial
    kernel(state, thrust_cmd, dist_force, p, n_sub, dt, normals, offsets, n_faces, box_lo, box_hi,
           record)


@numba.njit(cache=True, error_model="numpy")
def advance_open_loop(state, rotor_cmd, dist_force, p, n_sub, dt):
    """Advance by n_sub physics steps with rotor speed commands (n, 4) (rad/s), no inner loop.

    The entry point of the bare rigid body and motors (hover, free fall, torque-free rotation,
    the convergence order and external cross-checks). Commands and rotor speeds are capped to
    [0, w_max], as the mixer caps them in closed loop.
    """
    p = param_tuple(p)
    w_max = p[P_WMAX]
    lag_half = math.exp(-0.5 * dt / p[P_TAU])
    lag_full = math.exp(-dt / p[P_TAU])
    for v in range(state.shape[0]):
        s = state[v]
        c1, c2, c3, c4 = (min(max(rotor_cmd[v, 0], 0.0), w_max), min(max(rotor_cmd[v, 1], 0.0), w_max),
                          min(max(rotor_cmd[v, 2], 0.0), w_max), min(max(rotor_cmd[v, 3], 0.0), w_max))
        for k in range(13, 17):
            s[k] = min(max(s[k], 0.0), w_max)
        fdx, fdy, fdz = dist_force[v, 0], dist_force[v, 1], dist_force[v, 2]
        for _ in range(n_sub):
            out = _rk4_step(s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10],
                            s[11], s[12], s[13], s[14], s[15], s[16], c1, c2, c3, c4,
                            fdx, fdy, fdz, p, dt, lag_half, lag_full)
            for k in range(STATE_DIM):
                s[k] = out[k]


@numba.njit(cache=True)
def realized_thrust(state, p, out):
    """(n, 3) thrust vector R(q) [0, 0, T]^T in G (N) produced by the current rotor speeds."""
    for v in range(state.shape[0]):
        s = state[v]
        thrust, _, _, _ = _wrench(s[13], s[14], s[15], s[16], p)
        qw, qx, qy, qz = s[6], s[7], s[8], s[9]
        out[v, 0] = 2.0 * (qx * qz + qw * qy) * thrust
        out[v, 1] = 2.0 * (qy * qz - qw * qx) * thrust
        out[v, 2] = (1.0 - 2.0 * (qx * qx + qy * qy)) * thrust


def hover_state(n: int, position: np.ndarray, hover_speed: float) -> np.ndarray:
    """(n, 17) states at rest, level, rotors at the hover speed, at ``position`` (n, 3) or (3,)."""
    s = np.zeros((n, STATE_DIM))
    s[:, 0:3] = position
    s[:, 6] = 1.0
    s[:, 13:17] = hover_speed
    return s
