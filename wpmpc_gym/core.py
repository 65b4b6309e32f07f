"""The batched simulation core shared by the single env and the vector envs.

``QuadBatch`` holds n vehicles, each with its own mission, and does everything one control
period needs: clip the action to the thrust box, run the compiled physics (dynamics.advance),
apply eq. (35), compute the reward (``reward``), the observation (``observation``) and the
per-step info (``info``). The single env is ``QuadBatch(n=1)``, so the batched and single envs
share every line of the physics and logic.
"""

from __future__ import annotations

import numpy as np

from . import dynamics
from .actions import hover_thrust, to_normalized
from .config import MAX_WAYPOINTS, EnvConfig
from .mission import Mission, switch_waypoints, track_errors
from .observation import paper_observation, rl_observation
from .obstacle import to_nearest_batch
from .reward import reward as reward_of
from .vehicle import hover_rotor_speed, param_vector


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
        self.prev_action = np.zeros((n, 3))  # prev_thrust in hover-centred normalized units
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
        self.to_obstacle = np.zeros((n, 3))  # r_G -> nearest obstacle point, refreshed per step
        self.route_after = np.zeros((n, MAX_WAYPOINTS))  # route length from w(j) to w(q), m
        self.potential = np.zeros(n)  # the reward's potential Phi (wpmpc_gym.reward)
        self.collided = np.zeros(n, dtype=bool)  # entered the obstacle earlier in the episode
        self.f_hover = hover_thrust(cfg.vehicle.mass_kg, cfg.vehicle.gravity_m_s2)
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
        self.prev_thrust[i] = self.f_hover
        self.prev_action[i] = 0.0  # hover
        self.steps[i] = 0
        self.collided[i] = False
        legs = np.linalg.norm(np.diff(mission.waypoints, axis=0), axis=1)
        self.route_after[i] = 0.0
        self.route_after[i, :q - 1] = np.cumsum(legs[::-1])[::-1]
        sel = slice(i, i + 1)
        newly = switch_waypoints(self.state[sel, 0:3], self.waypoints[sel], self.n_waypoints[sel],
                                 self.wp_index[sel], self.radius[sel], self.last_reached[sel])
        self.reached_count[i] += int(newly[0])
        to_nearest_batch(self.state[sel, 0:3], self.normals[sel], self.offsets[sel],
                         self.n_faces[sel], self.to_obstacle[sel])
        self.potential[i] = self._potential()[i]

    def _potential(self) -> np.ndarray:
        """(n,) Phi = -(route length left) / (v_ref T), in control steps at v_ref."""
        rows = np.arange(self.n)
        d = np.linalg.norm(self.state[:, 0:3] - self.waypoints[rows, self.wp_index], axis=1)
        return -(d + self.route_after[rows, self.wp_index]) / (self.ref_speed * self.T)

    # ------------------------------------------------------------------ step
    def step(self, thrust_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every vehicle by one control period under the (n, 3) thrust command (N, G).

        The command must be finite (checked by the callers); it is clipped to the thrust box.
        Returns rewards (n,), terminated (n,), truncated (n,), info dict of (n, ...) arrays.
        """
        n = self.n
        cmd = np.minimum(np.maximum(thrust_cmd, self.f_min), self.f_max)
        clipped = np.any(cmd != thrust_cmd, axis=1)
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
        terminated = left_box.copy()
        if self.cfg.terminate_on_collision:
            terminated |= inside_steps > 0
        truncated = (self.steps >= self.max_steps) & ~terminated
        to_nearest_batch(pos, self.normals, self.offsets, self.n_faces, self.to_obstacle)
        clearance = np.where(self.n_faces > 0, np.linalg.norm(self.to_obstacle, axis=1), np.inf)
        potential = self._potential()
        inside = inside_steps > 0
        f_lo, f_hi, f_h = self.f_min, self.f_max, self.f_hover
        action = to_normalized(cmd, f_lo, f_hi, f_h)
        du = action - self.prev_action
        rows = np.arange(n)
        reward = reward_of(
            self.cfg.reward, potential_gain=potential - self.potential, en_route=~holding0,
            speed_error=np.abs(speed - self.ref_speed) / self.ref_speed,
            leg_error_m=self._leg_error, clearance_m=clearance, newly_reached=newly,
            completed=self.last_reached & ~holding0, holding=holding0,
            hold_distance_m=np.linalg.norm(pos - self.waypoints[rows, self.n_waypoints - 1], axis=1),
            hold_radius_m=self.cfg.hold_radius_m, inside_fraction=inside_steps / self.n_sub,
            penetration_m=penetration, first_entry=inside & ~self.collided, left_box=left_box,
            terminated=terminated, steps_left=self.max_steps - self.steps, action_change=du)
        self.potential = potential
        self.collided |= inside
        self.prev_thrust[:] = cmd
        self.prev_action[:] = action
        dynamics.realized_thrust(self.state, self.params, self._realized)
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
        """(n, obs_dim) observations of the config's kind (``wpmpc_gym.observation``)."""
        paper = paper_observation(self)
        if self.cfg.observation == "paper":
            return paper
        return rl_observation(self, paper, self.prev_action)
