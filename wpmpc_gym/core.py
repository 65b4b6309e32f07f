"""The batched simulation core shared by the single env and the vector envs.

``QuadBatch`` holds n vehicles, each with its own mission, and does everything one control
period needs: clip the action to the thrust box, run the compiled physics (dynamics.advance),
apply eq. (35), compute the reward (``reward``), the observation (``observation``) and the
per-step info (``info``). The single env is ``QuadBatch(n=1)``, so the batched and single envs
share every line of the physics and logic.

Everything after the physics (tracking errors, eq. (35), the nearest obstacle point, the reward,
episode ends, the paper observation, the realized thrust) is one compiled pass over the vehicles,
``_after_physics``: a control step costs the physics plus a few microseconds of Python.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import dynamics
from .actions import hover_thrust
from .config import MAX_WAYPOINTS, EnvConfig
from .mission import Mission, segment_distance, switch_step
from .observation import fill_face_rows, fill_paper_row, obs_dim, rl_observation
from .obstacle import nearest_into, to_nearest_batch
from .reward import step_reward, weight_vector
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
        self.prev_velocity = np.zeros((n, 3))  # v_G one control step ago (RL_VELOCITY_CHANGE)
        self.reached_last_at = np.zeros(n, dtype=np.int64)  # step at which w(q) was reached
        # hold_time_s as control steps (0: episodes end at the time limit only)
        self.hold_steps = 0 if cfg.hold_time_s is None else \
            max(1, int(round(cfg.hold_time_s / cfg.control_period_s)))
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
        self.weights = weight_vector(cfg.reward)
        self.obs = np.zeros((n, obs_dim(F)))  # paper observations, kept current
        # per-step outputs of _after_physics (copied into the info dict)
        self._cross_track = np.zeros(n)
        self._realized = np.zeros((n, 3))
        self._reward = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._newly = np.zeros(n, dtype=bool)
        self._clearance = np.zeros(n)
        self._speed = np.zeros(n)
        self._cmd = np.zeros((n, 3))
        self._clipped = np.zeros(n, dtype=bool)
        self._inside_steps = np.zeros(n, dtype=np.int64)
        self._left_box = np.zeros(n, dtype=bool)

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
        self.prev_velocity[i] = self.state[i, 3:6]
        self.steps[i] = 0
        self.reached_last_at[i] = 0
        self.collided[i] = False
        legs = np.linalg.norm(np.diff(mission.waypoints, axis=0), axis=1)
        self.route_after[i] = 0.0
        self.route_after[i, :q - 1] = np.cumsum(legs[::-1])[::-1]
        p = self.state[i]
        newly, self.wp_index[i], self.last_reached[i] = switch_step(
            p[0], p[1], p[2], self.waypoints[i], q, self.wp_index[i], self.radius[i], False)
        self.reached_count[i] += int(newly)
        to_nearest_batch(self.state[i:i + 1, 0:3], self.normals[i:i + 1], self.offsets[i:i + 1],
                         self.n_faces[i:i + 1], self.to_obstacle[i:i + 1])
        self.potential[i] = route_potential(p, self.waypoints[i], self.wp_index[i], self.route_after[i],
                                      self.ref_speed[i], self.T)
        fill_face_rows(self.obs[i], self.normals[i], self.offsets[i])
        fill_paper_row(self.obs[i], self.state[i], self.waypoints[i], q, self.wp_index[i],
                       self.last_reached[i], self.ref_speed[i], self.prev_thrust[i],
                       self.to_obstacle[i], self.n_faces[i])

    # ------------------------------------------------------------------ step
    def step(self, thrust_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every vehicle by one control period under the (n, 3) thrust command (N, G).

        The command must be finite (checked by the callers); it is clipped to the thrust box.
        Returns rewards (n,), terminated (n,), truncated (n,), info dict of (n, ...) arrays.
        """
        cmd, clipped = self._cmd, self._clipped
        _clip_to_box(thrust_cmd, self.f_min, self.f_max, cmd, clipped)
        self.prev_velocity[:] = self.state[:, 3:6]
        dynamics.advance(self.state, cmd, self.disturbance, self.params, self.n_sub, self.dt,
                         self.normals, self.offsets, self.n_faces, self.box_lo, self.box_hi,
                         self._record)
        self.steps += 1
        _after_physics(self.state, self._record, cmd, self.waypoints, self.n_waypoints,
                       self.wp_index, self.last_reached, self.reached_count, self.radius,
                       self.ref_speed, self.route_after, self.potential, self.collided, self.steps,
                       self.max_steps, self.hold_steps, self.reached_last_at, self.normals,
                       self.offsets, self.n_faces, self.to_obstacle,
                       self.prev_thrust, self.prev_action, self.f_min, self.f_max, self.f_hover,
                       self.weights, self.cfg.hold_radius_m, self.cfg.terminate_on_collision,
                       self.n_sub, self.T, self.params, self.obs, self._reward, self._terminated,
                       self._truncated, self._newly, self._cross_track, self._clearance,
                       self._speed, self._realized, self._inside_steps, self._left_box)
        rec = self._record
        info = {
            "position": self.state[:, 0:3].copy(),
            "velocity": self.state[:, 3:6].copy(),
            "speed": self._speed.copy(),
            "waypoint_index": self.wp_index.copy(),
            "waypoints_reached": self.reached_count.copy(),
            "reached_waypoint": self._newly.copy(),
            "last_waypoint_reached": self.last_reached.copy(),
            "inside_obstacle": self._inside_steps > 0,
            "inside_obstacle_steps": self._inside_steps.copy(),
            "penetration_m": rec[:, dynamics.REC_MAX_PENETRATION].copy(),
            "min_signed_distance_m": rec[:, dynamics.REC_MIN_SIGNED_DIST].copy(),
            "clearance_m": self._clearance.copy(),
            "cross_track_error_m": self._cross_track.copy(),
            "thrust_commanded_n": cmd.copy(),
            "thrust_realized_n": self._realized.copy(),
            "action_clipped": clipped.copy(),
            "out_of_bounds": self._left_box.copy(),
            "time_s": self.steps * self.T,
        }
        return self._reward.copy(), self._terminated.copy(), self._truncated.copy(), info

    # ------------------------------------------------------------------ views
    def observations(self) -> np.ndarray:
        """(n, obs_dim) observations of the config's kind (``wpmpc_gym.observation``). The paper
        observation is the core's own buffer, not a copy: callers cast it to the spaces' dtype,
        which copies (the envs do)."""
        if self.cfg.observation == "paper":
            return self.obs
        return rl_observation(self, self.obs, self.prev_action)


@numba.njit(cache=True)
def route_potential(s, waypoints, j, route_after, ref_speed, T):
    """The reward's potential Phi (``wpmpc_gym.reward``) of state s: minus the route left from
    r_G through w(j) to w(q), in control steps at v_ref. route_after (Q,): route length from w(j)."""
    w = waypoints[j]
    d = math.sqrt((s[0] - w[0]) ** 2 + (s[1] - w[1]) ** 2 + (s[2] - w[2]) ** 2)
    return -(d + route_after[j]) / (ref_speed * T)


@numba.njit(cache=True)
def _clip_to_box(thrust_cmd, f_min, f_max, out, clipped):
    """out = thrust_cmd clipped to the thrust box [f_min, f_max]; clipped[v]: any axis was."""
    for v in range(thrust_cmd.shape[0]):
        clipped[v] = False
        for c in range(3):
            f = min(max(thrust_cmd[v, c], f_min[c]), f_max[c])
            clipped[v] |= f != thrust_cmd[v, c]
            out[v, c] = f


@numba.njit(cache=True)
def _normalized(f, f_lo, f_hi, f_h):
    """actions.to_normalized for one component: the hover-centred normalized thrust."""
    d = f - f_h
    return d / (f_hi - f_h) if d >= 0 else d / (f_h - f_lo)


@numba.njit(cache=True)
def _after_physics(state, record, cmd, waypoints, n_waypoints, wp_index, last_reached,
                   reached_count, radius, ref_speed, route_after, potential, collided, steps,
                   max_steps, hold_steps, reached_last_at, normals, offsets, n_faces, to_obstacle,
                   prev_thrust, prev_action,
                   f_min, f_max, f_hover, weights, hold_radius, terminate_on_collision, n_sub, T,
                   params, obs, reward, terminated, truncated, newly, cross_track, clearance, speed,
                   realized, inside_steps_out, left_box_out):
    """Everything a control step does after the physics, per vehicle, in place.

    ``hold_steps`` > 0 truncates an episode that many steps after w(q) was reached
    (``EnvConfig.hold_time_s``; ``reached_last_at`` keeps the step).

    Updates the episode state (wp_index, last_reached, reached_count, potential, collided,
    prev_thrust, prev_action, to_obstacle, the paper observation rows obs) and writes the step's
    outputs (reward, terminated, truncated, newly, cross_track, clearance, speed, realized,
    inside_steps_out, left_box_out).
    """
    nearest = np.empty(3)
    for v in range(state.shape[0]):
        s = state[v]
        px, py, pz = s[0], s[1], s[2]
        j = wp_index[v]
        q = n_waypoints[v]
        wv = waypoints[v]
        holding0 = last_reached[v]
        # cross-track to the polyline w(1)..w(q) (w(1) alone counts), and to the leg flown
        best = segment_distance(s, wv[0], wv[0])
        for k in range(q - 1):
            best = min(best, segment_distance(s, wv[k], wv[k + 1]))
        cross_track[v] = best
        leg_error = segment_distance(s, wv[max(j - 1, 0)], wv[j])
        # eq. (35)
        newly[v], j, last_reached[v] = switch_step(px, py, pz, wv, q, j, radius[v], holding0)
        wp_index[v] = j
        if newly[v]:
            reached_count[v] += 1
        if last_reached[v] and not holding0:
            reached_last_at[v] = steps[v]
        # episode ends
        inside_steps = record[v, dynamics.REC_INSIDE_STEPS]
        inside = inside_steps > 0
        left_box = record[v, dynamics.REC_LEFT_BOX] > 0
        inside_steps_out[v] = int(inside_steps)
        left_box_out[v] = left_box
        terminated[v] = left_box or (terminate_on_collision and inside)
        hold_over = hold_steps > 0 and last_reached[v] and steps[v] - reached_last_at[v] >= hold_steps
        truncated[v] = (steps[v] >= max_steps or hold_over) and not terminated[v]
        # nearest obstacle point
        if n_faces[v] > 0:
            nearest_into(px, py, pz, normals[v], offsets[v], n_faces[v], nearest)
            for c in range(3):
                to_obstacle[v, c] = nearest[c] - s[c]
            clearance[v] = math.sqrt(to_obstacle[v, 0] ** 2 + to_obstacle[v, 1] ** 2
                                     + to_obstacle[v, 2] ** 2)
        else:
            to_obstacle[v, 0] = to_obstacle[v, 1] = to_obstacle[v, 2] = 0.0
            clearance[v] = np.inf
        phi = route_potential(s, wv, j, route_after[v], ref_speed[v], T)
        sp = math.sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5])
        speed[v] = sp
        du2 = 0.0
        for c in range(3):
            a = _normalized(cmd[v, c], f_min[c], f_max[c], f_hover[c])
            du2 += (a - prev_action[v, c]) ** 2
            prev_action[v, c] = a
            prev_thrust[v, c] = cmd[v, c]
        wq = wv[q - 1]
        hold_distance = math.sqrt((px - wq[0]) ** 2 + (py - wq[1]) ** 2 + (pz - wq[2]) ** 2)
        reward[v] = step_reward(
            weights, phi - potential[v], not holding0, abs(sp - ref_speed[v]) / ref_speed[v],
            leg_error, clearance[v], newly[v], last_reached[v] and not holding0, holding0,
            hold_distance, hold_radius, inside_steps / n_sub, record[v, dynamics.REC_MAX_PENETRATION],
            inside and not collided[v], left_box, terminated[v], max_steps - steps[v], du2)
        potential[v] = phi
        if inside:
            collided[v] = True
        fill_paper_row(obs[v], s, wv, q, j, last_reached[v], ref_speed[v], prev_thrust[v],
                       to_obstacle[v], n_faces[v])
    dynamics.realized_thrust(state, params, realized)
