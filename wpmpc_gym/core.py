"""The batched simulation core shared by the single env and the vector env.

``QuadBatch`` holds n vehicles, each with its own mission, and does everything one control
period needs: clip the action to the thrust box, run the compiled physics (dynamics.advance),
apply eq. (35), compute the reward, the observation and the per-step metrics. The single env is
``QuadBatch(n=1)``, so the batched and single envs share every line of the physics and logic.
"""

from __future__ import annotations

import numpy as np

from . import dynamics
from .config import EnvConfig
from .mission import Mission, switch_waypoints, track_errors
from .obstacle import to_nearest_batch
from .vehicle import hover_rotor_speed, param_vector

MAX_WAYPOINTS = 16

# Observation layout (float64), F = max_obstacle_faces. Documented in env.py and the README.
OBS_POSITION = slice(0, 3)          # r_G, m
OBS_VELOCITY = slice(3, 6)          # v_G, m/s
OBS_QUATERNION = slice(6, 10)       # q [w, x, y, z], B -> G
OBS_BODY_RATES = slice(10, 13)      # w_B, rad/s
OBS_WAYPOINT = slice(13, 16)        # current waypoint w(j), m
OBS_NEXT_WAYPOINT = slice(16, 19)   # w(j+1), or w(j) when w(j) is the last one, m
OBS_IS_LAST = 19                    # 1 when w(j) is the last waypoint w(q)
OBS_LAST_REACHED = 20               # 1 once w(q) has been reached (hold phase)
OBS_REFERENCE_SPEED = 21            # v_ref, m/s
OBS_PREV_THRUST = slice(22, 25)     # f_bar_{k-1} applied at the previous step (after clipping), N
OBS_TO_OBSTACLE = slice(25, 28)     # vector from r_G to the obstacle's nearest point, m (0 if none)
OBS_HAS_OBSTACLE = 28               # 1 when there is an obstacle
OBS_FACES = 29                      # F rows [Theta_i (unit), theta_i]; padding rows [0, 0, 0, 1]


def obs_dim(max_faces: int) -> int:
    return OBS_FACES + 4 * max_faces


class QuadBatch:
    """n vehicles sharing one vehicle model, physics rate and boxes, each with its own mission."""

    def __init__(self, cfg: EnvConfig, n: int):
        self.cfg = cfg
        self.n = n
        self.params = param_vector(cfg.vehicle)
        self.dt = 1.0 / cfg.physics_rate_hz
        self.n_sub = cfg.substeps
        self.T = cfg.control_period_s
        self.max_steps = int(round(cfg.time_limit_s / cfg.control_period_s))
        self.box_lo = np.array(cfg.position_min_m, dtype=float)
        self.box_hi = np.array(cfg.position_max_m, dtype=float)
        self.f_min = np.array(cfg.thrust_min_n, dtype=float)
        self.f_max = np.array(cfg.thrust_max_n, dtype=float)
        self.hover_speed = hover_rotor_speed(cfg.vehicle)
        F = cfg.max_obstacle_faces
        self.state = np.zeros((n, dynamics.STATE_DIM))
        self.prev_thrust = np.zeros((n, 3))
        self.waypoints = np.zeros((n, MAX_WAYPOINTS, 3))
        self.n_waypoints = np.ones(n, dtype=np.int64)
        self.wp_index = np.zeros(n, dtype=np.int64)
        self.last_reached = np.zeros(n, dtype=bool)
        self.reached_count = np.zeros(n, dtype=np.int64)
        self.ref_speed = np.ones(n)
        self.radius = np.ones(n)
        self.disturbance = np.zeros((n, 3))
        self.normals = np.zeros((n, F, 3))
        self.offsets = np.ones((n, F))
        self.n_faces = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.missions: list[Mission | None] = [None] * n
        self._record = np.zeros((n, dynamics.REC_DIM))
        self._to_obstacle = np.zeros((n, 3))  # r_G -> nearest obstacle point, refreshed per step
        self._cross_track = np.zeros(n)
        self._leg_error = np.zeros(n)
        self._realized = np.zeros((n, 3))

    # ------------------------------------------------------------------ reset
    def reset_vehicle(self, i: int, mission: Mission, start_noise: np.ndarray) -> None:
        """Put vehicle i at rest, level, at w(1) + start_noise, with mission's data; apply eq. (35)."""
        q = len(mission.waypoints)
        if q > MAX_WAYPOINTS:
            raise ValueError(f"mission has {q} waypoints, more than MAX_WAYPOINTS={MAX_WAYPOINTS}")
        self.missions[i] = mission
        self.waypoints[i] = mission.waypoints[-1]
        self.waypoints[i, :q] = mission.waypoints
        self.n_waypoints[i] = q
        self.wp_index[i] = 0
        self.last_reached[i] = False
        self.reached_count[i] = 0
        self.ref_speed[i] = mission.reference_speed
        self.radius[i] = mission.detection_radius
        self.disturbance[i] = mission.disturbance
        if mission.obstacle is None:
            self.n_faces[i] = 0
            self.normals[i] = 0.0
            self.offsets[i] = 1.0
        else:
            self.normals[i], self.offsets[i] = mission.obstacle.padded(self.cfg.max_obstacle_faces)
            self.n_faces[i] = mission.obstacle.n_faces
        self.state[i] = dynamics.hover_state(1, mission.waypoints[0] + start_noise, self.hover_speed)[0]
        self.prev_thrust[i] = (0.0, 0.0, self.cfg.vehicle.mass_kg * self.cfg.vehicle.gravity_m_s2)
        self.steps[i] = 0
        sel = slice(i, i + 1)
        newly = switch_waypoints(self.state[sel, 0:3], self.waypoints[sel], self.n_waypoints[sel],
                                 self.wp_index[sel], self.radius[sel], self.last_reached[sel])
        self.reached_count[i] += int(newly[0])
        to_nearest_batch(self.state[sel, 0:3], self.normals[sel], self.offsets[sel],
                         self.n_faces[sel], self._to_obstacle[sel])

    # ------------------------------------------------------------------ step
    def step(self, thrust_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every vehicle by one control period under the (n, 3) thrust command (N, G).

        The command must be finite (checked by the callers); it is clipped to the thrust box.
        Returns rewards (n,), terminated (n,), truncated (n,), info dict of (n, ...) arrays.
        """
        n = self.n
        cmd = np.minimum(np.maximum(thrust_cmd, self.f_min), self.f_max)
        clipped = np.any(cmd != thrust_cmd, axis=1)
        rows = np.arange(n)
        pos0 = self.state[:, 0:3].copy()
        wp0 = self.waypoints[rows, self.wp_index]
        holding0 = self.last_reached.copy()
        dynamics.advance(self.state, cmd, self.disturbance, self.params, self.n_sub, self.dt,
                         self.normals, self.offsets, self.n_faces, self.box_lo, self.box_hi,
                         self._record)
        self.steps += 1
        pos = self.state[:, 0:3]
        vel = self.state[:, 3:6]
        track_errors(pos, self.waypoints, self.n_waypoints, self.wp_index, self._cross_track,
                     self._leg_error)  # leg: the one flown during this step
        newly = switch_waypoints(pos, self.waypoints, self.n_waypoints, self.wp_index,
                                 self.radius, self.last_reached)
        self.reached_count += newly
        rec = self._record.copy()  # the info arrays must not change at the next step
        inside_steps = rec[:, dynamics.REC_INSIDE_STEPS]
        penetration = rec[:, dynamics.REC_MAX_PENETRATION]
        left_box = rec[:, dynamics.REC_LEFT_BOX] > 0
        speed = np.linalg.norm(vel, axis=1)
        d0 = np.linalg.norm(pos0 - wp0, axis=1)
        d1 = np.linalg.norm(pos - wp0, axis=1)
        w = self.cfg.reward
        vT = self.ref_speed * self.T
        en_route = ~holding0
        progress = np.clip((d0 - d1) / vT, -1.5, 1.5)
        du = 2.0 * (cmd - self.prev_thrust) / (self.f_max - self.f_min)
        reward = (w.progress * progress * en_route
                  - w.speed * np.abs(speed - self.ref_speed) / self.ref_speed * en_route
                  - w.hold * d1 * holding0
                  - w.cross_track * self._leg_error
                  + w.waypoint_bonus * newly
                  - w.collision * inside_steps / self.n_sub
                  - w.penetration * penetration
                  - w.out_of_bounds * left_box
                  - w.effort * np.sum(du * du, axis=1))
        self.prev_thrust[:] = cmd
        terminated = left_box.copy()
        if self.cfg.terminate_on_collision:
            terminated |= inside_steps > 0
        truncated = (self.steps >= self.max_steps) & ~terminated
        dynamics.realized_thrust(self.state, self.params, self._realized)
        to_nearest_batch(pos, self.normals, self.offsets, self.n_faces, self._to_obstacle)
        clearance = np.where(self.n_faces > 0, np.linalg.norm(self._to_obstacle, axis=1), np.inf)
        info = {
            "position": pos.copy(),
            "velocity": vel.copy(),
            "speed": speed,
            "waypoint_index": self.wp_index.copy(),
            "waypoints_reached": self.reached_count.copy(),
            "reached_waypoint": newly,
            "last_waypoint_reached": self.last_reached.copy(),
            "inside_obstacle": inside_steps > 0,
            "inside_obstacle_steps": inside_steps.astype(np.int64),
            "penetration_m": penetration,
            "min_signed_distance_m": rec[:, dynamics.REC_MIN_SIGNED_DIST],
            "clearance_m": clearance,
            "cross_track_error_m": self._cross_track.copy(),
            "thrust_commanded_n": cmd,
            "thrust_realized_n": self._realized.copy(),
            "action_clipped": clipped,
            "out_of_bounds": left_box,
            "time_s": self.steps * self.T,
        }
        return reward, terminated, truncated, info

    # ------------------------------------------------------------------ views
    def observations(self) -> np.ndarray:
        """(n, obs_dim) observations; layout in the OBS_* constants above."""
        n = self.n
        rows = np.arange(n)
        F = self.cfg.max_obstacle_faces
        obs = np.zeros((n, obs_dim(F)))
        obs[:, 0:13] = self.state[:, 0:13]
        obs[:, OBS_WAYPOINT] = self.waypoints[rows, self.wp_index]
        is_last = self.wp_index >= self.n_waypoints - 1
        nxt = np.minimum(self.wp_index + 1, self.n_waypoints - 1)
        obs[:, OBS_NEXT_WAYPOINT] = self.waypoints[rows, nxt]
        obs[:, OBS_IS_LAST] = is_last
        obs[:, OBS_LAST_REACHED] = self.last_reached
        obs[:, OBS_REFERENCE_SPEED] = self.ref_speed
        obs[:, OBS_PREV_THRUST] = self.prev_thrust
        obs[:, OBS_TO_OBSTACLE] = self._to_obstacle
        obs[:, OBS_HAS_OBSTACLE] = self.n_faces > 0
        faces = obs[:, OBS_FACES:].reshape(n, F, 4)
        faces[:, :, 0:3] = self.normals
        faces[:, :, 3] = self.offsets
        return obs
