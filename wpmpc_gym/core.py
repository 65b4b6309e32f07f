"""The batched simulation core shared by the single env and the vector envs.

``QuadBatch`` holds n vehicles, each with its own mission, and does everything one control
period needs: clip the action to the thrust box, run the compiled physics (dynamics.advance),
apply eq. (35), compute the reward (``reward``), the observation (``observation``) and the
per-step info (``info``). The single env is ``QuadBatch(n=1)``, so the batched and single envs
share every line of the physics and logic.

Everything after the physics (tracking errors, eq. (35), the nearest obstacle point, the reward,
episode ends, the paper observation, the realized thrust) is one compiled pass over the vehicles,
``_after_physics``: a control step costs the physics plus a few microseconds of Python.

The batch's data are the named records of ``records.py`` (vehicles, obstacle set, world, routes,
progress, rules, outputs), built once here and updated in place; each vehicle has its own
parameter row (``reset_vehicle(..., params=...)``) and K obstacle slots.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np

from . import dynamics
from .config import MAX_WAYPOINTS, ConfigError, EnvConfig
from .mission import Mission, segment_distance, switch_step
from .observation import fill_face_rows, fill_obstacle_slots, fill_paper_row, obs_dim, rl_observation
from .obstacle import to_each_of_set, to_nearest_of_set
from .realism import MIN_AIRSPEED_M_S, advance_wind, dryden_discrete, fill_normals, measured_state, wind_frame
from .records import (
    REC_HIT_OBSTACLE,
    REC_INSIDE_STEPS,
    REC_LEFT_BOX,
    REC_MAX_PENETRATION,
    REC_MIN_SIGNED_DIST,
    STATE_DIM,
    Progress,
    Routes,
    StepRules,
    Vehicles,
    World,
    empty_obstacles,
    step_outputs,
)
from .reward import (
    T_ACTION_CHANGE,
    T_CLEARANCE,
    T_COMPLETED,
    T_EN_ROUTE,
    T_FIRST_ENTRY,
    T_HOLD_DISTANCE,
    T_HOLDING,
    T_INSIDE_FRACTION,
    T_LEFT_BOX,
    T_LEG_ERROR,
    T_NEWLY_REACHED,
    T_PENETRATION,
    T_POTENTIAL_GAIN,
    T_SPEED_ERROR,
    T_STEPS_LEFT,
    T_TERMINATED,
    TERMS_DIM,
    step_reward,
    weight_vector,
)
from .vehicle import P_G, P_MASS, hover_speeds, param_table


class QuadBatch:
    """n vehicles sharing one physics rate, boxes and rules, each with its own mission,
    obstacles and vehicle parameters.

    Records (``records.py``): ``vehicles`` (state, params, hover thrust), ``obstacles`` (K slots),
    ``world``, ``routes``, ``progress``, ``rules``, ``out``; ``obs`` the paper observations.
    """

    def __init__(self, cfg: EnvConfig, n: int):
        self.cfg = cfg
        self.n = n
        self.T = cfg.control_period_s
        self.max_steps = int(round(cfg.time_limit_s / cfg.control_period_s))
        self.f_min = np.array(cfg.thrust_min_n, dtype=float)
        self.f_max = np.array(cfg.thrust_max_n, dtype=float)
        F = cfg.max_obstacle_faces
        #: the config's vehicle as a parameter row: what a reset without ``params`` flies
        self.default_params = param_table(cfg.vehicle, 1)[0]
        self.vehicles = Vehicles(np.zeros((n, STATE_DIM)), param_table(cfg.vehicle, n), np.zeros((n, 3)))
        self.vehicles.hover_thrust[:, 2] = self.vehicles.params[:, P_MASS] * self.vehicles.params[:, P_G]
        self.obstacles = empty_obstacles(n, cfg.max_obstacles, F)
        self.world = World(1.0 / cfg.physics_rate_hz, cfg.substeps,
                           np.array(cfg.position_min_m, dtype=float), np.array(cfg.position_max_m, dtype=float))
        self.routes = Routes(np.zeros((n, MAX_WAYPOINTS, 3)), np.ones(n, dtype=np.int64),
                             np.zeros((n, MAX_WAYPOINTS)), np.ones(n), np.ones(n), np.zeros((n, 3)))
        self.progress = Progress(
            wp_index=np.zeros(n, dtype=np.int64), last_reached=np.zeros(n, dtype=bool),
            reached_count=np.zeros(n, dtype=np.int64), steps=np.zeros(n, dtype=np.int64),
            reached_last_at=np.zeros(n, dtype=np.int64), collided=np.zeros(n, dtype=bool),
            potential=np.zeros(n), prev_thrust=np.zeros((n, 3)), prev_action=np.zeros((n, 3)),
            prev_velocity=np.zeros((n, 3)), to_obstacle=np.zeros((n, 3)))
        # hold_time_s as control steps (0: episodes end at the time limit only)
        hold_steps = 0 if cfg.hold_time_s is None else \
            max(1, int(round(cfg.hold_time_s / cfg.control_period_s)))
        self.rules = StepRules(self.T, self.max_steps, hold_steps, cfg.hold_radius_m,
                               cfg.terminate_on_collision, cfg.observed_obstacles, self.f_min, self.f_max,
                               weight_vector(cfg.reward))
        self.out = step_outputs(n)
        self.missions: list[Mission | None] = [None] * n
        self.obs = np.zeros((n, obs_dim(F, "paper", cfg.observed_obstacles)))  # paper observations, kept current
        self._cmd = np.zeros((n, 3))
        self._clipped = np.zeros(n, dtype=bool)
        # the real world (wpmpc_gym.realism): every array exists, each feature is off per vehicle
        # until an episode turns it on (wind, push and randomization are mission keys)
        drag = np.array(cfg.vehicle.drag_coefficients_n_s_m, dtype=float)
        self.air = np.zeros((n, 6))  # wind w_G (m/s), drag diag(D) (N s/m): dynamics.advance
        self.air[:, 3:6] = drag
        self._air_model = bool(np.any(drag > 0))  # no drag: the drag-free physics, bit for bit
        self.turbulent = np.zeros(n, dtype=bool)
        self.wind_mean = np.zeros((n, 3))
        self.turb_x = np.zeros((n, 5))
        self.turb_Ad = np.zeros((n, 5, 5))
        self.turb_Ld = np.zeros((n, 5, 5))
        self.turb_C = np.zeros((n, 3, 5))
        self.turb_frame = np.zeros((n, 3, 3))
        self.wind_stream = np.zeros(n, dtype=np.uint64)
        self.noisy = np.zeros(n, dtype=bool)
        self.noise_std = np.zeros((n, 12))
        self.noise_bias = np.zeros((n, 12))
        self.noise_stream = np.zeros(n, dtype=np.uint64)
        self._pending = np.zeros(n, dtype=bool)  # reset since the last observations()/step()
        # any() of the three masks, kept as Python flags at every reset: a step reads them only
        self._any_pending = self._any_noisy = self._any_turbulent = False
        #: per vehicle, what its episode drew (the realism features' values: the reset info)
        self.episode_draws: list[dict] = [{} for _ in range(n)]
        da = cfg.action_delay_steps
        #: commands in flight: [:, 0] is applied now, [:, -1] is this step's (action delay)
        self.cmd_queue = np.zeros((n, da + 1, 3)) if da > 0 else None
        do = cfg.observation_delay_steps
        #: observations in flight: [:, 0] is returned now, [:, -1] the current (observation delay)
        self.obs_queue = np.zeros((n, do + 1, obs_dim(F, cfg.observation, cfg.observed_obstacles)
                                   + (self.obs.shape[1] if cfg.append_paper_observation else 0))) \
            if do > 0 else None

    @property
    def state(self) -> np.ndarray:
        """(n, 17) vehicle states (``records.Vehicles.state``)."""
        return self.vehicles.state

    @property
    def f_hover(self) -> np.ndarray:
        """(n, 3) hover thrust (0, 0, m g) of each vehicle, N, frame G: the action map's centre."""
        return self.vehicles.hover_thrust

    # ------------------------------------------------------------------ reset
    def reset_vehicle(self, i: int, mission: Mission, start_noise: np.ndarray,
                      params: np.ndarray | None = None, hover_params: np.ndarray | None = None) -> None:
        """Put vehicle i at rest, level, at w(1) + start_noise, with mission's data; apply eq. (35).

        ``params``: the vehicle's (P,) parameter row for this episode (``vehicle.param_table``);
        None flies the config's vehicle. ``hover_params``: the row whose hover thrust centres the
        normalized action map and is the first "previous thrust" (None: ``params``'s; a randomized
        vehicle keeps the nominal one, which is what its agent knows).
        """
        q = len(mission.waypoints)
        if q > MAX_WAYPOINTS:
            raise ValueError(f"mission has {q} waypoints, more than MAX_WAYPOINTS={MAX_WAYPOINTS}")
        veh, obst, rt, pg = self.vehicles, self.obstacles, self.routes, self.progress
        veh.params[i] = self.default_params if params is None else params
        hp = veh.params[i] if hover_params is None else hover_params
        veh.hover_thrust[i] = (0.0, 0.0, hp[P_MASS] * hp[P_G])
        self.missions[i] = mission
        rt.waypoints[i] = mission.waypoints[-1]
        rt.waypoints[i, :q] = mission.waypoints
        rt.n_waypoints[i] = q
        rt.ref_speed[i] = mission.reference_speed
        rt.radius[i] = mission.detection_radius
        rt.disturbance[i] = mission.disturbance
        legs = np.linalg.norm(np.diff(mission.waypoints, axis=0), axis=1)
        rt.route_after[i] = 0.0
        rt.route_after[i, :q - 1] = np.cumsum(legs[::-1])[::-1]
        shapes = mission.obstacles
        if len(shapes) > obst.n_faces.shape[1]:
            raise ValueError(f"mission has {len(shapes)} obstacles, more than the batch's "
                             f"{obst.n_faces.shape[1]} slots")
        obst.normals[i], obst.offsets[i], obst.n_faces[i] = 0.0, 1.0, 0
        for k, shape in enumerate(shapes):
            obst.normals[i, k], obst.offsets[i, k] = shape.padded(self.cfg.max_obstacle_faces)
            obst.n_faces[i, k] = shape.n_faces
        veh.state[i] = dynamics.hover_state(1, mission.waypoints[0] + start_noise,
                                            hover_speeds(veh.params[i:i + 1]))[0]
        pg.prev_thrust[i] = veh.hover_thrust[i]
        pg.prev_action[i] = 0.0  # hover
        pg.prev_velocity[i] = veh.state[i, 3:6]
        pg.steps[i] = 0
        pg.reached_last_at[i] = 0
        pg.collided[i] = False
        pg.last_reached[i] = False
        pg.reached_count[i] = 0
        s = veh.state[i]
        newly, pg.wp_index[i], pg.last_reached[i] = switch_step(
            s[0], s[1], s[2], rt.waypoints[i], q, 0, rt.radius[i], False)
        pg.reached_count[i] += int(newly)
        nearest, _ = observe_obstacles(self.obs[i], s[0], s[1], s[2], obst.normals[i], obst.offsets[i],
                                       obst.n_faces[i], self.cfg.observed_obstacles, pg.to_obstacle[i],
                                       obstacle_workspace(obst.n_faces.shape[1]))
        pg.potential[i] = route_potential(s, rt.waypoints[i], pg.wp_index[i], rt.route_after[i],
                                          rt.ref_speed[i], self.T)
        if obst.n_faces.shape[1] == 1:  # one slot: its face rows are the episode's, written once
            fill_face_rows(self.obs[i], obst.normals[i, 0], obst.offsets[i, 0])
        fill_paper_row(self.obs[i], s, rt.waypoints[i], q, pg.wp_index[i], pg.last_reached[i],
                       rt.ref_speed[i], pg.prev_thrust[i], pg.to_obstacle[i], nearest >= 0)
        self.turbulent[i] = self.noisy[i] = False
        self.air[i, 0:3] = 0.0
        self.wind_mean[i] = 0.0
        if self.cmd_queue is not None:
            self.cmd_queue[i] = veh.hover_thrust[i]  # at rest before the first command lands

    def reset_realism(self, i: int, cfg: EnvConfig, rng: np.random.Generator) -> dict:
        """Vehicle i's wind, sensor noise and push for the episode of ``cfg`` (``cfg.realism``,
        ``cfg.push_force_n``), drawn from the episode's generator in that order, each only when
        on; call after ``reset_vehicle``. Returns what was drawn: {"wind_mean_m_s": (3,),
        "sensor_bias": (12,), "push_n": (3,)} as applicable."""
        _, wind, noise = cfg.realism
        drawn: dict = {}
        if wind is not None:
            if wind.mean_speed_m_s is not None:
                a = float(rng.uniform(0.0, 2.0 * math.pi))
                sp = float(rng.uniform(*wind.mean_speed_m_s))
                mean = np.array([sp * math.cos(a), sp * math.sin(a), 0.0])
            else:
                mean = np.array(wind.mean_m_s, dtype=float)
            self.wind_mean[i] = mean
            self.air[i, 0:3] = mean
            if wind.turbulent:
                # V to 0.1 m/s: the discretization (a matrix exponential) is cached per value
                V = round(max(math.hypot(float(np.linalg.norm(mean)), float(self.routes.ref_speed[i])),
                              MIN_AIRSPEED_M_S), 1)
                Ad, Ld, C, Lp = _dryden(wind.turbulence, wind.altitude_m, V, self.T)
                self.turb_Ad[i], self.turb_Ld[i], self.turb_C[i] = Ad, Ld, C
                self.turb_frame[i] = wind_frame(mean, rng)
                self.wind_stream[i] = np.uint64(rng.integers(0, 2 ** 63))
                e = np.empty(5)
                fill_normals(self.wind_stream, i, e)
                self.turb_x[i] = Lp @ e  # the stationary distribution: no transient at the start
                self.air[i, 0:3] = mean + self.turb_frame[i] @ (C @ self.turb_x[i])
                self.turbulent[i] = True
            drawn["wind_mean_m_s"] = mean.copy()
        if noise is not None:
            self.noise_std[i] = noise.std
            self.noise_bias[i] = rng.normal(0.0, 1.0, 12) * np.array(noise.bias_std)
            self.noise_stream[i] = np.uint64(rng.integers(0, 2 ** 63))
            self.noisy[i] = True
            drawn["sensor_bias"] = self.noise_bias[i].copy()
        if cfg.push_force_n > 0:  # a push in a random horizontal direction, on top of the mission's f_d
            a = float(rng.uniform(0.0, 2.0 * math.pi))
            push = cfg.push_force_n * np.array([math.cos(a), math.sin(a), 0.0])
            total = self.routes.disturbance[i] + push
            authority = np.maximum(-self.f_min[:2], self.f_max[:2])
            if np.any(np.abs(total[:2]) > authority):
                raise ConfigError(f"push_force_n={cfg.push_force_n} N on top of the mission's f_d "
                                  f"{self.routes.disturbance[i].tolist()} N exceeds the horizontal "
                                  f"thrust authority {authority.tolist()} N")
            self.routes.disturbance[i] = total
            drawn["push_n"] = push
        # the measured reset observation and the delay queue's fill wait for the next
        # observations() or step(): one compiled pass for every vehicle reset in between
        self._pending[i] = self.noisy[i] or self.obs_queue is not None
        self._any_pending = self._any_pending or bool(self._pending[i])
        self._any_noisy = bool(self.noisy.any())
        self._any_turbulent = bool(self.turbulent.any())
        return drawn

    def _flush_resets(self) -> None:
        """The reset observations of the vehicles reset since the last call: measured (sensor
        noise) and copied into every slot of the delay queue."""
        if not self._any_pending:
            return
        pend = self._pending
        mask = pend & self.noisy
        if mask.any():
            _measure_rows(self.vehicles.state, self.routes, self.progress, self.obstacles,
                          self.rules.observed_obstacles, mask, self.noise_std, self.noise_bias,
                          self.noise_stream, self.obs)
        if self.obs_queue is not None:
            self.obs_queue[pend] = self._current_observations()[pend][:, None, :]
        pend[:] = False
        self._any_pending = False

    # ------------------------------------------------------------------ step
    def step(self, thrust_cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
        """Advance every vehicle by one control period under the (n, 3) thrust command (N, G).

        The command must be finite (checked by the callers); it is clipped to the thrust box.
        Returns rewards (n,), terminated (n,), truncated (n,), info dict of (n, ...) arrays.
        """
        self._flush_resets()
        cmd, clipped, out, pg = self._cmd, self._clipped, self.out, self.progress
        _clip_to_box(thrust_cmd, self.f_min, self.f_max, cmd, clipped)
        if self.cmd_queue is not None:  # action delay: this command lands d steps from now
            q = self.cmd_queue
            q[:, :-1] = q[:, 1:]
            q[:, -1] = cmd
            cmd[:] = q[:, 0]
        pg.prev_velocity[:] = self.vehicles.state[:, 3:6]
        noisy = self._any_noisy
        if noisy:  # the previous step's velocity as the agent saw it
            np.copyto(pg.prev_velocity, self.obs[:, 3:6], where=self.noisy[:, None])
        if self._any_turbulent:
            advance_wind(self.turbulent, self.wind_stream, self.turb_x, self.turb_Ad, self.turb_Ld,
                         self.turb_C, self.turb_frame, self.wind_mean, self.air)
        dynamics.advance(self.vehicles, cmd, self.routes.disturbance, self.obstacles, self.world,
                         out.record, self.air if self._air_model else dynamics.NO_AIR)
        pg.steps[:] += 1
        _after_physics(self.vehicles, self.obstacles, self.world, self.routes, pg, self.rules, cmd,
                       out, self.obs)
        if noisy:
            _measure_rows(self.vehicles.state, self.routes, pg, self.obstacles,
                          self.rules.observed_obstacles, self.noisy, self.noise_std, self.noise_bias,
                          self.noise_stream, self.obs)
        if self.obs_queue is not None:
            oq = self.obs_queue
            oq[:, :-1] = oq[:, 1:]
            oq[:, -1] = self._current_observations()
        state, rec = self.vehicles.state, out.record
        info = {
            "position": state[:, 0:3].copy(),
            "velocity": state[:, 3:6].copy(),
            "speed": out.speed.copy(),
            "waypoint_index": pg.wp_index.copy(),
            "waypoints_reached": pg.reached_count.copy(),
            "reached_waypoint": out.newly.copy(),
            "last_waypoint_reached": pg.last_reached.copy(),
            "inside_obstacle": out.inside_steps > 0,
            "inside_obstacle_steps": out.inside_steps.copy(),
            "obstacle_hit": rec[:, REC_HIT_OBSTACLE].astype(np.int64),
            "nearest_obstacle": out.nearest.copy(),
            "penetration_m": rec[:, REC_MAX_PENETRATION].copy(),
            "min_signed_distance_m": rec[:, REC_MIN_SIGNED_DIST].copy(),
            "clearance_m": out.clearance.copy(),
            "cross_track_error_m": out.cross_track.copy(),
            "thrust_commanded_n": cmd.copy(),
            "thrust_realized_n": out.realized.copy(),
            "action_clipped": clipped.copy(),
            "out_of_bounds": out.left_box.copy(),
            "time_s": pg.steps * self.T,
            "wind_m_s": self.air[:, 0:3].copy(),
        }
        return out.reward.copy(), out.terminated.copy(), out.truncated.copy(), info

    # ------------------------------------------------------------------ views
    def observations(self) -> np.ndarray:
        """(n, obs_dim) observations of the config's kind (``wpmpc_gym.observation``), as the
        agent receives them (``observation_delay_steps`` old). The paper observation is the core's
        own buffer, not a copy: callers cast it to the spaces' dtype, which copies (the envs do)."""
        self._flush_resets()
        if self.obs_queue is not None:
            return self.obs_queue[:, 0]
        return self._current_observations()

    def _current_observations(self) -> np.ndarray:
        if self.cfg.observation == "paper":
            return self.obs
        if self.cfg.append_paper_observation:
            return np.hstack([rl_observation(self), self.obs])
        return rl_observation(self)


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
def obstacle_workspace(K):
    """The (K + 1, 4) workspace of :func:`observe_obstacles` for a set of K slots."""
    return np.empty((K + 1, 4))


@numba.njit(cache=True)
def observe_obstacles(obs_row, px, py, pz, normals, offsets, n_faces, n_slots, to_obstacle, work):
    """The vehicle's nearest obstacle at (px, py, pz): writes ``to_obstacle`` (3,) (r_G to its
    nearest point) and, with several obstacle slots in the set, the paper observation's
    ``n_slots`` obstacle slots of ``obs_row``, nearest first (a set of one slot: its face rows are
    written at reset). ``work``: (K + 1, 4) workspace (:func:`obstacle_workspace`), allocated once
    per pass, not per vehicle. Returns (the nearest slot or -1, the clearance in m; inf without
    obstacle)."""
    K = n_faces.shape[0]
    scratch = work[K, :3]
    if K == 1:
        return to_nearest_of_set(px, py, pz, normals, offsets, n_faces, scratch, to_obstacle)
    to_all = work[:K, :3]
    dist_all = work[:K, 3]
    best = to_each_of_set(px, py, pz, normals, offsets, n_faces, scratch, to_all, dist_all, n_slots)
    fill_obstacle_slots(obs_row, to_all, dist_all, normals, offsets, n_slots)
    if best < 0:
        to_obstacle[0] = to_obstacle[1] = to_obstacle[2] = 0.0
        return best, np.inf
    for c in range(3):
        to_obstacle[c] = to_all[best, c]
    return best, dist_all[best]


@numba.njit(cache=True)
def _after_physics(vehicles, obstacles, world, routes, progress, rules, cmd, out, obs):
    """Everything a control step does after the physics, per vehicle, in place.

    ``rules.hold_steps`` > 0 truncates an episode that many steps after w(q) was reached
    (``EnvConfig.hold_time_s``; ``progress.reached_last_at`` keeps the step).

    Updates the episode state (``progress``: wp_index, last_reached, reached_count, potential,
    collided, prev_thrust, prev_action, to_obstacle; the paper observation rows ``obs``) and
    writes the step's outputs (``out``: reward, terminated, truncated, newly, cross_track,
    clearance, speed, realized, inside_steps, left_box).
    """
    state, hover = vehicles.state, vehicles.hover_thrust
    rt, pg, record = routes, progress, out.record
    terms = np.zeros(TERMS_DIM)
    n_slots = rules.observed_obstacles
    work = obstacle_workspace(obstacles.n_faces.shape[1])
    for v in range(state.shape[0]):
        s = state[v]
        px, py, pz = s[0], s[1], s[2]
        j = pg.wp_index[v]
        q = rt.n_waypoints[v]
        wv = rt.waypoints[v]
        holding0 = pg.last_reached[v]
        # cross-track to the polyline w(1)..w(q) (w(1) alone counts), and to the leg flown
        best = segment_distance(s, wv[0], wv[0])
        for k in range(q - 1):
            best = min(best, segment_distance(s, wv[k], wv[k + 1]))
        out.cross_track[v] = best
        leg_error = segment_distance(s, wv[max(j - 1, 0)], wv[j])
        # eq. (35)
        out.newly[v], j, pg.last_reached[v] = switch_step(px, py, pz, wv, q, j, rt.radius[v], holding0)
        pg.wp_index[v] = j
        if out.newly[v]:
            pg.reached_count[v] += 1
        if pg.last_reached[v] and not holding0:
            pg.reached_last_at[v] = pg.steps[v]
        # episode ends
        inside_steps = record[v, REC_INSIDE_STEPS]
        inside = inside_steps > 0
        left_box = record[v, REC_LEFT_BOX] > 0
        out.inside_steps[v] = int(inside_steps)
        out.left_box[v] = left_box
        out.terminated[v] = left_box or (rules.terminate_on_collision and inside)
        hold_over = (rules.hold_steps > 0 and pg.last_reached[v]
                     and pg.steps[v] - pg.reached_last_at[v] >= rules.hold_steps)
        out.truncated[v] = (pg.steps[v] >= rules.max_steps or hold_over) and not out.terminated[v]
        # nearest point of the nearest obstacle (and, with several, the observation's slots)
        out.nearest[v], out.clearance[v] = observe_obstacles(
            obs[v], px, py, pz, obstacles.normals[v], obstacles.offsets[v], obstacles.n_faces[v],
            n_slots, pg.to_obstacle[v], work)
        phi = route_potential(s, wv, j, rt.route_after[v], rt.ref_speed[v], rules.control_period_s)
        sp = math.sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5])
        out.speed[v] = sp
        du2 = 0.0
        for c in range(3):
            a = _normalized(cmd[v, c], rules.thrust_min[c], rules.thrust_max[c], hover[v, c])
            du2 += (a - pg.prev_action[v, c]) ** 2
            pg.prev_action[v, c] = a
            pg.prev_thrust[v, c] = cmd[v, c]
        wq = wv[q - 1]
        terms[T_POTENTIAL_GAIN] = phi - pg.potential[v]
        terms[T_EN_ROUTE] = not holding0
        terms[T_SPEED_ERROR] = abs(sp - rt.ref_speed[v]) / rt.ref_speed[v]
        terms[T_LEG_ERROR] = leg_error
        terms[T_CLEARANCE] = out.clearance[v]
        terms[T_NEWLY_REACHED] = out.newly[v]
        terms[T_COMPLETED] = pg.last_reached[v] and not holding0
        terms[T_HOLDING] = holding0
        terms[T_HOLD_DISTANCE] = math.sqrt((px - wq[0]) ** 2 + (py - wq[1]) ** 2 + (pz - wq[2]) ** 2)
        terms[T_INSIDE_FRACTION] = inside_steps / world.n_sub
        terms[T_PENETRATION] = record[v, REC_MAX_PENETRATION]
        terms[T_FIRST_ENTRY] = inside and not pg.collided[v]
        terms[T_LEFT_BOX] = left_box
        terms[T_TERMINATED] = out.terminated[v]
        terms[T_STEPS_LEFT] = rules.max_steps - pg.steps[v]
        terms[T_ACTION_CHANGE] = du2
        out.reward[v] = step_reward(rules.weights, terms, rules.hold_radius_m)
        pg.potential[v] = phi
        if inside:
            pg.collided[v] = True
        fill_paper_row(obs[v], s, wv, q, j, pg.last_reached[v], rt.ref_speed[v], pg.prev_thrust[v],
                       pg.to_obstacle[v], out.nearest[v] >= 0)
    dynamics.realized_thrust(vehicles, out.realized)


@functools.lru_cache(maxsize=4096)
def _dryden(turbulence: str, altitude_m: float, V: float, T: float):
    """``realism.dryden_discrete``, cached: a batch of episodes shares a handful of (class, V)."""
    return dryden_discrete(turbulence, altitude_m, V, T)


@numba.njit(cache=True)
def _measure_rows(state, routes, progress, obstacles, n_slots, noisy, std, bias, stream, obs):
    """The paper observation rows of the vehicles of the mask ``noisy``, rebuilt from the
    measured state (``realism.measured_state``): every entry derived from the position, velocity,
    attitude and body rates, the vector to the obstacle and the obstacle slots included. The
    truth (``progress.to_obstacle``, the reward, the info) is left as it is."""
    meas = np.empty(state.shape[1])
    to = np.empty(3)
    work = obstacle_workspace(obstacles.n_faces.shape[1])
    rt, pg = routes, progress
    for v in range(state.shape[0]):
        if not noisy[v]:
            continue
        measured_state(state[v], std[v], bias[v], stream, v, meas)
        nearest, _ = observe_obstacles(obs[v], meas[0], meas[1], meas[2], obstacles.normals[v],
                                       obstacles.offsets[v], obstacles.n_faces[v], n_slots, to, work)
        fill_paper_row(obs[v], meas, rt.waypoints[v], rt.n_waypoints[v], pg.wp_index[v],
                       pg.last_reached[v], rt.ref_speed[v], pg.prev_thrust[v], to, nearest >= 0)
