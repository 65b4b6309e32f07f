"""Inner loop: ground-frame thrust vector command -> thrust magnitude + attitude -> torques.

The paper defers this step to Prado and Santos (2014); the standard forms used here are:

* Thrust magnitude command ``T_c = |f_bar|`` (N).
* Attitude command ``R_d = [b1 b2 b3]`` with ``b3 = f_bar / |f_bar|`` (the thrust direction in G),
  yaw held at 0: ``b2 = b3 x e_x / |b3 x e_x|``, ``b1 = b2 x b3``. With f_min,z > 0 and a bounded
  tilt, b3 is never parallel to e_x.
* Attitude error (body frame B) from the error quaternion ``q_e = q_d^* (x) q``:
  ``e = 2 sgn(q_e,w) q_e,vec`` (the rotation vector for small errors, shortest way round).
* Saturated PD law, gains read as J-scaled (poles at -4 +- 2j for Kp = 20, Kd = 8):
  ``tau_B = J (-Kp sat(e) - Kd w_B)``, ``sat(e) = e min(1, e_max / |e|)``.
"""

from __future__ import annotations

import math

import numba

from .vehicle import P_EMAX, P_JX, P_JY, P_JZ, P_KD, P_KP


@numba.njit(cache=True)
def attitude_command(fx, fy, fz, out_q):
    """Desired attitude quaternion [w, x, y, z] (B_d -> G, yaw 0) for the thrust vector; returns |f|."""
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    b3x, b3y, b3z = fx / n, fy / n, fz / n
    # b2 = b3 x e_x = (0, b3z, -b3y) normalized
    s = math.sqrt(b3z * b3z + b3y * b3y)
    b2x, b2y, b2z = 0.0, b3z / s, -b3y / s
    # b1 = b2 x b3
    b1x = b2y * b3z - b2z * b3y
    b1y = b2z * b3x - b2x * b3z
    b1z = b2x * b3y - b2y * b3x
    rotation_to_quaternion(b1x, b2x, b3x, b1y, b2y, b3y, b1z, b2z, b3z, out_q)
    return n


@numba.njit(cache=True, inline="always")
def rotation_to_quaternion(r00, r01, r02, r10, r11, r12, r20, r21, r22, q):
    """Shepperd's method: unit quaternion [w, x, y, z] with w >= 0 for a rotation matrix."""
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q[0] = 0.25 * s
        q[1] = (r21 - r12) / s
        q[2] = (r02 - r20) / s
        q[3] = (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q[0] = (r21 - r12) / s
        q[1] = 0.25 * s
        q[2] = (r01 + r10) / s
        q[3] = (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q[0] = (r02 - r20) / s
        q[1] = (r01 + r10) / s
        q[2] = 0.25 * s
        q[3] = (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q[0] = (r10 - r01) / s
        q[1] = (r02 + r20) / s
        q[2] = (r12 + r21) / s
        q[3] = 0.25 * s
    if q[0] < 0.0:
        for i in range(4):
            q[i] = -q[i]


@numba.njit(cache=True, inline="always", error_model="numpy")
def attitude_torque_xyz(qw, qx, qy, qz, wx, wy, wz, dw, dx, dy, dz, p):
    """Saturated PD torque (N m, frame B) driving attitude q with body rates w_B to q_d.

    Scalar, branch-free form (the physics kernel vectorizes it across vehicles): q and q_d are
    [w, x, y, z] quaternions B -> G, w_B in rad/s.
    """
    # q_e = conj(q_d) (x) q
    ew = dw * qw + dx * qx + dy * qy + dz * qz
    ex = dw * qx - dx * qw - dy * qz + dz * qy
    ey = dw * qy + dx * qz - dy * qw - dz * qx
    ez = dw * qz - dx * qy + dy * qx - dz * qw
    sg = math.copysign(2.0, ew)  # e = 2 sgn(q_e,w) q_e,vec: the shortest way round (branch-free)
    ex *= sg
    ey *= sg
    ez *= sg
    en = math.sqrt(ex * ex + ey * ey + ez * ez)
    k = min(1.0, p[P_EMAX] / en)  # sat(e) = e min(1, e_max / |e|); en = 0 gives inf -> 1
    kp = p[P_KP]
    kd = p[P_KD]
    return (p[P_JX] * (-kp * ex * k - kd * wx),
            p[P_JY] * (-kp * ey * k - kd * wy),
            p[P_JZ] * (-kp * ez * k - kd * wz))


@numba.njit(cache=True, inline="always", error_model="numpy")
def attitude_torque(q, omega_b, qd, p):
    """Array form of :func:`attitude_torque_xyz`: q, qd (4,) quaternions, omega_b (3,) body rates (rad/s, B)."""
    return attitude_torque_xyz(q[0], q[1], q[2], q[3], omega_b[0], omega_b[1], omega_b[2],
                               qd[0], qd[1], qd[2], qd[3], p)
