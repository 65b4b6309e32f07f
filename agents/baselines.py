"""A simple non-MPC baseline with the same predict() API: velocity tracking with a braking profile.

Each step, with d the unit direction and D the distance to the current waypoint,

    v_des = d min(v_ref, sqrt(2 a_brake D)),   f_bar = m (g e_z + kv (v_des - v)),

clipped to the thrust box (the braking profile stops the vehicle at the waypoint with the
deceleration a_brake the box allows horizontally). It ignores the obstacle: a floor for learned
policies to beat, and a check that the evaluation runs any object with predict().
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wpmpc_gym import observation as ob
from wpmpc_gym.actions import hover_thrust, to_normalized

from .envinfo import env_config_of


class VelocityTrackingAgent:
    """Velocity tracking with a braking profile (module docstring); kv in 1/s, a_brake in m/s^2."""

    def __init__(self, env: Any, kv: float = 1.5, a_brake: float = 0.5):
        cfg = env_config_of(env)
        self.m = cfg.vehicle.mass_kg
        self.g = cfg.vehicle.gravity_m_s2
        self.T = cfg.control_period_s
        self.f_min, self.f_max = np.array(cfg.thrust_min_n), np.array(cfg.thrust_max_n)
        self.normalized = cfg.normalize_actions
        self.f_hover = hover_thrust(self.m, self.g)
        self.kv, self.a_brake = kv, a_brake

    def reset(self) -> None:
        """Stateless: nothing to forget."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(np.asarray(observation, dtype=float))
        r, v = obs[:, ob.OBS_POSITION], obs[:, ob.OBS_VELOCITY]
        w = obs[:, ob.OBS_WAYPOINT]
        vref = obs[:, [ob.OBS_REFERENCE_SPEED]]
        d = w - r
        dist = np.linalg.norm(d, axis=1, keepdims=True)
        u = np.divide(d, dist, out=np.zeros_like(d), where=dist > 0)
        v_des = u * np.minimum(vref, np.sqrt(2.0 * self.a_brake * dist))
        acc = self.kv * (v_des - v)
        f = np.clip(self.m * (acc + [0.0, 0.0, self.g]), self.f_min, self.f_max)
        if self.normalized:
            f = to_normalized(f, self.f_min, self.f_max, self.f_hover)
        return (f[0] if np.ndim(observation) == 1 else f), None


def make_velocity_agent(env: Any) -> VelocityTrackingAgent:
    """Factory for ``python -m experiments.evaluate --agent agents.baselines:make_velocity_agent``."""
    return VelocityTrackingAgent(env)
