"""MPCAgent: the incremental MPC as a deterministic agent with SB3's predict() (eq. 36)."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from wpmpc_gym import observation as ob
from wpmpc_gym.actions import hover_thrust, to_normalized
from wpmpc_gym.config import ConfigError, EnvConfig

from .. import avoidance as av
from ..envinfo import config_path_of, env_config_of
from .condensed import BackendFactory, CondensedMPC, Guidance, Plan
from .config import TERMINAL_SPEED_HEADROOM_M_S, MPCConfig, layered_config
from .faces import FACE_CODES, select_face_kernel
from .model import (
    kalman_gain,
    lag_decay,
    lag_time_constants,
    prediction_matrices,
    realized_acceleration,
    velocity_form_state,
)
from .reference import reference, reference_kernel
from .status import FaceReason, SolveStatus

#: zero previous state and lag gain (a step without memory)
_ZERO3, _ZERO6 = np.zeros(3), np.zeros(6)


class MPCAgent:
    """The paper's MPC with Stable-Baselines3's ``predict()`` API (a ``PolicyPredictor``).

    Build it with :meth:`from_env` (reads the env's configuration, never its state). Call
    ``predict(obs)`` with one observation (obs_dim,) or a VecEnv batch (n, obs_dim); pass
    ``episode_start`` (as SB3's ``evaluate_policy`` does) or call :meth:`reset` at new episodes.
    After each call, ``last_plans[i]`` holds env i's :class:`Plan`, ``counters[i]`` its step
    counts by status and ``last_row_times_s[i]`` its compute time. ``backend_factory`` replaces the QP backend constructor (benchmarks wrap
    the solver with it).
    """

    def __init__(self, env_cfg: EnvConfig, mpc_cfg: MPCConfig | None = None,
                 backend_factory: BackendFactory | None = None):
        if env_cfg.observation != "paper":
            raise ConfigError(f"the MPC reads the paper observation; the env has "
                              f"observation={env_cfg.observation!r}")
        self.env_cfg = env_cfg
        self.cfg = mpc_cfg or MPCConfig()
        self.cfg.validate()
        self.backend_factory = backend_factory
        self.normalized = env_cfg.normalize_actions
        self.f_min = np.array(env_cfg.thrust_min_n, dtype=float)
        self.f_max = np.array(env_cfg.thrust_max_n, dtype=float)
        self.mass = env_cfg.vehicle.mass_kg
        self.g = np.array([0.0, 0.0, -env_cfg.vehicle.gravity_m_s2])
        self.f_hover = hover_thrust(self.mass, env_cfg.vehicle.gravity_m_s2)
        self.T = env_cfg.control_period_s
        self.F = env_cfg.max_obstacle_faces
        #: obstacle slots of the paper observation (nearest first) the MPC reads: each one an
        #: obstacle block of the QP (the paper's rule or the predictive planes per obstacle)
        self.slots = env_cfg.observed_obstacles if self.cfg.obstacles_used is None \
            else min(env_cfg.observed_obstacles, self.cfg.obstacles_used)
        self.obs_slots = env_cfg.observed_obstacles  # the slots the observation holds
        #: predictive mode: obstacles the plan comes near are active too (mpc.plan_activation)
        self.plan_activation = (self.cfg.plan_activation if self.cfg.plan_activation is not None
                                else self.obs_slots > 1)
        self.braking = av.weakest_braking(self.f_min, self.f_max, self.mass,
                                          env_cfg.vehicle.gravity_m_s2)
        self.u_min = self.f_min / self.mass + self.g  # eq. (15): the input box, m/s^2
        self.u_max = self.f_max / self.mass + self.g
        predictive = self.cfg.avoidance == "predictive"
        lag_on = self.cfg.lag_model if self.cfg.lag_model is not None else predictive
        #: (3,) lag time constants of the design model (s), or None (Assumption 2: f = f_bar)
        self.lag_s = lag_time_constants(env_cfg, self.cfg.lag_time_constant_s) if lag_on else None
        if self.lag_s is not None:
            e = lag_decay(self.T, self.lag_s)
            self._lag_gain = np.where(e > 0, (1 - e) / np.where(e > 0, e, 1.0), 0.0)
        self.terminal = predictive and self.cfg.obstacle_avoidance and self.cfg.terminal_braking
        # the real world: the delay predicted over (by default in the predictive mode), the
        # disturbance estimated (off by default); the paper mode stays literal
        comp = self.cfg.delay_compensation if self.cfg.delay_compensation is not None else predictive
        #: control steps between the observed state and the landing of this step's action
        self.delay = (env_cfg.action_delay_steps + env_cfg.observation_delay_steps) if comp else 0
        est = self.cfg.disturbance_estimate
        self.estimate = est if est is not None else False  # (default: the ablation decides)
        M1 = prediction_matrices(self.T, 1, self.lag_s)
        self._At, self._Bt = M1["At"], M1["Bt"]  # z+ = At z + Bt Delta u (velocity form)
        self._sent: list[list[np.ndarray]] = []  # per env: the last `delay` inputs u sent, oldest first
        self._dist: list[np.ndarray] = []  # per env: the disturbance estimate (m/s^2, G)
        self._a_prev: list[np.ndarray | None] = []  # per env: the realized acceleration a step ago
        # the measurement filter: by default on in the predictive mode when the env declares sensor
        # noise, with the declared stds (the designer knows the sensor's specification)
        noise = env_cfg.realism[2]
        mf = self.cfg.measurement_filter
        self.filtering = bool(mf) if mf is not None else (predictive and noise is not None)
        p_std, v_std = self.cfg.filter_position_std_m, self.cfg.filter_velocity_std_m_s
        if mf is None and noise is not None:
            p_std = max(math.hypot(noise.std[0], noise.bias_std[0]), 1e-4)
            v_std = max(math.hypot(noise.std[3], noise.bias_std[3]), 1e-4)
        #: the filter's steady-state gain (2, 2) per axis: [position; velocity] from their measurement
        self._kf_gain = kalman_gain(self.T, p_std, v_std, self.cfg.filter_acceleration_std_m_s2) \
            if self.filtering else None
        self._kf: list[np.ndarray | None] = []  # per env: the filtered [r; v] (6,)
        self.qps: list[CondensedMPC] = []
        self._prev_x: list[np.ndarray | None] = []
        self._prev_plan: list[np.ndarray | None] = []
        self._detour: list[tuple[bytes, np.ndarray] | None] = []  # (obstacle key, point)
        self._face_cache: list[list[tuple[bytes, np.ndarray, np.ndarray] | None]] = []
        self.last_plans: list[Plan | None] = []
        self.counters: list[dict[str, int]] = []
        #: (n,) wall time (s) of each row of the last predict() call: its share of the batch
        self.last_row_times_s: np.ndarray = np.zeros(0)

    @classmethod
    def from_env(cls, env: Any, config: str | None = None,
                 backend_factory: BackendFactory | None = None, **overrides: Any) -> MPCAgent:
        """An agent for ``env`` (a gym env, wrapper or VecEnv): vehicle, boxes, T and action space
        from the env's config; MPC parameters from the ``mpc`` section of ``config`` (default: the
        file the env was built from, if any), then ``overrides``, all validated here."""
        path = config if config is not None else config_path_of(env)
        return cls(env_config_of(env), layered_config(path, overrides), backend_factory)

    def setup(self, n: int) -> None:
        """Build the QPs for n envs (done by the first predict() of a batch of n)."""
        if len(self.qps) == n:
            return
        e = self.env_cfg
        self.qps = [CondensedMPC(self.cfg, self.T, self.mass, e.vehicle.gravity_m_s2,
                                 np.array(e.position_min_m), np.array(e.position_max_m),
                                 self.f_min, self.f_max, self.backend_factory, self.lag_s,
                                 self.terminal, self.slots, **self._qp_options())
                     for _ in range(n)]
        self._prev_x = [None] * n
        self._sent = [[np.zeros(3) for _ in range(self.delay)] for _ in range(n)]  # hover: u = 0
        self._dist = [np.zeros(3) for _ in range(n)]
        self._a_prev = [None] * n
        self._kf = [None] * n
        self._prev_plan = [None] * n
        self._detour = [None] * n
        self._face_cache = [[None] * self.slots for _ in range(n)]
        self.last_plans = [None] * n
        self.counters = [_new_counter() for _ in range(n)]

    def _qp_options(self) -> dict[str, Any]:
        """Extra keyword arguments of the QPs' construction (the tracking cost of eq. (36));
        the safety filter builds them with its own cost."""
        return {}

    def _solve(self, i: int, qp: CondensedMPC, z: np.ndarray, u_prev: np.ndarray, g: Guidance,
               o: np.ndarray) -> Any:
        """Env i's QP solve of this step (the MPC's: eq. (36) under the step's rows)."""
        return qp.solve(z, u_prev, g.ybar, g.planes, g.alternatives, g.terminal, o[ob.OBS_VELOCITY])

    def diagnostics(self, i: int = 0) -> dict[str, int]:
        """Env i's named per-episode counts (``agents.protocol``), from ``counters[i]``: steps
        solved by a fallback (softened or hold), steps the solver stopped early, steps with no
        face selected, steps on an alternative plan."""
        c = self.counters[i]
        return {"qp_fallback_steps": c.get("soft_fallback", 0) + c.get("hold_fallback", 0)
                + c.get("backup", 0),
                "qp_inaccurate_steps": c.get("inaccurate", 0), "no_face_steps": c.get("face_no_face", 0),
                "alternative_steps": c.get("alternative", 0)}

    def decision(self, i: int = 0) -> dict | None:
        """Env i's decision at the last ``predict()`` (``agents.protocol``): the face of the
        plan (-1: none), why, and the solve status; None before the first call."""
        p = self.last_plans[i] if i < len(self.last_plans) else None
        return None if p is None else {"face": p.face, "reason": p.face_reason, "status": p.status}

    def reset(self, index: int | None = None) -> None:
        """Forget the memory of env ``index`` or of all envs: x_{k-1}, the previous plan, the
        detour point, the solver state and the step counters (as in a newly built agent)."""
        for i in range(len(self.qps)) if index is None else [index]:
            self._prev_x[i] = None
            self._sent[i] = [np.zeros(3) for _ in range(self.delay)]
            self._dist[i] = np.zeros(3)
            self._a_prev[i] = None
            self._kf[i] = None
            self._prev_plan[i] = None
            self._detour[i] = None
            self.qps[i].reset()
            self.counters[i] = _new_counter()

    def predict(self, observation: np.ndarray | dict[str, np.ndarray],
                state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3-style: (action(s) in the env's action space, None). Deterministic always."""
        t0 = time.perf_counter()
        if isinstance(observation, dict):
            raise ValueError("the MPC takes the paper observation array, not a dict")
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = np.atleast_2d(obs)
        dim = ob.obs_dim(self.F, "paper", self.obs_slots)
        if obs.ndim != 2 or obs.shape[1] != dim:
            raise ValueError(f"observation must have {dim} entries (max_obstacle_faces={self.F}, "
                             f"observed_obstacles={self.obs_slots}), got shape {np.shape(observation)}")
        if not math.isfinite(float(obs.sum())) and not np.all(np.isfinite(obs)):
            raise ValueError("observation holds NaN or inf")  # a finite sum: all finite
        n = obs.shape[0]
        self.setup(n)
        if episode_start is not None:
            starts = np.atleast_1d(np.asarray(episode_start))
            if starts.shape != (n,):
                raise ValueError(f"episode_start must have one entry per observation ({n}), got "
                                 f"shape {starts.shape}")
            for j in np.nonzero(starts)[0].tolist():
                self.reset(j)
        actions = np.empty((n, 3))
        times = np.empty(n)
        for i in range(n):
            actions[i] = self._act(i, obs[i])
            t1 = time.perf_counter()
            times[i] = t1 - t0  # row 0 carries the call's checks
            t0 = t1
        self.last_row_times_s = times
        return (actions[0] if single else actions), None

    def _act(self, i: int, o: np.ndarray) -> np.ndarray:
        # the rotors' acceleration now (attitude and thrust: the filter leaves them as they are),
        # read by the measurement filter and the disturbance estimate
        reads_a = self.filtering or self.estimate
        a_now = realized_acceleration(o, self.mass, self.g) if reads_a else _ZERO3
        if self.filtering:
            o = self._filtered(i, o, a_now)
        y = o[ob.OBS_POSITION]
        prev = self._prev_x[i]
        lag = self.lag_s is not None
        u_prev = np.empty(3)
        z = np.empty(12 if lag else 9)
        # u_{k-1} by eq. (7) and z = [x_k - x_{k-1}; Delta a_k (lag model); y_k] (eq. (6), at rest
        # before the first step), in one compiled pass: velocity_form_state
        velocity_form_state(o, _ZERO6 if prev is None else prev, prev is not None, self.mass, self.g,
                             self._lag_gain if lag else _ZERO3, lag, u_prev, z)
        self._prev_x[i] = o[0:6].copy()  # [r; r'] of eq. (6): OBS_POSITION then OBS_VELOCITY
        if self.estimate:
            self._estimate_disturbance(i, o, prev, a_now)
        if reads_a:
            self._a_prev[i] = a_now
        if self.delay:
            z, u_prev, o = self._over_the_delay(i, o, z, u_prev)
            y = o[ob.OBS_POSITION]
        w = o[ob.OBS_WAYPOINT]
        hold = bool(o[ob.OBS_LAST_REACHED])
        v_ref = float(o[ob.OBS_REFERENCE_SPEED])
        qp = self.qps[i]
        g = self._guidance(i, o, y, w, hold, v_ref, qp.N)
        ybar, face, reason = g.ybar, g.face, g.reason
        sol = self._solve(i, qp, z, u_prev, g, o)
        self._prev_plan[i] = sol.Y
        u = u_prev + sol.dU[:3]
        if self.delay:
            self._sent[i] = self._sent[i][1:] + [u.copy()]
        f = self.mass * (u - self.g)  # eq. (7) inverted
        f = np.minimum(np.maximum(f, self.f_min), self.f_max)  # solver tolerance only
        c = self.counters[i]
        c["steps"] += 1
        c["solver_errors"] = qp.solver_errors
        c[_STATUS_KEY[sol.status]] += 1
        c[_FACE_KEY[reason]] += 1
        self.last_plans[i] = Plan(sol.Y, ybar, face, reason, sol.status, sol.qp_status,
                                  sol.iterations, sol.solve_time_s, f.copy(), g.detour)
        return to_normalized(f, self.f_min, self.f_max, self.f_hover) if self.normalized else f

    def _filtered(self, i: int, o: np.ndarray, a_now: np.ndarray) -> np.ndarray:
        """The observation with its position and velocity replaced by the measurement filter's
        (``mpc.measurement_filter``): per axis x = [r; v] predicted over T with the realized
        acceleration (the mean of its last two values, plus the disturbance estimate when on),
        then corrected by the steady-state Kalman gain towards the measured [r; v]."""
        x = self._kf[i]
        meas = o[0:6]
        if x is None:
            x = meas.copy()
        else:
            a_prev = self._a_prev[i] if self._a_prev[i] is not None else a_now
            a = 0.5 * (a_now + a_prev) + (self._dist[i] if self.estimate else 0.0)
            T = self.T
            r = x[0:3] + T * x[3:6] + 0.5 * T * T * a
            v = x[3:6] + T * a
            K = self._kf_gain
            assert K is not None  # built with the filter on
            er, ev = meas[0:3] - r, meas[3:6] - v
            x = np.concatenate([r + K[0, 0] * er + K[0, 1] * ev, v + K[1, 0] * er + K[1, 1] * ev])
        self._kf[i] = x
        o = o.copy()
        o[0:6] = x
        return o

    def _estimate_disturbance(self, i: int, o: np.ndarray, prev: np.ndarray | None,
                              a_now: np.ndarray) -> None:
        """Update env i's lumped disturbance estimate d (m/s^2, G): the velocity change over the
        last step less the acceleration the rotors realized (the mean of its values at the two
        observations, ``realized_acceleration``: attitude and thrust, gravity included), filtered
        by d += gain (residual - d). A constant push f_d reads as f_d / m; model error (mass,
        drag, lag) as the share of it the design model misses."""
        a_prev = self._a_prev[i]
        if prev is not None and a_prev is not None:
            resid = (o[ob.OBS_VELOCITY] - prev[3:6]) / self.T - 0.5 * (a_now + a_prev)
            self._dist[i] += self.cfg.disturbance_gain * (resid - self._dist[i])

    def disturbance(self, i: int = 0) -> np.ndarray:
        """Env i's disturbance estimate (m/s^2, G; zeros when ``disturbance_estimate`` is off)."""
        return self._dist[i].copy() if i < len(self._dist) else np.zeros(3)

    def _over_the_delay(self, i: int, o: np.ndarray, z: np.ndarray, u_prev: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The state this step's action lands on: z rolled ``delay`` steps ahead through the
        design model (velocity form, z+ = At z + Bt Delta u) with the inputs sent since the
        observed state (already in flight), u_{k-1} the last of them, and the observation with
        the predicted position, velocity and previous thrust (what the guidance reads)."""
        z = z.copy()
        v = o[ob.OBS_VELOCITY].copy()
        up = u_prev
        for u in self._sent[i]:
            z = self._At @ z + self._Bt @ (u - up)
            up = u
            v = v + z[3:6]  # Delta v of the step
        o = o.copy()
        o[ob.OBS_POSITION] = z[-3:]
        o[ob.OBS_VELOCITY] = v
        o[ob.OBS_PREV_THRUST] = self.mass * (up - self.g)
        return z, up.copy(), o

    def _box_braking(self, n: np.ndarray) -> float:
        """The largest acceleration along unit n that the input box gives (m/s^2): its support
        function in the direction n (gravity included, eq. (15))."""
        return float(np.sum(np.maximum(n * self.u_min, n * self.u_max)))

    def _braking_along(self, i: int, n: np.ndarray, a_box: float) -> float:
        """The braking a (m/s^2) along unit n that the thrust box's ``a_box`` leaves with the
        disturbance estimate: a_box + n . d (a push along n helps), at least 10 % of a_box."""
        if not self.estimate:
            return a_box
        return max(a_box + float(n @ self._dist[i]), 0.1 * a_box)

    def _guidance(self, i: int, o: np.ndarray, y: np.ndarray, w: np.ndarray, hold: bool,
                  v_ref: float, N: int) -> Guidance:
        """The reference and obstacle rows of this step: eqs. (33)-(34) and the paper's face
        rule (Section 3.3) applied to each observed obstacle, or the predictive mode's planes
        (``_predictive``). Face and reason reported: the nearest obstacle's."""
        obstacles = self._obstacles(i, o) if self.cfg.obstacle_avoidance else []
        if obstacles and self.cfg.avoidance == "predictive":
            g = self._predictive(i, y, o[ob.OBS_VELOCITY], w, hold, v_ref, obstacles, N)
            if g.planes is not None and g.planes[0] is not None and self.cfg.face_alternatives:
                # built only if the planned rows turn out infeasible (rarely: most steps solve)
                normals, offsets, _ = obstacles[0]
                g = g._replace(alternatives=lambda: self._face_alternatives(y, normals, offsets, N))
            return g
        ybar = np.empty((N, 3))
        reference_kernel(y, w, v_ref, self.T, hold, ybar)
        if not obstacles:
            return Guidance(ybar, -1, FaceReason.OFF, None)
        # Section 3.3 per obstacle: each one within beta contributes its selected face's row
        planes: list = [None] * self.slots
        face, reason = -1, FaceReason.BEYOND_BETA
        for s, (normals, offsets, dist) in enumerate(obstacles):
            f, code = select_face_kernel(y, w, normals, offsets, dist, self.cfg.perception_radius_m,
                                         self.cfg.face_rule == "max_margin",
                                         self.cfg.no_face_rule == "vehicle_face")
            if s == 0:
                face, reason = f, FACE_CODES[code]
            if f >= 0:
                planes[s] = (np.broadcast_to(normals[f], (N, 3)), np.full(N, float(offsets[f])))
        return Guidance(ybar, face, reason, planes if any(p is not None for p in planes) else None)

    def _obstacles(self, i: int, o: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """The observed obstacles, nearest first: (unit normals (n_s, 3), offsets (n_s,),
        distance to the vehicle (m)) of every occupied slot of the paper observation."""
        out = []
        for s in range(self.slots):
            to0, has, faces0 = ob.obstacle_slot(s, self.F)
            if not o[has] > 0:
                break  # slots fill nearest first: the rest are empty
            normals, offsets = self._faces(i, s, o[faces0:faces0 + 4 * self.F])
            to = o[to0:to0 + 3]
            out.append((normals, offsets, math.sqrt(to[0] * to[0] + to[1] * to[1] + to[2] * to[2])))
        return out

    def _faces(self, i: int, s: int, block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """An obstacle's real faces (unit normals (n_s, 3), offsets (n_s,)) from the padded face
        rows ``block`` (4F,) of slot s; parsed once per distinct obstacle in env i's slot s."""
        key = block.tobytes()
        cached = self._face_cache[i][s]
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        fa = block.reshape(self.F, 4)
        real = np.abs(fa[:, :3]).sum(axis=1) > 0.5  # unit normals vs [0, 0, 0] padding
        normals = np.ascontiguousarray(fa[real, :3])
        offsets = np.ascontiguousarray(fa[real, 3])
        self._face_cache[i][s] = (key, normals, offsets)
        return normals, offsets

    def _predictive(self, i: int, y: np.ndarray, v: np.ndarray, w: np.ndarray, hold: bool,
                    v_ref: float, obstacles: list[tuple[np.ndarray, np.ndarray, float]], N: int
                    ) -> Guidance:
        """Reference, obstacle rows and terminal condition of the predictive mode.

        ``obstacles``: the observed obstacles nearest first, (normals, offsets, distance). Each
        one within the activation distance gets its own block of per-step separating planes and
        its own terminal rows; the detour goes round the nearest obstacle that blocks the leg,
        the governor slows for the nearest one the overshoot would reach.

        Terminal condition (``terminal_braking``), safe by construction under the design model:
        let the plan's last point y_N with velocity v_N face the plane n . y >= c (the per-step
        separating plane of step N, margin included), d = n . y_N - c its distance and
        s = -n . v_N its speed towards the plane. With the best acceleration a away from the
        plane that the thrust box gives (its support function in the direction n, times
        ``braking_fraction``), the vehicle can stop short of the plane after the horizon iff
        d >= f(s) = s_+^2 / (2 a), and that set is invariant under full braking (d - s^2/(2a)
        stays constant while braking): a plan ending in it has a safe continuation, braking at a.
        The set is convex but not polyhedral. Its inner approximation by K linear rows: f is
        convex, so the chords between the knots s_j = j s_top / K lie above it on their own
        interval, and their maximum is f's piecewise-linear interpolant, >= f on [0, s_top];
        with s <= s_top as one more row,
            n . y_N + alpha_j (n . v_N) >= c - beta_j,  alpha_j = (s_j + s_j+1) / (2 a),
            beta_j = s_j s_j+1 / (2 a),  j < K;   -n . v_N <= s_top
        define a subset of the safe set, conservative by at most (s_top / K)^2 / (8 a)
        (4 cm at s_top = 5 m/s, K = 8, a = 0.8 m/s^2). s_top = max(speed, v_ref) + 1 m/s
        (``TERMINAL_SPEED_HEADROOM_M_S``), so the last row binds only in a plan that speeds up.
        The QP keeps its variables and its other rows; K + 1 dense rows are added per obstacle.
        With several obstacles the rows of each hold at once; braking for one plane does not
        certify the braking path against another (the path is straight along -n only for
        braking straight away), so the guarantee is per obstacle.
        The guarantee is for a fixed plane and the model; the planes are re-derived from the
        previous plan each step and the vehicle lags its model, so collisions remain possible
        and are measured (results/adversarial/).

        Plan activation (``plan_activation``; on by default when several obstacles are observed):
        an obstacle beyond the activation distance is active too when the shifted previous plan
        (before there is one, the reference) comes within ``activation_base_m`` of it, and a
        plan point inside an obstacle takes the vehicle's own separating plane, not the face
        nearest to that point. Without it, a vehicle at rest below a box its reference climbs
        through plans straight through it (its speed, and so its activation distance, is small),
        the box activates once the plan is inside it, the points' nearest faces are the far
        ones, the QP is infeasible and the softened plan flies on into the box (hard course
        900275, ``results/courses/``).

        Reference governor (``speed_governor``): the reference of eqs. (33)-(34) runs at v_ref
        but slows into its end point p (the waypoint, or the detour point) to
        v_end = sqrt(2 a_g (D - 0.1 m)), D the distance from p along the approach direction to
        the nearest obstacle inflated by ``governor_margin_m`` (v_ref when that ray misses them), so the
        overshoot past p at the governor's braking a_g (``governor_braking_fraction`` of the
        weakest braking) stays short of the obstacle: the slow-down happens only where the
        geometry demands it.
        """
        cfg = self.cfg
        ybar, detour = self._predictive_reference(i, y, w, hold, v_ref, obstacles, N)
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        reach = self._activation_distance(speed)
        follow = self.plan_activation
        if obstacles[0][2] > reach and not follow:  # the nearest is beyond: so are the others
            return Guidance(ybar, -1, FaceReason.BEYOND_BETA, None, detour)
        prev = self._prev_plan[i]
        # the previous plan shifted by one step (its last point repeated), built only for an
        # active obstacle; the reference before there is a plan. Its distance to an obstacle
        # is its points' from 1 on (the repeated point adds none)
        near = ybar if prev is None else (prev[1:] if len(prev) > 1 else prev)
        plan = ybar if prev is None else None
        planes: list = [None] * self.slots
        terminal: list = [None] * self.slots
        for s, (normals, offsets, dist) in enumerate(obstacles):
            if dist > reach and not (follow and av.path_within(near, normals, offsets, cfg.activation_base_m)):
                if follow:
                    continue
                break  # nearest first: the rest are beyond too
            if plan is None:
                assert prev is not None
                plan = np.concatenate((prev[1:], prev[-1:]))
            pts = plan if cfg.per_step_planes else None
            if pts is not None:
                n_i, c_i = av.separating_planes(pts, normals, offsets, y if follow else None,
                                                cfg.plan_through == "beyond")
            else:
                n1, c1 = av.separating_planes(y[None], normals, offsets)
                n_i, c_i = np.repeat(n1, N, axis=0), np.repeat(c1, N)
            c_i = c_i + cfg.safety_margin_m
            if cfg.intersample_margin and pts is not None:
                c_i = c_i + _half_steps(y, pts)
            planes[s] = (n_i, c_i)
            if self.terminal:
                n_t = n_i[-1]
                a_n = self._braking_along(i, n_t, cfg.braking_fraction * self._box_braking(n_t))
                s_top = max(speed, v_ref) + TERMINAL_SPEED_HEADROOM_M_S
                terminal[s] = (n_t, float(c_i[-1]), max(a_n, 0.05), s_top)
        if all(p is None for p in planes):
            return Guidance(ybar, -1, FaceReason.BEYOND_BETA, None, detour)
        normals0, offsets0, _ = obstacles[0]
        face = int(np.argmax(normals0 @ y - offsets0))
        return Guidance(ybar, face, FaceReason.PLANES, planes, detour,
                        terminal if self.terminal else None)

    def _predictive_reference(self, i: int, y: np.ndarray, w: np.ndarray, hold: bool, v_ref: float,
                              obstacles: list[tuple[np.ndarray, np.ndarray, float]], N: int
                              ) -> tuple[np.ndarray, np.ndarray | None]:
        """The predictive mode's reference (N, 3) and detour point (or None): eqs. (33)-(34)
        towards w, through the detour point round the nearest obstacle the leg meets, slowed
        by the reference governor for every observed obstacle (``_predictive``'s docstring)."""
        cfg = self.cfg
        detour = None
        through = True
        if cfg.detour and not hold:
            prev = self._detour[i]
            for normals, offsets, dist in obstacles:  # nearest first: the nearest blocking one
                key = normals.tobytes() + offsets.tobytes()
                detour, through = av.detour_point(y, w, normals, offsets, cfg.detour_margin_m,
                                                  prev[1] if prev is not None and prev[0] == key
                                                  else None, dist)
                if detour is not None:
                    break
            self._detour[i] = None if detour is None else (key, detour)
        else:
            self._detour[i] = None
        targets = [w] if detour is None else ([detour, w] if through else [detour])
        if cfg.speed_governor and not hold:
            a_g = cfg.governor_braking_fraction * self._weakest_braking(i)
            start = y if len(targets) == 1 else targets[-2]
            v_end = min(av.overshoot_speed(start, targets[-1], normals, offsets, cfg.governor_margin_m,
                                           v_ref, a_g) for normals, offsets, _ in obstacles)
            if detour is None and v_end >= v_ref:  # nothing to slow for: eqs. (33)-(34) as is
                ybar = np.empty((N, 3))
                reference_kernel(y, w, v_ref, self.T, hold, ybar)
            else:
                ybar = av.polyline_reference(y, targets, v_ref, self.T, N, v_end, a_g)
        elif detour is None:
            ybar = reference(y, w, v_ref, self.T, N, hold)
        else:  # on to w only when that leg clears the obstacle; else stop at the detour point
            ybar = av.polyline_reference(y, targets, v_ref, self.T, N)
        return ybar, detour

    def _weakest_braking(self, i: int) -> float:
        """The weakest braking over the directions (m/s^2): the thrust box's, less the
        disturbance estimate's size (it may push against any of them), at least 10 % of it."""
        if not self.estimate:
            return self.braking
        return max(self.braking - float(np.linalg.norm(self._dist[i])), 0.1 * self.braking)

    def _activation_distance(self, speed: float) -> float:
        """The predictive mode's perception distance at ``speed`` (m/s): beta, or, with
        ``speed_activation``, the distance the braking needs (the terminal rows' braking plus
        the lag when they are on)."""
        cfg = self.cfg
        if not cfg.speed_activation:
            return cfg.perception_radius_m
        if self.terminal:  # early enough for the terminal rows: their braking, plus the lag
            lag = 0.0 if self.lag_s is None else float(self.lag_s[0])
            return av.activation_distance(speed, cfg.activation_base_m,
                                          cfg.braking_fraction * self.braking,
                                          cfg.reaction_time_s + lag)
        return av.activation_distance(speed, cfg.activation_base_m, self.braking,
                                      cfg.reaction_time_s)

    def _face_alternatives(self, y: np.ndarray, normals: np.ndarray, offsets: np.ndarray,
                           N: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """One face on every step, for each face whose exterior holds the vehicle (tried, in face
        order, only when the planned rows are infeasible; the cheapest feasible one is used)."""
        sr = normals @ y - offsets
        alts = []
        for j in np.nonzero(sr >= 0)[0]:
            alts.append((np.broadcast_to(normals[j], (N, 3)),
                         np.full(N, float(offsets[j]) + self.cfg.safety_margin_m)))
        return alts


def _half_steps(y: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Half the longer of the two predicted steps next to each point of ``pts`` (N, 3), m (the
    first one's from the vehicle at y; the last one's, the two steps before it, as the shifted
    plan repeats its last point): ``intersample_margin``. The distance to a convex obstacle is
    1-Lipschitz, so a chord of length L whose ends keep m + L/2 from the obstacle keeps m along
    its length."""
    seg = np.sqrt(np.sum(np.diff(np.vstack([y[None], pts]), axis=0) ** 2, axis=1))  # (N,)
    after = np.append(seg[1:], seg[-2] if len(seg) > 1 else seg[-1])
    return 0.5 * np.maximum(seg, after)


def _new_counter() -> dict[str, int]:
    """Env i's step counters: one per solve status and face reason, steps, solver errors."""
    keys = ([s.value for s in SolveStatus] + ["steps", "solver_errors"]
            + ["face_" + r.value for r in FaceReason])
    return {k: 0 for k in keys}


#: Counter keys of each status and face reason (looked up per step).
_STATUS_KEY = {s: s.value for s in SolveStatus}
_FACE_KEY = {r: "face_" + r.value for r in FaceReason}
