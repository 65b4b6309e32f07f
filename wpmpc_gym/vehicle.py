"""The paper's quadrotor in plus configuration: parameter vector, mixer and motor model.

Body frame B: x_B through rotor 1, y_B through rotor 2, z_B along the thrust. Rotors 1 (+x_B)
and 3 (-x_B) spin counter-clockwise seen from above, rotors 2 (+y_B) and 4 (-y_B) clockwise.
Rotor i gives thrust f_i = kf w_i^2 along z_B and a reaction torque -+(kt/kf) f_i about z_B, so

    [T, tau_x, tau_y, tau_z] = M f,   M = [[ 1,  1,  1,  1],
                                           [ 0,  l,  0, -l],
                                           [-l,  0,  l,  0],
                                           [-c,  c, -c,  c]],   c = kt / kf.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .config import VehicleConfig

# Index of each parameter in the flat vector the compiled physics reads.
P_MASS, P_JX, P_JY, P_JZ, P_ARM, P_TAU, P_WMAX, P_KF, P_KT, P_KP, P_KD, P_EMAX, P_G = range(13)
N_PARAMS = 13
# Derived constants appended to the parameters in the compiled kernels' tuples (param_tuple,
# lane_params): computed once per vehicle, so that no physics step divides by a parameter.
(D_INV_MASS, D_INV_JX, D_INV_JY, D_INV_JZ, D_HALF_INV_ARM, D_QUARTER_INV_C, D_INV_KF,
 D_KT_OVER_KF) = range(13, 21)
LANE_DIM = 21


def param_table(v: VehicleConfig, n: int) -> np.ndarray:
    """(n, 13) rows of ``param_vector``: n vehicles of the same model (the batch's ``params``)."""
    return np.tile(param_vector(v), (n, 1))


def hover_speeds(params: np.ndarray) -> np.ndarray:
    """(n,) rotor speeds (rad/s) at which the rotors of each parameter row balance m g."""
    return np.sqrt(params[:, P_MASS] * params[:, P_G] / (4.0 * params[:, P_KF]))


def param_vector(v: VehicleConfig) -> np.ndarray:
    """The (13,) float64 parameter vector of the compiled physics (SI units, w_max in rad/s)."""
    p = np.empty(N_PARAMS)
    p[P_MASS] = v.mass_kg
    p[P_JX:P_JZ + 1] = v.inertia_kg_m2
    p[P_ARM] = v.arm_length_m
    p[P_TAU] = v.motor_time_constant_s
    p[P_WMAX] = v.max_rotor_speed_rpm * 2.0 * math.pi / 60.0
    p[P_KF] = v.thrust_coefficient_n_s2
    p[P_KT] = v.torque_coefficient_n_m_s2
    p[P_KP] = v.attitude_kp_1_s2
    p[P_KD] = v.attitude_kd_1_s
    p[P_EMAX] = v.attitude_error_limit_rad
    p[P_G] = v.gravity_m_s2
    return p


@numba.njit(cache=True, inline="always")
def param_tuple(p):
    """The (13,) parameter vector as a (21,) tuple: the parameters, indexed with the P_*
    constants, then the derived constants D_* (inverses of the mass and inertia, the mixer's
    1 / 2l, 1 / 4c and 1 / kf, c = kt / kf).

    Compiled kernels read the parameters from this tuple rather than from the array: tuple
    elements are registers, so LLVM needs no alias checks against the state arrays and can
    vectorize the physics loop across vehicles.
    """
    return (p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
            1.0 / p[P_MASS], 1.0 / p[P_JX], 1.0 / p[P_JY], 1.0 / p[P_JZ], 0.5 / p[P_ARM],
            0.25 * p[P_KF] / p[P_KT], 1.0 / p[P_KF], p[P_KT] / p[P_KF])


@numba.njit(cache=True, inline="always")
def lane_params(pb, j):
    """Column j of a (LANE_DIM, lanes) block of :func:`param_tuple` columns, as that tuple: each
    SIMD lane of the physics kernel reads its own vehicle's parameters (contiguous across lanes)."""
    return (pb[0, j], pb[1, j], pb[2, j], pb[3, j], pb[4, j], pb[5, j], pb[6, j], pb[7, j],
            pb[8, j], pb[9, j], pb[10, j], pb[11, j], pb[12, j], pb[13, j], pb[14, j], pb[15, j],
            pb[16, j], pb[17, j], pb[18, j], pb[19, j], pb[20, j])


def hover_rotor_speed(v: VehicleConfig) -> float:
    """Rotor speed (rad/s) at which the four rotors balance m g."""
    return math.sqrt(v.mass_kg * v.gravity_m_s2 / (4.0 * v.thrust_coefficient_n_s2))


@numba.njit(cache=True, inline="always")
def mix4(thrust, tx, ty, tz, p):
    """Rotor speed commands (rad/s) for total thrust (N) and body torques (N m), M^-1 above.

    Rotor thrusts are clipped at 0 (rotors do not reverse) and speeds at w_max. Scalar and
    branch-free: the physics kernel vectorizes it across vehicles. ``p``: a :func:`param_tuple`.
    """
    half_inv_l = p[D_HALF_INV_ARM]
    quarter_inv_c = p[D_QUARTER_INV_C]  # 1 / (4 c), c = kt / kf
    inv_kf = p[D_INV_KF]
    w_max = p[P_WMAX]
    f0 = 0.25 * thrust
    f1 = f0 - ty * half_inv_l - tz * quarter_inv_c
    f2 = f0 + tx * half_inv_l + tz * quarter_inv_c
    f3 = f0 + ty * half_inv_l - tz * quarter_inv_c
    f4 = f0 - tx * half_inv_l + tz * quarter_inv_c
    return (min(math.sqrt(max(f1, 0.0) * inv_kf), w_max), min(math.sqrt(max(f2, 0.0) * inv_kf), w_max),
            min(math.sqrt(max(f3, 0.0) * inv_kf), w_max), min(math.sqrt(max(f4, 0.0) * inv_kf), w_max))


@numba.njit(cache=True, inline="always")
def mix(thrust, tx, ty, tz, p, out):
    """Array form of :func:`mix4` for a (13,) parameter vector p: writes the four rotor speed
    commands (rad/s) to out (4,)."""
    out[0], out[1], out[2], out[3] = mix4(thrust, tx, ty, tz, param_tuple(p))


@numba.njit(cache=True, inline="always")
def rotor_wrench(w, p):
    """Total thrust (N, along z_B) and body torques (N m) from rotor speeds w (rad/s)."""
    kf = p[P_KF]
    l = p[P_ARM]
    c = p[P_KT] / p[P_KF]
    f1 = kf * w[0] * w[0]
    f2 = kf * w[1] * w[1]
    f3 = kf * w[2] * w[2]
    f4 = kf * w[3] * w[3]
    return (f1 + f2 + f3 + f4, l * (f2 - f4), l * (f3 - f1), c * (-f1 + f2 - f3 + f4))
