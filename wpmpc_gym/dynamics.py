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
* The quaternion is renormalized after each step. Collision with every obstacle of the vehicle's
  set and the position box are checked after every physics step, so a thin obstacle crossed between two control
  samples is still caught.

Data: the kernels take the batch's named records (``records.py``): ``Vehicles`` (the states
and each vehicle's own parameter row, so one batch can fly different vehicles), ``ObstacleSet``
(K padded obstacles per vehicle), ``World`` (step and box) and the per-period collision record.

Layout of the kernel: vehicles are processed in blocks of ``BLOCK``; inside a block the state is
transposed to structure-of-arrays (vehicle index innermost) and every physics step is one
branch-free loop over the block's vehicles, which LLVM vectorizes across vehicles (SIMD lanes);
each lane reads its own vehicle's parameters (and their inverses, computed once) from the
block's copy of them.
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
from .records import (  # noqa: F401
    REC_DIM,
    REC_HIT_OBSTACLE,
    REC_INSIDE_STEPS,
    REC_LEFT_BOX,
    REC_MAX_PENETRATION,
    REC_MIN_SIGNED_DIST,
    S_ROTORS,
    STATE_DIM,
    ObstacleSet,
    Vehicles,
    World,
)
from .vehicle import (
    D_INV_JX,
    D_INV_JY,
    D_INV_JZ,
    D_INV_MASS,
    D_KT_OVER_KF,
    LANE_DIM,
    N_PARAMS,
    P_ARM,
    P_G,
    P_JX,
    P_JY,
    P_JZ,
    P_KF,
    P_MASS,
    P_TAU,
    P_WMAX,
    lane_params,
    mix4,
    param_tuple,
)

#: still air: the (w_G, diag(D)) tuple of a step without the air model
_NO_AIR = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

#: Vehicles per SIMD block (8 float64 lanes of an AVX-512 register, two of AVX2).
BLOCK = 8
#: From this many vehicles on, blocks are stepped on all of numba's threads.
PARALLEL_MIN_VEHICLES = 32


@numba.njit(cache=True, inline="always")
def _drag(vx, vy, vz, qw, qx, qy, qz, air):
    """The body drag force in G (N): f = -R D R^T (v - w), air = (w_G (m/s), diag(D) (N s/m))."""
    rx, ry, rz = vx - air[0], vy - air[1], vz - air[2]
    # rotation matrix R(q) (B -> G), rows
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r01 = 2.0 * (qx * qy - qw * qz)
    r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz)
    r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    bx = -air[3] * (r00 * rx + r10 * ry + r20 * rz)  # -D R^T v_air, in B
    by = -air[4] * (r01 * rx + r11 * ry + r21 * rz)
    bz = -air[5] * (r02 * rx + r12 * ry + r22 * rz)
    return (r00 * bx + r01 * by + r02 * bz, r10 * bx + r11 * by + r12 * bz,
            r20 * bx + r21 * by + r22 * bz)


@numba.njit(cache=True, inline="always")
def _deriv(y, wrench, fd, p, air, use_air):
    """Time derivative of the rigid body: y = (v_G, q, w_B) as a 10-tuple (m/s, 1, rad/s).

    wrench = (T along z_B in N, tau_B in N m), fd = f_d in G (N), p the vehicle's parameters;
    with ``use_air`` (a constant at each call site: the branch compiles away), the body drag of
    ``air`` (``_drag``) is added to f_d. Returns (v', q', w_B') as a 10-tuple (the position
    derivative is v, not repeated).
    """
    vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = y
    thrust, tx, ty, tz = wrench
    # multiplications by inverses computed once per vehicle: divisions would dominate the step
    inv_m = p[D_INV_MASS]
    jx, jy, jz = p[P_JX], p[P_JY], p[P_JZ]
    ijx, ijy, ijz = p[D_INV_JX], p[D_INV_JY], p[D_INV_JZ]
    # R(q) e_z * thrust: the third column of the rotation matrix
    ax = 2.0 * (qx * qz + qw * qy) * thrust
    ay = 2.0 * (qy * qz - qw * qx) * thrust
    az = (1.0 - 2.0 * (qx * qx + qy * qy)) * thrust
    fx, fy, fz = fd[0], fd[1], fd[2]
    if use_air:
        dx, dy, dz = _drag(vx, vy, vz, qw, qx, qy, qz, air)
        fx, fy, fz = fx + dx, fy + dy, fz + dz
    dvx = (ax + fx) * inv_m
    dvy = (ay + fy) * inv_m
    dvz = (az + fz) * inv_m - p[P_G]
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
def _stage(y, a, k):
    """y + a k for the 10-tuples of ``_deriv``."""
    return (y[0] + a * k[0], y[1] + a * k[1], y[2] + a * k[2], y[3] + a * k[3], y[4] + a * k[4],
            y[5] + a * k[5], y[6] + a * k[6], y[7] + a * k[7], y[8] + a * k[8], y[9] + a * k[9])


@numba.njit(cache=True, inline="always")
def _wrench(w, p):
    """Rotor wrench (T in N along z_B; tau_B in N m) of rotor speeds w (4-tuple, rad/s):
    vehicle.rotor_wrench."""
    kf = p[P_KF]
    f1 = kf * w[0] * w[0]
    f2 = kf * w[1] * w[1]
    f3 = kf * w[2] * w[2]
    f4 = kf * w[3] * w[3]
    l = p[P_ARM]
    c = p[D_KT_OVER_KF]
    return f1 + f2 + f3 + f4, l * (f2 - f4), l * (f3 - f1), c * (-f1 + f2 - f3 + f4)


@numba.njit(cache=True, inline="always")
def _lag(c, o, lag):
    """Rotor speeds after the exact motor lag: c + (o - c) lag, for 4-tuples."""
    return (c[0] + (o[0] - c[0]) * lag, c[1] + (o[1] - c[1]) * lag,
            c[2] + (o[2] - c[2]) * lag, c[3] + (o[3] - c[3]) * lag)


@numba.njit(cache=True, inline="always", error_model="numpy")
def _rk4_step(x, cmd, fd, p, dt, lag_half, lag_full, air, use_air):
    """One fourth-order step of the 17 states x (tuple, columns S_*) under held rotor commands
    cmd (4-tuple, rad/s) and the disturbance fd (3-tuple, N, G); with ``use_air``, the body
    drag in the wind of ``air`` (6-tuple: w_G, diag(D)) at every stage.

    The rotor speeds at t, t + dt/2 and t + dt are the motor lag's exact solution; each RK4 stage
    uses the wrench of its own time. Returns the 17 new states, the quaternion renormalized.
    """
    rx, ry, rz = x[0], x[1], x[2]
    y = (x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12])
    o = (x[13], x[14], x[15], x[16])
    half = _lag(cmd, o, lag_half)
    end = _lag(cmd, o, lag_full)
    w0, wh, w1 = _wrench(o, p), _wrench(half, p), _wrench(end, p)
    a = 0.5 * dt
    k1 = _deriv(y, w0, fd, p, air, use_air)  # at t
    y2 = _stage(y, a, k1)
    k2 = _deriv(y2, wh, fd, p, air, use_air)  # at t + dt/2
    y3 = _stage(y, a, k2)
    k3 = _deriv(y3, wh, fd, p, air, use_air)  # at t + dt/2
    y4 = _stage(y, dt, k3)
    k4 = _deriv(y4, w1, fd, p, air, use_air)  # at t + dt
    b = dt / 6.0
    # the position's stage derivatives are the stage velocities
    rx += b * (y[0] + 2.0 * y2[0] + 2.0 * y3[0] + y4[0])
    ry += b * (y[1] + 2.0 * y2[1] + 2.0 * y3[1] + y4[1])
    rz += b * (y[2] + 2.0 * y2[2] + 2.0 * y3[2] + y4[2])
    vx = y[0] + b * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
    vy = y[1] + b * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
    vz = y[2] + b * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
    qw = y[3] + b * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3])
    qx = y[4] + b * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4])
    qy = y[5] + b * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5])
    qz = y[6] + b * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6])
    wx = y[7] + b * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7])
    wy = y[8] + b * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8])
    wz = y[9] + b * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9])
    inv_n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    return (rx, ry, rz, vx, vy, vz, qw * inv_n, qx * inv_n, qy * inv_n, qz * inv_n, wx, wy, wz,
            end[0], end[1], end[2], end[3])


@numba.njit(cache=True, inline="always")
def _load(x, j):
    """Lane j of a (17, BLOCK) structure-of-arrays state block as a tuple."""
    return (x[0, j], x[1, j], x[2, j], x[3, j], x[4, j], x[5, j], x[6, j], x[7, j], x[8, j],
            x[9, j], x[10, j], x[11, j], x[12, j], x[13, j], x[14, j], x[15, j], x[16, j])


@numba.njit(cache=True, inline="always")
def _store(x, j, s):
    # unrolled: a loop over the tuple would keep LLVM from vectorizing the loop over lanes
    x[0, j], x[1, j], x[2, j], x[3, j], x[4, j], x[5, j] = s[0], s[1], s[2], s[3], s[4], s[5]
    x[6, j], x[7, j], x[8, j], x[9, j] = s[6], s[7], s[8], s[9]
    x[10, j], x[11, j], x[12, j] = s[10], s[11], s[12]
    x[13, j], x[14, j], x[15, j], x[16, j] = s[13], s[14], s[15], s[16]


@numba.njit(cache=True, inline="always", error_model="numpy")
def _lane_step(x, j, pb, qd, t_cmd, fd, dt, lag_half, lag_full, air, use_air):
    """One physics step of lane j of a block (structure of arrays x, parameter columns pb): the
    inner loop, the mixer and the RK4 step; ``use_air`` a constant at each call site."""
    p = lane_params(pb, j)
    s = _load(x, j)
    tx, ty, tz = attitude_torque_xyz(s[6], s[7], s[8], s[9], s[10], s[11], s[12],
                                     qd[0, j], qd[1, j], qd[2, j], qd[3, j], p)
    cmd = mix4(t_cmd[j], tx, ty, tz, p)
    _store(x, j, _rk4_step(s, cmd, (fd[0, j], fd[1, j], fd[2, j]), p, dt, lag_half[j], lag_full[j],
                           air, use_air))


@numba.njit(cache=True, error_model="numpy")
def _advance_block(vehicles, thrust_cmd, dist_force, air, obstacles, world, record, v0, v1):
    """``advance`` for vehicles v0 <= v < v1 (at most BLOCK), in structure-of-arrays form."""
    state, params = vehicles.state, vehicles.params
    m = v1 - v0
    use_air = air.shape[0] > 0
    ab = np.zeros((6, BLOCK))  # each lane's wind (m/s, G) and drag coefficients (N s/m, B)
    if use_air:
        for j in range(m):
            for k in range(6):
                ab[k, j] = air[v0 + j, k]
    dt = world.dt
    n_slots, n_face_max = obstacles.normals.shape[1], obstacles.normals.shape[2]
    x = np.empty((STATE_DIM, BLOCK))  # the block's states, vehicle index innermost
    pb = np.empty((LANE_DIM, BLOCK))  # the block's param_tuple columns, one per lane
    lag_half = np.empty(BLOCK)        # exp(-h / tau_rot) of each lane at h = dt/2, dt
    lag_full = np.empty(BLOCK)
    qd = np.empty((4, BLOCK))         # desired attitude, held over the control period
    t_cmd = np.empty(BLOCK)           # thrust magnitude command (N)
    fd = np.empty((3, BLOCK))
    nrm = np.zeros((n_slots, n_face_max, 3, BLOCK))
    off = np.zeros((n_slots, n_face_max, BLOCK))
    nf = np.empty((n_slots, BLOCK), dtype=np.int64)
    min_sd = np.full(BLOCK, np.inf)
    inside = np.zeros(BLOCK)
    pen = np.zeros(BLOCK)
    left = np.zeros(BLOCK)
    sd = np.empty(BLOCK)
    sd_step = np.empty(BLOCK)   # min over the obstacles of their signed distances
    depth = np.empty(BLOCK)     # deepest penetration over the obstacles (0 outside all)
    deepest = np.empty(BLOCK)   # ... and the slot of that obstacle
    hit = np.full(BLOCK, -1.0)  # slot of the deepest penetration over the period
    # With several obstacles, only those within reach of the period are checked at every physics
    # step: an obstacle whose signed distance at the start exceeds the most the vehicle can move
    # in the period (|v| T + a_max T^2 / 2, a_max = (4 kf w_max^2 + |f_d|) / m + g; the signed
    # distance of unit-normal faces is 1-Lipschitz) cannot be entered in it, and contributes its
    # start distance to the record's minimum. One obstacle: always checked (the record exact).
    active = np.ones((n_slots, BLOCK), dtype=np.bool_)
    block_active = np.ones(n_slots, dtype=np.bool_)
    q_tmp = np.empty(4)
    for j in range(m):
        v = v0 + j
        pt = param_tuple(params[v])
        for k in range(LANE_DIM):
            pb[k, j] = pt[k]
        w_max = pb[P_WMAX, j]
        lag_half[j] = math.exp(-0.5 * dt / pb[P_TAU, j])
        lag_full[j] = math.exp(-dt / pb[P_TAU, j])
        for k in range(STATE_DIM):
            x[k, j] = state[v, k]
        for k in range(S_ROTORS, STATE_DIM):  # rotor speeds live in [0, w_max]
            x[k, j] = min(max(x[k, j], 0.0), w_max)
        f = thrust_cmd[v]
        t_cmd[j] = attitude_command(f[0], f[1], f[2], q_tmp)
        for k in range(4):
            qd[k, j] = q_tmp[k]
        for k in range(3):
            fd[k, j] = dist_force[v, k]
        for o in range(n_slots):
            nf[o, j] = obstacles.n_faces[v, o]
            for i in range(n_face_max):
                off[o, i, j] = obstacles.offsets[v, o, i]
                for k in range(3):
                    nrm[o, i, k, j] = obstacles.normals[v, o, i, k]
    if n_slots > 1:
        period = world.n_sub * dt
        for o in range(n_slots):
            block_active[o] = False
        for j in range(m):
            speed = math.sqrt(x[3, j] ** 2 + x[4, j] ** 2 + x[5, j] ** 2)
            push = math.sqrt(fd[0, j] ** 2 + fd[1, j] ** 2 + fd[2, j] ** 2)
            w_max = pb[P_WMAX, j]
            a_max = (4.0 * pb[P_KF, j] * w_max * w_max + push) * pb[D_INV_MASS, j] + pb[P_G, j]
            reach = speed * period + 0.5 * a_max * period * period + 1e-6
            for o in range(n_slots):
                sd0 = -np.inf
                for i in range(nf[o, j]):
                    sd0 = max(sd0, nrm[o, i, 0, j] * x[0, j] + nrm[o, i, 1, j] * x[1, j]
                              + nrm[o, i, 2, j] * x[2, j] - off[o, i, j])
                active[o, j] = nf[o, j] > 0 and sd0 <= reach
                if nf[o, j] > 0 and not active[o, j]:
                    min_sd[j] = min(min_sd[j], sd0)
                block_active[o] = block_active[o] or active[o, j]
    for _ in range(world.n_sub):
        # the physics step: one branch-free loop over the block's vehicles (SIMD across them)
        if use_air:  # the same loop with the body drag in each lane's wind
            for j in range(m):
                _lane_step(x, j, pb, qd, t_cmd, fd, dt, lag_half, lag_full,
                           (ab[0, j], ab[1, j], ab[2, j], ab[3, j], ab[4, j], ab[5, j]), True)
        else:
            for j in range(m):
                _lane_step(x, j, pb, qd, t_cmd, fd, dt, lag_half, lag_full, _NO_AIR, False)
        # collision record: signed distance max_i(Theta_i r - theta_i) of each obstacle
        for j in range(m):
            sd_step[j] = np.inf
            depth[j] = 0.0
            deepest[j] = -1.0
        for o in range(n_slots):
            if not block_active[o]:
                continue  # out of every lane's reach this period
            for j in range(m):
                sd[j] = -np.inf
            for i in range(n_face_max):
                for j in range(m):
                    val = (nrm[o, i, 0, j] * x[0, j] + nrm[o, i, 1, j] * x[1, j]
                           + nrm[o, i, 2, j] * x[2, j] - off[o, i, j])
                    if i < nf[o, j] and val > sd[j]:
                        sd[j] = val
            for j in range(m):
                if active[o, j] and nf[o, j] > 0:
                    sd_step[j] = min(sd_step[j], sd[j])
                    if -sd[j] > depth[j]:
                        depth[j] = -sd[j]
                        deepest[j] = o
        for j in range(m):
            min_sd[j] = min(min_sd[j], sd_step[j])
            if sd_step[j] < 0.0:
                inside[j] += 1.0
                if depth[j] > pen[j]:
                    pen[j] = depth[j]
                    hit[j] = deepest[j]
            for k in range(3):
                if x[k, j] < world.box_lo[k] or x[k, j] > world.box_hi[k]:
                    left[j] = 1.0
    for j in range(m):
        v = v0 + j
        for k in range(STATE_DIM):
            state[v, k] = x[k, j]
        record[v, REC_MIN_SIGNED_DIST] = min_sd[j]
        record[v, REC_INSIDE_STEPS] = inside[j]
        record[v, REC_MAX_PENETRATION] = pen[j]
        record[v, REC_LEFT_BOX] = left[j]
        record[v, REC_HIT_OBSTACLE] = hit[j]


@numba.njit(cache=True)
def _advance_serial(vehicles, thrust_cmd, dist_force, air, obstacles, world, record):
    n = vehicles.state.shape[0]
    for b in range((n + BLOCK - 1) // BLOCK):
        _advance_block(vehicles, thrust_cmd, dist_force, air, obstacles, world, record,
                       b * BLOCK, min(n, (b + 1) * BLOCK))


@numba.njit(cache=True, parallel=True)
def _advance_parallel(vehicles, thrust_cmd, dist_force, air, obstacles, world, record):
    n = vehicles.state.shape[0]
    for b in numba.prange((n + BLOCK - 1) // BLOCK):
        _advance_block(vehicles, thrust_cmd, dist_force, air, obstacles, world, record,
                       b * BLOCK, min(n, (b + 1) * BLOCK))


#: ``advance``'s air argument for still air and no drag: the kernels take the drag-free path
NO_AIR = np.zeros((0, 6))


def advance(vehicles: Vehicles, thrust_cmd: np.ndarray, dist_force: np.ndarray,
            obstacles: ObstacleSet, world: World, record: np.ndarray,
            air: np.ndarray = NO_AIR) -> None:
    """Advance every vehicle by ``world.n_sub`` physics steps of ``world.dt`` s under the inner loop.

    Args:
        vehicles: the states (n, 17), updated in place, and each vehicle's parameters (n, P).
        thrust_cmd: (n, 3) commanded thrust vectors f_bar in G (N), held over the n_sub steps;
            f_bar must be non-zero (the env clips it to a box with f_z >= f_min,z > 0).
        dist_force: (n, 3) disturbance forces f_d in G (N).
        air: (n, 6) each vehicle's wind w_G (m/s) and body drag coefficients diag(D) (N s/m),
            held over the period: the drag f_G = -R D R^T (v_G - w_G) acts at every RK4 stage;
            ``NO_AIR`` ((0, 6), the default): no drag term at all (bit for bit the drag-free
            physics).
        obstacles: each vehicle's K padded obstacles; a slot with n_faces 0 is empty.
        world: physics step, steps per call and the position box.
        record: (n, REC_DIM) output (``records.REC_*``): min over the steps of the signed
            distance to the nearest obstacle (m), number of steps inside any obstacle, max
            penetration depth (m), 1 if the box was left, the slot of the obstacle of the deepest
            penetration (-1: none entered).
    """
    if vehicles.state.shape[0] >= PARALLEL_MIN_VEHICLES:
        threads.ensure()  # numba's pool with the package's wait policy, before its first region
        kernel = _advance_parallel
    else:
        kernel = _advance_serial
    if air.shape[0] not in (0, vehicles.state.shape[0]) or air.shape[1:] != (6,):
        raise ValueError(f"air must be (n, 6) or NO_AIR, got shape {air.shape}")
    kernel(vehicles, thrust_cmd, dist_force, air, obstacles, world, record)


@numba.njit(cache=True, error_model="numpy")
def advance_open_loop(vehicles, rotor_cmd, dist_force, n_sub, dt):
    """Advance by n_sub physics steps with rotor speed commands (n, 4) (rad/s), no inner loop.

    The entry point of the bare rigid body and motors (hover, free fall, torque-free rotation,
    the convergence order and external cross-checks). Commands and rotor speeds are capped to
    [0, w_max], as the mixer caps them in closed loop.
    """
    for v in range(vehicles.state.shape[0]):
        s = vehicles.state[v]
        p = param_tuple(vehicles.params[v])
        w_max = p[P_WMAX]
        lag_half = math.exp(-0.5 * dt / p[P_TAU])
        lag_full = math.exp(-dt / p[P_TAU])
        cmd = (min(max(rotor_cmd[v, 0], 0.0), w_max), min(max(rotor_cmd[v, 1], 0.0), w_max),
               min(max(rotor_cmd[v, 2], 0.0), w_max), min(max(rotor_cmd[v, 3], 0.0), w_max))
        for k in range(S_ROTORS, STATE_DIM):
            s[k] = min(max(s[k], 0.0), w_max)
        fd = (dist_force[v, 0], dist_force[v, 1], dist_force[v, 2])
        for _ in range(n_sub):
            out = _rk4_step((s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10],
                             s[11], s[12], s[13], s[14], s[15], s[16]), cmd, fd, p, dt,
                            lag_half, lag_full, _NO_AIR, False)
            for k in range(STATE_DIM):
                s[k] = out[k]


@numba.njit(cache=True)
def realized_thrust(vehicles, out):
    """(n, 3) thrust vector R(q) [0, 0, T]^T in G (N) produced by the current rotor speeds."""
    for v in range(vehicles.state.shape[0]):
        s = vehicles.state[v]
        p = param_tuple(vehicles.params[v])
        thrust, _, _, _ = _wrench((s[13], s[14], s[15], s[16]), p)
        qw, qx, qy, qz = s[6], s[7], s[8], s[9]
        out[v, 0] = 2.0 * (qx * qz + qw * qy) * thrust
        out[v, 1] = 2.0 * (qy * qz - qw * qx) * thrust
        out[v, 2] = (1.0 - 2.0 * (qx * qx + qy * qy)) * thrust


def hover_state(n: int, position: np.ndarray, hover_speed: float | np.ndarray) -> np.ndarray:
    """(n, 17) states at rest, level, rotors at the hover speed ((), or (n,) rad/s), at
    ``position`` (n, 3) or (3,)."""
    s = np.zeros((n, STATE_DIM))
    s[:, 0:3] = position
    s[:, 6] = 1.0
    s[:, 13:17] = np.reshape(hover_speed, (-1, 1))
    return s


def vehicles(state: np.ndarray, params: np.ndarray) -> Vehicles:
    """A ``Vehicles`` record over ``state`` (n, 17) (the same array, updated in place by the
    kernels) with parameter rows ``params`` (n, P), or one (P,) row for every vehicle."""
    n = state.shape[0]
    table = np.ascontiguousarray(np.broadcast_to(np.asarray(params, dtype=float), (n, N_PARAMS)))
    hover = np.zeros((n, 3))
    hover[:, 2] = table[:, P_MASS] * table[:, P_G]
    return Vehicles(state, table, hover)
