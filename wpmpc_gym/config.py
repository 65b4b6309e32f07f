"""Configuration: typed dataclasses with the paper's values as defaults, YAML loading, validation.

Every number has its SI unit in its name (``_m``, ``_m_s``, ``_n``, ``_s``, ``_hz``, ``_kg``...).
Frames: ground frame G (z up, gravity along -z_G) and body frame B (z_B along the rotor axes).

A config file is YAML with the sections ``vehicle``, ``env``, ``reward`` (read by the
environment) and ``mpc`` (read by the MPC agent, never by the environment). Unknown sections
or keys raise :class:`ConfigError` naming them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

# ---------------------------------------------------------------- what the layers above provide
# config.py is data at the bottom of the package: it imports none of the modules built on it.
# The few checks that need one of them (the obstacle parser and kinds of ``obstacle.py``, the
# mission sampler's keywords of ``mission.py``) call what that module registers here when it is
# imported; ``wpmpc_gym/__init__`` imports both before any config can be built.
_PROVIDED: dict[str, Any] = {}


def provide(name: str, value: Any) -> None:
    """Register ``value`` under ``name`` for the checks above (called by the providing module)."""
    _PROVIDED[name] = value


def provided(name: str) -> Any:
    """What the module above registered under ``name``."""
    try:
        return _PROVIDED[name]
    except KeyError:
        raise RuntimeError(f"wpmpc_gym.config needs {name!r}, registered by a module of the package "
                           "on import: import wpmpc_gym first") from None


#: Version of each observation layout (``wpmpc_gym.observation``): bumped whenever an entry's
#: meaning, order or scale changes. Here, as data, so that the config can check a layout name.
LAYOUT_VERSIONS = {"paper": 1, "rl": 3}
#: the RL layout's version with several observed obstacles (observed_obstacles > 1)
RL_SLOTS_VERSION = 4

#: Sections a config file may hold. The env reads the first three; agents read ``mpc``.
KNOWN_SECTIONS = ("vehicle", "env", "reward", "mpc")

#: Short names accepted by ``gym.make``/``reset(options=...)`` for the mission fields.
ALIASES = {
    "waypoints": "waypoints_m",
    "reference_speed": "reference_speed_m_s",
    "disturbance_force": "disturbance_force_n",
    "detection_radius": "detection_radius_m",
    "difficulty": "course_difficulty",
}

#: The default mission: the paper's trajectory 1 (Section 4.2), ground frame, metres. Both
#: trajectories and cubes of the evaluation live in configs/scenarios/paper.yaml.
TRAJECTORY_1_M = ((0.0, 0.0, 0.0), (8.0, 1.0, 5.0), (8.0, 5.0, 5.0), (25.0, 5.0, 5.0))
#: Cube for trajectory 1 (the paper lost its numbers; placement rule in configs/README.md).
CUBE_1_M = {"box_min_m": [9.7, 1.8, 4.25], "box_max_m": [11.2, 3.3, 5.75]}
#: The paper's trajectory 2 and its cube (w(3) 0.2 m above the cube's top face).
TRAJECTORY_2_M = ((9.0, 8.0, 16.0), (12.0, 11.0, 16.0), (12.0, 11.0, 10.5), (20.0, 11.0, 10.5))
CUBE_2_M = {"box_min_m": [11.2, 10.25, 8.8], "box_max_m": [12.7, 11.75, 10.3]}


#: Most waypoints one mission may hold (the simulation core's padded arrays).
MAX_WAYPOINTS = 16
#: Most obstacles one mission may hold (``max_obstacles``).
MAX_OBSTACLES = 64


class ConfigError(ValueError):
    """A configuration value or key is invalid; the message names the field and the value."""


@dataclass(frozen=True)
class VehicleConfig:
    """The paper's quadrotor (Section 4.1), plus configuration, and its inner attitude loop."""

    mass_kg: float = 1.0
    inertia_kg_m2: tuple[float, float, float] = (0.02, 0.02, 0.03)  # diag(J), body frame B
    arm_length_m: float = 0.2  # l, centre of mass to each rotor
    motor_time_constant_s: float = 0.01  # tau of the first-order motor-drive lag
    max_rotor_speed_rpm: float = 1.0e4  # omega_max; rotor speeds saturate in [0, omega_max]
    thrust_coefficient_n_s2: float = 3.13e-5  # kf: rotor thrust = kf * omega^2 [N/(rad/s)^2]
    torque_coefficient_n_m_s2: float = 7.5e-7  # kt: rotor drag torque = kt * omega^2
    attitude_kp_1_s2: float = 20.0  # Kp of the saturated PD law, tau = J(-Kp sat(e) - Kd w)
    attitude_kd_1_s: float = 8.0  # Kd of the saturated PD law
    attitude_error_limit_rad: float = 0.8  # saturation of the attitude error e in the PD law
    gravity_m_s2: float = 9.81
    #: diag(D) of the linear body drag f_B = -D v_air,B (N s/m, frame B); 0: none (the paper's
    #: vehicle). The air (``wind``, ``wpmpc_gym.realism``) acts through it.
    drag_coefficients_n_s_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def rotor_thrust_limit_n(self) -> float:
        """The most thrust the four rotors give, at max_rotor_speed_rpm (N): 4 kf w_max^2."""
        w_max = self.max_rotor_speed_rpm * 2.0 * math.pi / 60.0
        return 4.0 * self.thrust_coefficient_n_s2 * w_max * w_max

    def validate(self) -> None:
        _positive(self, "mass_kg", "arm_length_m", "motor_time_constant_s", "max_rotor_speed_rpm",
                  "thrust_coefficient_n_s2", "torque_coefficient_n_m_s2", "attitude_kp_1_s2",
                  "attitude_kd_1_s", "attitude_error_limit_rad", "gravity_m_s2")
        j = _vector(self.inertia_kg_m2, "vehicle.inertia_kg_m2", 3)
        if np.any(j <= 0):
            raise ConfigError(f"vehicle.inertia_kg_m2 must be positive, got {list(j)}")
        d = _vector(self.drag_coefficients_n_s_m, "vehicle.drag_coefficients_n_s_m", 3)
        if np.any(d < 0):
            raise ConfigError(f"vehicle.drag_coefficients_n_s_m must be >= 0, got {list(d)}")


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward; the terms and their bounds are tabled in ``wpmpc_gym.reward``."""

    progress: float = 0.5  # per control step of route gained at v_ref (potential difference)
    time: float = 0.5  # per control step until the last waypoint is reached
    speed: float = 1.0  # per unit of min(|speed - v_ref| / v_ref, 3) until the last waypoint (> time: reward.py)
    cross_track: float = 0.2  # per metre of min(distance to the current leg, 2 m)
    clearance: float = 0.5  # at zero clearance, fading linearly to 0 at clearance_scale_m
    clearance_scale_m: float = 1.0  # clearance beyond which the clearance term is 0
    waypoint_bonus: float = 10.0  # once per waypoint reached
    success_bonus: float = 100.0  # once, when the last waypoint is reached
    hold: float = 0.5  # per step at the last waypoint, fading to 0 at hold_radius_m
    collision: float = 5.0  # per control step spent inside the obstacle (fraction of it)
    penetration: float = 10.0  # per metre of maximum penetration depth in the step
    collision_entry: float = 500.0  # once, at the first entry into the obstacle (reward.py: why 500)
    out_of_bounds: float = 100.0  # once, when the vehicle leaves the position box
    effort: float = 0.02  # per squared change of the hover-centred normalized thrust
    # the termination charge's discount d: the bound for each of the n steps left, summed as
    # sum_{k<n} d^k; 1: the undiscounted n x bound (PPO's files); an off-policy file sets its gamma
    termination_discount: float = 1.0
    scale: float = 1.0  # a fixed factor on the whole reward (an off-policy critic's scale)

    def validate(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (is_real(v) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"reward.{f.name} must be a finite number >= 0, got {v!r}")
        if self.clearance_scale_m <= 0:
            raise ConfigError(f"reward.clearance_scale_m must be > 0, got {self.clearance_scale_m!r}")
        if not 0 < self.termination_discount <= 1:
            raise ConfigError("reward.termination_discount must be in (0, 1] (1: the undiscounted "
                              f"charge), got {self.termination_discount!r}")
        if self.scale <= 0:
            raise ConfigError(f"reward.scale must be > 0, got {self.scale!r}")


@dataclass(frozen=True)
class EnvConfig:
    """Everything the environment needs: mission, boxes, simulation rates, episode rules."""

    # Mission (Section 4.2, Table 1)
    waypoints_m: tuple = TRAJECTORY_1_M  # (q, 3) waypoint sequence w(1..q) in G
    reference_speed_m_s: float = 3.0  # v_ref
    detection_radius_m: float = 0.5  # lambda of eq. (35); the paper gives no value
    obstacle: Any = dataclasses.field(default_factory=lambda: dict(CUBE_1_M))  # box, polytope or None
    obstacles: Any = None  # several: a list of what obstacle takes (then obstacle is None); None: obstacle
    disturbance_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)  # f_d in G, constant
    position_min_m: tuple[float, float, float] = (-5.0, -5.0, -5.0)  # r_min, eq. (3)
    position_max_m: tuple[float, float, float] = (50.0, 50.0, 50.0)  # r_max, eq. (3)
    thrust_min_n: tuple[float, float, float] = (-1.0, -1.0, 2.0)  # f_min, eq. (5), in G
    thrust_max_n: tuple[float, float, float] = (1.0, 1.0, 20.0)  # f_max, eq. (5), in G
    # Simulation
    physics_rate_hz: float = 1000.0
    control_period_s: float = 0.1  # T: one env step
    time_limit_s: float = 40.0  # truncation
    hold_time_s: float | None = None  # truncate this long after w(q) is reached (training); None: off
    terminate_on_collision: bool = False
    normalize_actions: bool = False  # action in [-1, 1]^3, 0 = hover (wpmpc_gym.actions)
    max_obstacle_faces: int = 8  # padding of the obstacle half-spaces in the observation
    max_obstacles: int = 1  # K, the most obstacles a mission may hold (sizes the arrays)
    observed_obstacles: int = 1  # M, obstacle slots of the paper observation, nearest first
    observation: str = "paper"  # "paper" or "rl" (wpmpc_gym.observation)
    append_paper_observation: bool = False  # rl: the paper observation after the rl entries
    dtype: str = "float32"  # of the observation and action spaces: "float32" or "float64"
    # Starting state and random missions
    initial_position_noise_m: float = 0.0  # uniform +- noise on the start at w(1)
    random_mission: bool = False  # draw a new mission from the generator at every reset
    course_difficulty: str | None = None  # draw a course of this tier at every reset (courses.py)
    mission_options: dict = field(default_factory=dict)  # kwargs of mission.sample_mission
    hold_radius_m: float = 1.0  # metric: "held the last waypoint" means staying inside it
    # The real world (wpmpc_gym.realism), each off by default
    vehicle_randomization: dict = field(default_factory=dict)  # {vehicle field: [lo, hi] factor}
    wind: Any = None  # {mean_m_s | mean_speed_m_s, turbulence, altitude_m}; None: still air
    sensor_noise: Any = None  # "nominal" or {scale, std, bias_std}; None: exact observation
    push_force_n: float = 0.0  # a constant horizontal push of this size, direction drawn per episode
    action_delay_steps: int = 0  # the action applied this many control steps late (0-3)
    observation_delay_steps: int = 0  # the observation this many control steps old (0-3)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)

    #: Plausibility bounds: beyond them the simulation means nothing (ConfigError says why).
    MAX_REFERENCE_SPEED_M_S = 50.0  # a control step would move the reference 5 m
    MIN_REFERENCE_SPEED_M_S = 1e-3  # slower, the route in control steps at v_ref overflows
    MAX_TIME_LIMIT_S = 86400.0  # a day of flight: 864,000 control steps

    @property
    def substeps(self) -> int:
        """Physics steps per control period (validated to be a whole number)."""
        return int(round(self.control_period_s * self.physics_rate_hz))

    def validate(self) -> None:
        """Check every field (ConfigError names the first bad one); parse the obstacle once."""
        self.vehicle.validate()
        self.reward.validate()
        self._check_flags_and_choices()
        self._check_rates_and_limits()
        self._check_inner_loop()
        lo, hi = self._check_boxes()
        self._check_waypoints(lo, hi)
        # the obstacles' own checks (shape, size, numbers); parsed once, here: missions read them
        # (obstacle_shapes) instead of parsing them again
        object.__setattr__(self, "_obstacle_shapes", self._parse_obstacles())
        object.__setattr__(self, "_realism", self._parse_realism())

    def _parse_realism(self) -> tuple:
        """(randomization, wind, sensor noise) parsed by ``wpmpc_gym.realism`` (None: off), the
        delays checked."""
        for name in ("action_delay_steps", "observation_delay_steps"):
            provided("check_delay")(getattr(self, name), name)
        rnd = provided("parse_randomization")(self.vehicle_randomization)
        wind = provided("parse_wind")(self.wind)
        noise = provided("parse_sensor_noise")(self.sensor_noise)
        if wind is not None and not any(c > 0 for c in self.vehicle.drag_coefficients_n_s_m):
            raise ConfigError("wind acts through the body drag, and vehicle.drag_coefficients_n_s_m is "
                              "(0, 0, 0): give the vehicle its drag (configs/realism.yaml has an example)")
        push = self.push_force_n
        fl, fh = np.array(self.thrust_min_n, dtype=float), np.array(self.thrust_max_n, dtype=float)
        authority = min(-fl[0], fh[0], -fl[1], fh[1])  # the weaker horizontal direction
        if not (is_real(push) and math.isfinite(push) and 0 <= push <= authority):
            raise ConfigError(f"push_force_n must be a number in [0, {authority:g}] N (the horizontal "
                              f"thrust authority), got {push!r}")
        if rnd is not None:
            self._check_randomized_vehicles(rnd)
        return rnd, wind, noise

    def _check_randomized_vehicles(self, rnd: Any) -> None:
        """The extreme vehicles of ``vehicle_randomization`` against the vehicle's checks: the
        weight under the thrust box, the thrust box within the rotors, the inner loop stable."""
        for end in (1, 2):  # every factor at its low end, then at its high end
            changes = rnd.at(self.vehicle, [r[end] for r in rnd.ranges])
            v = dataclasses.replace(self.vehicle, **changes)
            weight = v.mass_kg * v.gravity_m_s2
            if self.thrust_max_n[2] <= weight or self.thrust_min_n[2] >= weight:
                raise ConfigError(f"vehicle_randomization {dict(self.vehicle_randomization)} draws a "
                                  f"{v.mass_kg:.3g} kg vehicle that cannot hover in the thrust box "
                                  f"(weight {weight:.3g} N, thrust_n z in [{self.thrust_min_n[2]}, "
                                  f"{self.thrust_max_n[2]}])")
            if max(abs(x) for x in (*self.thrust_min_n, *self.thrust_max_n)) > v.rotor_thrust_limit_n():
                raise ConfigError(f"vehicle_randomization {dict(self.vehicle_randomization)} draws rotors "
                                  f"that cannot give the thrust box ({v.rotor_thrust_limit_n():.3g} N)")
            if not v.attitude_kd_1_s > v.motor_time_constant_s * v.attitude_kp_1_s2:
                raise ConfigError(f"vehicle_randomization {dict(self.vehicle_randomization)} draws a motor "
                                  f"time constant of {v.motor_time_constant_s:.3g} s, outside the inner "
                                  "loop's stable range (Kd > tau Kp)")

    @property
    def realism(self) -> tuple:
        """(Randomization | None, Wind | None, SensorNoise | None) of ``wpmpc_gym.realism``."""
        try:
            return self.__dict__["_realism"]
        except KeyError:  # a config built without validation
            return self._parse_realism()

    def _parse_obstacles(self) -> tuple:
        """The obstacles of ``obstacle`` or ``obstacles``, parsed, checked against the limits."""
        parse = provided("parse_obstacle")
        if self.obstacles is None:
            one = parse(self.obstacle)
            shapes: tuple = () if one is None else (one,)
        else:
            if self.obstacle is not None:
                raise ConfigError("give obstacle (one) or obstacles (a list), not both: obstacle="
                                  f"{self.obstacle!r}, obstacles={self.obstacles!r} (EnvConfig's obstacle "
                                  "defaults to the paper's cube: pass obstacle=None with obstacles; "
                                  "env_config, gym.make and reset options clear it themselves)")
            if isinstance(self.obstacles, (str, bytes, Mapping)) or not hasattr(self.obstacles, "__len__"):
                raise ConfigError(f"obstacles must be a list of obstacles, got {self.obstacles!r}")
            parsed = []
            for k, spec in enumerate(self.obstacles):
                if spec is None:
                    raise ConfigError(f"obstacles[{k}] is null: drop it from the list")
                try:
                    parsed.append(parse(spec))
                except ConfigError as exc:
                    raise ConfigError(f"obstacles[{k}]: {exc}") from None
            shapes = tuple(parsed)
        for name in ("max_obstacles", "observed_obstacles"):
            v = getattr(self, name)
            if not _is_int(v) or v < 1:
                raise ConfigError(f"{name} must be an int >= 1, got {v!r}")
        if self.max_obstacles > MAX_OBSTACLES:
            raise ConfigError(f"max_obstacles must be <= {MAX_OBSTACLES}, got {self.max_obstacles}")
        # observed_obstacles may exceed max_obstacles: the slots past the mission's obstacles stay
        # empty, as on a course with fewer obstacles than slots (a policy trained on courses flies
        # one-obstacle missions with the slots it was trained with)
        if self.course_difficulty is not None:
            tiers = provided("course_tiers")
            check_choice(self.course_difficulty, "course_difficulty (difficulty)", tuple(tiers))
            most = tiers[self.course_difficulty][0][1]
            if self.max_obstacles < most:
                raise ConfigError(f"a {self.course_difficulty} course holds up to {most} obstacles: "
                                  f"max_obstacles={self.max_obstacles} is too few")
            if self.random_mission:
                raise ConfigError("course_difficulty draws a course at every reset: it excludes "
                                  "random_mission")
        if len(shapes) > self.max_obstacles:
            raise ConfigError(f"the mission has {len(shapes)} obstacles, more than max_obstacles="
                              f"{self.max_obstacles} (raise it at construction)")
        return shapes

    def _check_flags_and_choices(self) -> None:
        """Positive quantities, flags, the observation layout, dtype and the mission options."""
        if self.hold_time_s is not None and (not is_real(self.hold_time_s) or not self.hold_time_s > 0
                                             or not math.isfinite(self.hold_time_s)):
            raise ConfigError(f"hold_time_s must be a finite number > 0 or null, got {self.hold_time_s!r}")
        _positive(self, "reference_speed_m_s", "detection_radius_m", "physics_rate_hz",
                  "control_period_s", "time_limit_s", "hold_radius_m")
        for flag in ("terminate_on_collision", "normalize_actions", "random_mission",
                     "append_paper_observation"):
            check_bool(getattr(self, flag), flag)
        check_choice(self.observation, "observation", tuple(LAYOUT_VERSIONS))
        if self.append_paper_observation and self.observation == "paper":
            raise ConfigError("append_paper_observation appends the paper observation to the rl "
                              "layout; with observation='paper' the observation already is it")
        _check_mission_options(self.mission_options)
        check_choice(self.dtype, "dtype", ("float32", "float64"))

    def _check_rates_and_limits(self) -> None:
        """Rates, the control period, the plausible speed and time limits, the start noise."""
        noise = self.initial_position_noise_m
        if not is_real(noise) or noise < 0 or not math.isfinite(noise):
            raise ConfigError(f"initial_position_noise_m must be finite and >= 0, "
                              f"got {self.initial_position_noise_m!r}")
        ratio = self.control_period_s * self.physics_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(
                f"control_period_s={self.control_period_s} is not a whole number of physics steps "
                f"at physics_rate_hz={self.physics_rate_hz} (ratio {ratio})")
        if self.reference_speed_m_s < self.MIN_REFERENCE_SPEED_M_S:
            raise ConfigError(f"reference_speed_m_s={self.reference_speed_m_s} m/s is below the "
                              f"plausible {self.MIN_REFERENCE_SPEED_M_S} m/s (the reward's potential, "
                              "the route in control steps at v_ref, would overflow)")
        if self.reference_speed_m_s > self.MAX_REFERENCE_SPEED_M_S:
            raise ConfigError(f"reference_speed_m_s={self.reference_speed_m_s} m/s is beyond the "
                              f"plausible {self.MAX_REFERENCE_SPEED_M_S} m/s (the reference would "
                              "jump more than 5 m per control step)")
        if self.time_limit_s > self.MAX_TIME_LIMIT_S:
            raise ConfigError(f"time_limit_s={self.time_limit_s} s is beyond the plausible "
                              f"{self.MAX_TIME_LIMIT_S:.0f} s (one day of flight)")
        if self.time_limit_s < self.control_period_s:
            raise ConfigError(f"time_limit_s={self.time_limit_s} is shorter than one control "
                              f"period (control_period_s={self.control_period_s})")
        if not _is_int(self.max_obstacle_faces) or self.max_obstacle_faces < 4:
            raise ConfigError(f"max_obstacle_faces must be an int >= 4, got {self.max_obstacle_faces!r}")

    def _check_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """The position and thrust boxes and the disturbance against them; returns the position box."""
        noise = self.initial_position_noise_m
        lo = _vector(self.position_min_m, "position_min_m", 3)
        hi = _vector(self.position_max_m, "position_max_m", 3)
        if np.any(lo >= hi):
            raise ConfigError(f"position_min_m {list(lo)} must be < position_max_m {list(hi)}")
        fl = _vector(self.thrust_min_n, "thrust_min_n", 3)
        fh = _vector(self.thrust_max_n, "thrust_max_n", 3)
        if np.any(fl >= fh):
            raise ConfigError(f"thrust_min_n {list(fl)} must be < thrust_max_n {list(fh)}")
        if fl[2] <= 0:
            raise ConfigError(f"thrust_min_n[2] must be > 0 (rotors keep spinning, no flips), got {fl[2]}")
        weight = self.vehicle.mass_kg * self.vehicle.gravity_m_s2
        if fh[2] <= weight:
            raise ConfigError(f"thrust_max_n[2]={fh[2]} N cannot hold the vehicle's weight "
                              f"m g = {weight:.3g} N: it must be larger")
        hover = np.array([0.0, 0.0, weight])
        if np.any(fl >= hover):
            raise ConfigError(f"thrust_min_n {fl.tolist()} must lie below the hover thrust "
                              f"{hover.round(4).tolist()} N on every axis (the vehicle must be "
                              "able to hover, descend and move both ways)")
        rotors = self.vehicle.rotor_thrust_limit_n()
        if np.any(np.abs(np.r_[fl, fh]) > rotors):
            raise ConfigError(f"the thrust box [{fl.tolist()}, {fh.tolist()}] N asks for more than "
                              f"the four rotors give at max_rotor_speed_rpm ({rotors:.1f} N)")
        fd = _vector(self.disturbance_force_n, "disturbance_force_n", 3)
        # The disturbance must leave the vehicle able to hover: |f_d| at most the thrust box's
        # authority per axis (horizontal: max |f|, vertical: the margin above the weight).
        authority = np.array([max(-fl[0], fh[0]), max(-fl[1], fh[1]), fh[2] - weight])
        if np.any(np.abs(fd) > authority):
            raise ConfigError(f"disturbance_force_n {fd.tolist()} N exceeds the thrust authority "
                              f"{authority.round(3).tolist()} N per axis (the vehicle could not "
                              "hold position against it)")
        half_span = 0.5 * (hi - lo)
        if np.any(noise > half_span):
            raise ConfigError(f"initial_position_noise_m={noise} m exceeds half the position "
                              f"box ({half_span.min():.3g} m): starts would leave the box")
        return lo, hi

    def _check_waypoints(self, lo: np.ndarray, hi: np.ndarray) -> None:
        """Waypoints: numbers, shape, count, inside the position box (with the start noise)."""
        noise = self.initial_position_noise_m
        _no_strings(self.waypoints_m, "waypoints_m")
        try:
            w = np.asarray(self.waypoints_m, dtype=float) if len(self.waypoints_m) else np.zeros((0, 3))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"waypoints_m must be a list of [x, y, z] numbers, got "
                              f"{self.waypoints_m!r}") from exc
        if w.ndim != 2 or w.shape[0] == 0 or w.shape[1] != 3:
            raise ConfigError(f"waypoints_m must be a non-empty list of [x, y, z], got shape {w.shape}")
        if w.shape[0] > MAX_WAYPOINTS:
            raise ConfigError(f"waypoints_m has {w.shape[0]} waypoints, more than the "
                              f"{MAX_WAYPOINTS} the simulation holds")
        if not np.all(np.isfinite(w)):
            raise ConfigError(f"waypoints_m holds a non-finite number: {w.tolist()}")
        if not self.random_mission and (np.any(w[0] - noise < lo) or np.any(w[0] + noise > hi)):
            raise ConfigError(f"initial_position_noise_m={noise} m can start the vehicle outside "
                              f"the position box from w(1) = {w[0].tolist()}")
        for j, p in enumerate(w):
            if np.any(p < lo) or np.any(p > hi):
                raise ConfigError(f"waypoint {j} {p.tolist()} lies outside the position box "
                                  f"[{lo.tolist()}, {hi.tolist()}]")
        # the hold at w(q): the ball of hold_radius_m around it (what "held" means) inside the box,
        # so that settling there never leaves it (a w(q) on a face left the box within 50 steps)
        face = float(np.min(np.r_[w[-1] - lo, hi - w[-1]]))
        if face < self.hold_radius_m:
            raise ConfigError(f"the last waypoint {w[-1].tolist()} is {face:.3g} m from a face of the "
                              f"position box [{lo.tolist()}, {hi.tolist()}]: the hold there needs "
                              f"hold_radius_m={self.hold_radius_m} m of room (move it inward, or "
                              "widen the box)")

    def _check_inner_loop(self) -> None:
        """The attitude loop's gains inside its stable range. Per axis, the PD law through the
        motor lag tau is tau s^3 + s^2 + Kd s + Kp (linearized); Routh-Hurwitz: stable iff
        Kd > tau Kp. Digital at the physics step dt: the rate term needs Kd dt < 2."""
        v = self.vehicle
        tau, kp, kd = v.motor_time_constant_s, v.attitude_kp_1_s2, v.attitude_kd_1_s
        if not kd > tau * kp:
            raise ConfigError(f"vehicle.attitude_kp_1_s2={kp} and attitude_kd_1_s={kd} are outside the "
                              f"inner loop's stable range: with motor_time_constant_s={tau} the loop "
                              f"needs Kd > tau Kp = {tau * kp:.4g} (Routh-Hurwitz of tau s^3 + s^2 + Kd s + Kp)")
        dt = 1.0 / self.physics_rate_hz
        if not kd * dt < 2.0:
            raise ConfigError(f"vehicle.attitude_kd_1_s={kd} is outside the inner loop's stable range at "
                              f"physics_rate_hz={self.physics_rate_hz}: the digital rate loop needs "
                              f"Kd dt < 2 (Kd < {2.0 / dt:.4g})")

    @property
    def obstacle_shapes(self) -> tuple:
        """The parsed obstacles (``wpmpc_gym.obstacle.Polytope`` of any kind), () for none."""
        try:
            return self.__dict__["_obstacle_shapes"]
        except KeyError:  # a config built without validation
            return self._parse_obstacles()

    @property
    def obstacle_shape(self) -> Any:
        """The first parsed obstacle, or None (the one of ``obstacle``)."""
        shapes = self.obstacle_shapes
        return shapes[0] if shapes else None

    def replace(self, **changes: Any) -> EnvConfig:
        """A copy with ``changes`` applied (aliases and nested dicts accepted), validated. Setting
        ``obstacle`` clears ``obstacles`` and the reverse (both in one change: refused)."""
        changes = _canonical(changes)
        return from_dict({**_one_obstacle_form(_as_dict(self), changes), **changes})


# ----------------------------------------------------------------------------- helpers


def is_real(v: Any) -> bool:
    """A real number: Python or numpy int/float, not bool, complex or a string."""
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _is_int(v: Any) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_))


def check_bool(v: Any, name: str) -> None:
    """A flag takes a bool (or numpy bool) only: a string such as "no" would read as True."""
    if not isinstance(v, (bool, np.bool_)):
        raise ConfigError(f"{name} must be true or false (a bool), got {v!r}")


def check_choice(v: Any, name: str, choices: tuple[str, ...]) -> None:
    if not isinstance(v, str) or v not in choices:
        raise ConfigError(f"{name} must be one of {list(choices)}, got {v!r}")


#: sample_mission's keyword arguments: range pairs, probabilities and positive scales.
_MISSION_RANGES = ("n_waypoints", "leg_length_m", "speed_m_s")
_MISSION_PROBABILITIES = ("p_obstacle", "p_disturbance", "corner_fraction", "p_paper_like")
_MISSION_SCALES = ("max_disturbance_n", "leg_offset_m")
_MISSION_NAMES = ("obstacle_kind",)


@functools.lru_cache(maxsize=1)
def mission_option_keys() -> tuple[str, ...]:
    """The keys of ``mission_options``: the keyword arguments of ``mission.sample_mission`` (one
    source; each is checked by its class above, and a test keeps the classes complete)."""
    import inspect

    return tuple(p.name for p in inspect.signature(provided("sample_mission")).parameters.values()
                 if p.kind is inspect.Parameter.KEYWORD_ONLY)


def _check_mission_options(opts: Any) -> None:
    if not isinstance(opts, Mapping):
        raise ConfigError(f"mission_options must be a mapping, got {opts!r}")
    known = mission_option_keys()
    for k, v in opts.items():
        if k not in known:
            raise ConfigError(f"unknown mission_options key {k!r}; known: {sorted(known)}")
        if k in _MISSION_RANGES:
            ok = (isinstance(v, (list, tuple)) and len(v) == 2 and all(is_real(x) for x in v)
                  and 0 < v[0] <= v[1] and (k != "n_waypoints" or all(_is_int(x) for x in v)))
            if not ok or (k == "n_waypoints" and v[0] < 2):
                raise ConfigError(f"mission_options.{k} must be a range [lo, hi] with 0 < lo <= hi"
                                  f"{' (ints >= 2)' if k == 'n_waypoints' else ''}, got {v!r}")
        elif k in _MISSION_PROBABILITIES:
            if not is_real(v) or not 0 <= v <= 1:
                raise ConfigError(f"mission_options.{k} must be a probability in [0, 1], got {v!r}")
        elif k in _MISSION_SCALES:
            if not is_real(v) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"mission_options.{k} must be a finite number > 0, got {v!r}")
        elif k == "obstacle_kind":
            if not callable(getattr(provided("obstacle_kind")(v), "sample", None)):
                raise ConfigError(f"mission_options.obstacle_kind {v!r} has no sample(rng, centre_m, "
                                  "half_m): the generator cannot draw it")
        else:
            raise ConfigError(f"mission_options.{k}: no check is defined for it (a new keyword of "
                              "sample_mission needs its class in config.py)")
    if opts.get("n_waypoints", (2, 5))[1] > MAX_WAYPOINTS:
        raise ConfigError(f"mission_options.n_waypoints exceeds {MAX_WAYPOINTS}")


def _no_strings(value: Any, name: str) -> None:
    """Numbers given as strings ("1.5") would be cast silently by numpy: refuse them."""
    if isinstance(value, (str, bytes)):
        raise ConfigError(f"{name} must hold numbers, got the string {value!r}")
    if isinstance(value, (list, tuple)):
        for v in value:
            _no_strings(v, name)
    elif isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"{name} must hold numbers, got the bool {value!r}")


def _positive(obj: Any, *names: str) -> None:
    prefix = "vehicle." if isinstance(obj, VehicleConfig) else ""
    for n in names:
        v = getattr(obj, n)
        if not is_real(v) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"{prefix}{n} must be a finite number > 0, got {v!r}")


def _vector(value: Any, name: str, n: int) -> np.ndarray:
    _no_strings(value, name)
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be {n} numbers, got {value!r}") from exc
    if a.shape != (n,):
        raise ConfigError(f"{name} must be {n} numbers, got {value!r}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} holds a non-finite number: {a.tolist()}")
    return a


def canonical_fields(d: Mapping[str, Any]) -> dict:
    """``d`` with every alias (``waypoints``, ``reference_speed``, ...) replaced by its field name."""
    return _canonical(d)


def _canonical(d: Mapping[str, Any]) -> dict:
    out = {}
    for k, v in d.items():
        key = ALIASES.get(k, k)
        if key in out:
            raise ConfigError(f"{k!r} given twice (as {key!r} and its alias)")
        out[key] = v
    return out


def _as_dict(cfg: Any) -> dict:
    return {f.name: getattr(cfg, f.name) for f in fields(cfg)}


def _one_obstacle_form(base: dict, changes: Mapping[str, Any]) -> dict:
    """``base`` with the obstacle form ``changes`` does not set cleared: a later layer's
    ``obstacle`` replaces an earlier ``obstacles`` and the reverse; both in ``changes`` (not
    None) are refused by the config's check."""
    out = dict(base)
    if changes.get("obstacles") is not None and "obstacle" not in changes:
        out["obstacle"] = None
    if "obstacle" in changes and "obstacles" not in changes:
        out["obstacles"] = None
    return out


def build_section(cls: type, d: Mapping[str, Any], section: str) -> Any:
    """``cls(**d)`` for a config dataclass, refusing keys it does not have (ConfigError naming
    the section); YAML lists become tuples (hashable, immutable), except the obstacle's."""
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ConfigError(f"unknown key(s) {unknown} in section {section!r}; known: {sorted(names)}")
    kwargs = {}
    for f in fields(cls):
        if f.name not in d:
            continue
        v = d[f.name]
        if isinstance(v, np.ndarray):
            v = v.tolist()
        if isinstance(v, list) and f.name != "obstacle":
            v = tuple(tuple(x) if isinstance(x, (list, np.ndarray)) else x for x in v)
        kwargs[f.name] = v
    return cls(**kwargs)


def from_dict(d: Mapping[str, Any]) -> EnvConfig:
    """Build and validate an :class:`EnvConfig` from flat env keys plus ``vehicle``/``reward`` dicts."""
    d = _canonical(d)
    veh = d.get("vehicle", {})
    rew = d.get("reward", {})
    for name, sect, cls in (("vehicle", veh, VehicleConfig), ("reward", rew, RewardConfig)):
        if not isinstance(sect, (Mapping, cls)):
            hint = (" (there are no named vehicle presets: give the fields, or a config file such "
                    "as configs/paper.yaml or configs/fast_inner_loop.yaml)") if name == "vehicle" else ""
            raise ConfigError(f"{name} must be a mapping of {cls.__name__} fields "
                              f"{sorted(f.name for f in fields(cls))}, got {sect!r}{hint}")
    if not isinstance(veh, VehicleConfig):
        veh = build_section(VehicleConfig, {**_as_dict(VehicleConfig()), **dict(veh)}, "vehicle")
    if not isinstance(rew, RewardConfig):
        rew = build_section(RewardConfig, {**_as_dict(RewardConfig()), **dict(rew)}, "reward")
    cfg = build_section(EnvConfig, {**d, "vehicle": veh, "reward": rew}, "env")
    cfg.validate()
    return cfg


def load_yaml(path: str | Path) -> dict:
    """Read a config file and check its sections; returns the raw section dicts.

    The project's YAML rules apply (``wpmpc_gym.files``: duplicate keys refused, YAML 1.2
    numbers such as 1e-4)."""
    if not isinstance(path, (str, Path)):
        raise ConfigError(f"config must be a path to a YAML file (str or Path) or None, got "
                          f"{type(path).__name__}: {path!r}")
    from .files import shipped

    path = shipped(path)  # a path, or a shipped config by name ("paper")
    data = load_mapping_file(path, "config file", " such as configs/paper.yaml")
    unknown = sorted(set(data) - set(KNOWN_SECTIONS))
    if unknown:
        raise ConfigError(f"config file {str(path)!r}: unknown section(s) {unknown}; "
                          f"known: {list(KNOWN_SECTIONS)}")
    for k, v in data.items():
        if not isinstance(v, dict):
            raise ConfigError(f"config file {str(path)!r}: section {k!r} must be a mapping")
    return data


def load_mapping_file(path: Path, what: str, example: str = "") -> dict:
    """The YAML mapping of the file at ``path`` (an empty file: {}), under the project's YAML
    rules (``wpmpc_gym.files``); ConfigError names ``what`` it is ("scenario file", ...) and
    the file: a folder, a missing file, a format error, or a document that is no mapping."""
    from .files import FileFormatError, load_yaml_file

    if path.is_dir():
        raise ConfigError(f"{what} {str(path)!r} is a folder; give a YAML file{example or ' in it'}")
    if not path.is_file():
        raise ConfigError(f"{what} {str(path)!r} does not exist")
    try:
        data = load_yaml_file(path) or {}
    except FileFormatError as exc:
        raise ConfigError(f"{what} {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{what} {str(path)!r} must hold a mapping")
    return data


def env_config(path: str | Path | None = None, **overrides: Any) -> EnvConfig:
    """The env config: paper defaults, then the file's sections, then ``overrides``, validated."""
    base: dict = {}
    if path is not None:
        data = load_yaml(path)
        base.update(_canonical(data.get("env", {})))
        base["vehicle"] = data.get("vehicle", {})
        base["reward"] = data.get("reward", {})
    ov = _canonical(overrides)
    for sect in ("vehicle", "reward"):
        if sect in ov and isinstance(ov[sect], Mapping):
            ov[sect] = {**base.get(sect, {}), **ov[sect]}
    if base.get("obstacles") is not None and "obstacle" not in base:
        base["obstacle"] = None  # the file's list replaces the default obstacle
    return from_dict({**_one_obstacle_form(base, ov), **ov})
