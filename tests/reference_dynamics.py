"""A plain, readable numpy implementation of the simulated vehicle, for checking the fast kernel.

Same model and scheme as ``wpmpc_gym.dynamics`` (its docstring), written independently of it:
rotation matrices instead of the kernel's expanded quaternion algebra, scipy's rotations for the
attitude command and its error, ``numpy.linalg.solve`` for the mixer, one generic RK4 over the
13 rigid-body states, the rotor speeds from the motor lag's exact solution at each stage time.
Slow (about a millisecond a physics step) and meant to be; only ``np.cross`` and ``np.r_``, whose
argument handling took half of that on 3-vectors, are written out (``cross``, ``np.concatenate``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from wpmpc_gym.config import VehicleConfig


def rotation(q: np.ndarray) -> np.ndarray:
    """R(q) (B -> G) of a unit quaternion [w, x, y, z]."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def quat_mult(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    return np.concatenate(([aw * bw - av @ bv], aw * bv + bw * av + cross(av, bv)))


class ReferenceVehicle:
    """The paper's plus-configuration quadrotor with its inner loop, one vehicle at a time."""

    def __init__(self, v: VehicleConfig):
        self.m = v.mass_kg
        self.g = v.gravity_m_s2
        self.J = np.diag(v.inertia_kg_m2)
        self.tau = v.motor_time_constant_s
        self.w_max = v.max_rotor_speed_rpm * 2 * math.pi / 60
        self.kf = v.thrust_coefficient_n_s2
        self.kp, self.kd, self.e_max = v.attitude_kp_1_s2, v.attitude_kd_1_s, v.attitude_error_limit_rad
        l, c = v.arm_length_m, v.torque_coefficient_n_m_s2 / v.thrust_coefficient_n_s2
        # [T, tau_x, tau_y, tau_z] = M [f1, f2, f3, f4]
        self.M = np.array([[1, 1, 1, 1], [0, l, 0, -l], [-l, 0, l, 0], [-c, c, -c, c]], float)

    def wrench(self, w_rot: np.ndarray) -> np.ndarray:
        return self.M @ (self.kf * w_rot ** 2)

    def rotor_commands(self, state: np.ndarray, f_bar: np.ndarray) -> np.ndarray:
        """Inner loop: thrust vector f_bar (G, N) -> attitude command -> saturated PD -> mixer."""
        b3 = f_bar / np.linalg.norm(f_bar)
        b2 = cross(b3, np.array([1.0, 0.0, 0.0]))
        b2 /= np.linalg.norm(b2)
        Rd = np.column_stack([cross(b2, b3), b2, b3])  # yaw 0
        w, x, y, z = state[6:10]
        q = Rotation.from_quat([x, y, z, w])
        err = (Rotation.from_matrix(Rd).inv() * q).as_quat()  # [x, y, z, w]
        e = 2 * np.sign(err[3] if err[3] != 0 else 1.0) * err[:3]
        if np.linalg.norm(e) > self.e_max:
            e *= self.e_max / np.linalg.norm(e)
        torque = self.J @ (-self.kp * e - self.kd * state[10:13])
        f_rot = np.linalg.solve(self.M, np.concatenate(([np.linalg.norm(f_bar)], torque)))
        return np.minimum(np.sqrt(np.maximum(f_rot, 0.0) / self.kf), self.w_max)

    def derivative(self, y: np.ndarray, w_rot: np.ndarray, f_d: np.ndarray) -> np.ndarray:
        """d/dt of the 13 rigid-body states [r, v, q, w_B] at rotor speeds w_rot."""
        T, *torque = self.wrench(w_rot)
        q, w_b = y[6:10], y[10:13]
        acc = (rotation(q) @ np.array([0.0, 0.0, T]) + f_d) / self.m - np.array([0.0, 0.0, self.g])
        q_dot = 0.5 * quat_mult(q, np.concatenate(([0.0], w_b)))
        w_dot = np.linalg.solve(self.J, np.asarray(torque) - cross(w_b, self.J @ w_b))
        return np.concatenate((y[3:6], acc, q_dot, w_dot))

    def step(self, state: np.ndarray, w_cmd: np.ndarray, f_d: np.ndarray, dt: float) -> np.ndarray:
        """One physics step under held rotor commands w_cmd (capped to [0, w_max])."""
        w_cmd = np.clip(w_cmd, 0.0, self.w_max)
        w0 = np.clip(state[13:17], 0.0, self.w_max)

        def rotors(h: float) -> np.ndarray:  # exact solution of tau w' = w_cmd - w
            return w_cmd + (w0 - w_cmd) * math.exp(-h / self.tau)

        y = state[:13]
        k1 = self.derivative(y, rotors(0.0), f_d)
        k2 = self.derivative(y + 0.5 * dt * k1, rotors(0.5 * dt), f_d)
        k3 = self.derivative(y + 0.5 * dt * k2, rotors(0.5 * dt), f_d)
        k4 = self.derivative(y + dt * k3, rotors(dt), f_d)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[6:10] /= np.linalg.norm(y[6:10])
        return np.concatenate((y, rotors(dt)))

    def closed_loop_step(self, state: np.ndarray, f_bar: np.ndarray, f_d: np.ndarray,
                         dt: float) -> np.ndarray:
        return self.step(state, self.rotor_commands(state, f_bar), f_d, dt)
