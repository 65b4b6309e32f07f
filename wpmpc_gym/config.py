"""Configuration: typed dataclasses with the paper's values as defaults, YAML loading, validation.

Every number has its SI unit in its name (``_m``, ``_m_s``, ``_n``, ``_s``, ``_hz``, ``_kg``...).
Frames: ground frame G (z up, gravity along -z_G) and body frame B (z_B along the rotor axes).

A config file is YAML with the sections ``vehicle``, ``env``, ``reward`` (read by the
environment) and ``mpc`` (read by the MPC agent, never by the environment). Unknown sections
or keys raise :class:`ConfigError` naming them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

import numpy as np

#: Sections a config file may hold. The env reads the first three; agents read ``mpc``.
KNOWN_SECTIONS = ("vehicle", "env", "reward", "mpc")

#: Short names accepted by ``gym.make``/``reset(options=...)`` for the mission fields.
ALIASES = {
    "waypoints": "waypoints_m",
    "reference_speed": "reference_speed_m_s",
    "disturbance_force": "disturbance_force_n",
    "detection_radius": "detection_radius_m",
}

#: The paper's trajectory 1 (Section 4.2), ground frame, metres.
TRAJECTORY_1_M = ((0.0, 0.0, 0.0), (8.0, 1.0, 5.0), (8.0, 5.0, 5.0), (25.0, 5.0, 5.0))
#: The paper's trajectory 2 (Section 4.2), ground frame, metres.
TRAJECTORY_2_M = ((9.0, 8.0, 16.0), (12.0, 11.0, 16.0), (12.0, 11.0, 10.5), (20.0, 11.0, 10.5))
#: Cube for trajectory 1 (the paper lost its numbers; placement rule in configs/README.md).
CUBE_1_M = {"box_min_m": [9.7, 1.8, 4.25], "box_max_m": [11.2, 3.3, 5.75]}
#: Cube for trajectory 2 (placement rule in configs/README.md).
CUBE_2_M = {"box_min_m": [11.2, 10.25, 8.8], "box_max_m": [12.7, 11.75, 10.3]}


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

    def validate(self) -> None:
        _positive(self, "mass_kg", "arm_length_m", "motor_time_constant_s", "max_rotor_speed_rpm",
                  "thrust_coefficient_n_s2", "torque_coefficient_n_m_s2", "attitude_kp_1_s2",
                  "attitude_kd_1_s", "attitude_error_limit_rad", "gravity_m_s2")
        j = _vector(self.inertia_kg_m2, "vehicle.inertia_kg_m2", 3)
        if np.any(j <= 0):
            raise ConfigError(f"vehicle.inertia_kg_m2 must be positive, got {list(j)}")


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the dense reward (documented in the env docstring and the README)."""

    progress: float = 1.0  # per step, progress towards the current waypoint / (v_ref T)
    cross_track: float = 0.5  # per metre of distance to the current leg
    speed: float = 0.2  # per unit of |speed - v_ref| / v_ref while en route
    waypoint_bonus: float = 5.0  # once per waypoint reached
    hold: float = 1.0  # per metre from the last waypoint once it is reached
    collision: float = 10.0  # per control step spent inside the obstacle (fraction of it)
    penetration: float = 10.0  # per metre of maximum penetration depth in the step
    out_of_bounds: float = 100.0  # once, when the vehicle leaves the position box
    effort: float = 0.05  # per squared change of the normalized thrust command

    def validate(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"reward.{f.name} must be a finite number >= 0, got {v!r}")


@dataclass(frozen=True)
class EnvConfig:
    """Everything the environment needs: mission, boxes, simulation rates, episode rules."""

    # Mission (Section 4.2, Table 1)
    waypoints_m: tuple = TRAJECTORY_1_M  # (q, 3) waypoint sequence w(1..q) in G
    reference_speed_m_s: float = 3.0  # v_ref
    detection_radius_m: float = 0.5  # lambda of eq. (35); the paper gives no value
    obstacle: Any = dataclasses.field(default_factory=lambda: dict(CUBE_1_M))  # box, polytope or None
    disturbance_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)  # f_d in G, constant
    position_min_m: tuple[float, float, float] = (-5.0, -5.0, -5.0)  # r_min, eq. (3)
    position_max_m: tuple[float, float, float] = (50.0, 50.0, 50.0)  # r_max, eq. (3)
    thrust_min_n: tuple[float, float, float] = (-1.0, -1.0, 2.0)  # f_min, eq. (5), in G
    thrust_max_n: tuple[float, float, float] = (1.0, 1.0, 20.0)  # f_max, eq. (5), in G
    # Simulation
    physics_rate_hz: float = 1000.0
    control_period_s: float = 0.1  # T: one env step
    time_limit_s: float = 40.0  # truncation
    terminate_on_collision: bool = False
    normalize_actions: bool = False  # action in [-1, 1]^3 mapped affinely onto the thrust box
    max_obstacle_faces: int = 8  # padding of the obstacle half-spaces in the observation
    # Starting state and random missions
    initial_position_noise_m: float = 0.0  # uniform +- noise on the start at w(1)
    random_mission: bool = False  # draw a new mission from the generator at every reset
    hold_radius_m: float = 1.0  # metric: "held the last waypoint" means staying inside it
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)

    @property
    def substeps(self) -> int:
        """Physics steps per control period (validated to be a whole number)."""
        return int(round(self.control_period_s * self.physics_rate_hz))

    def validate(self) -> None:
        self.vehicle.validate()
        self.reward.validate()
        _positive(self, "reference_speed_m_s", "detection_radius_m", "physics_rate_hz",
                  "control_period_s", "time_limit_s", "hold_radius_m")
        if self.initial_position_noise_m < 0 or not math.isfinite(self.initial_position_noise_m):
            raise ConfigError(f"initial_position_noise_m must be finite and >= 0, "
                              f"got {self.initial_position_noise_m!r}")
        ratio = self.control_period_s * self.physics_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ConfigError(
                f"control_period_s={self.control_period_s} is not a whole number of physics steps "
                f"at physics_rate_hz={self.physics_rate_hz} (ratio {ratio})")
        if not isinstance(self.max_obstacle_faces, int) or self.max_obstacle_faces < 4:
            raise ConfigError(f"max_obstacle_faces must be an int >= 4, got {self.max_obstacle_faces!r}")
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
        _vector(self.disturbance_force_n, "disturbance_force_n", 3)
        w = np.asarray(self.waypoints_m, dtype=float) if len(self.waypoints_m) else np.zeros((0, 3))
        if w.ndim != 2 or w.shape[0] == 0 or w.shape[1] != 3:
            raise ConfigError(f"waypoints_m must be a non-empty list of [x, y, z], got shape {w.shape}")
        if not np.all(np.isfinite(w)):
            raise ConfigError(f"waypoints_m holds a non-finite number: {w.tolist()}")
        for j, p in enumerate(w):
            if np.any(p < lo) or np.any(p > hi):
                raise ConfigError(f"waypoint {j} {p.tolist()} lies outside the position box "
                                  f"[{lo.tolist()}, {hi.tolist()}]")

    def replace(self, **changes: Any) -> "EnvConfig":
        """A copy with ``changes`` applied (aliases and nested dicts accepted), validated."""
        return from_dict({**_as_dict(self), **_canonical(changes)})


# ----------------------------------------------------------------------------- helpers


def _positive(obj: Any, *names: str) -> None:
    prefix = "vehicle." if isinstance(obj, VehicleConfig) else ""
    for n in names:
        v = getattr(obj, n)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ConfigError(f"{prefix}{n} must be a finite number > 0, got {v!r}")


def _vector(value: Any, name: str, n: int) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be {n} numbers, got {value!r}") from exc
    if a.shape != (n,):
        raise ConfigError(f"{name} must be {n} numbers, got {value!r}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} holds a non-finite number: {a.tolist()}")
    return a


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


def _build(cls: type, d: Mapping[str, Any], section: str) -> Any:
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
    if not isinstance(veh, VehicleConfig):
        veh = _build(VehicleConfig, {**_as_dict(VehicleConfig()), **dict(veh)}, "vehicle")
    if not isinstance(rew, RewardConfig):
        rew = _build(RewardConfig, {**_as_dict(RewardConfig()), **dict(rew)}, "reward")
    cfg = _build(EnvConfig, {**d, "vehicle": veh, "reward": rew}, "env")
    cfg.validate()
    return cfg


def load_yaml(path: str | Path) -> dict:
    """Read a config file and check its sections; returns the raw section dicts."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    with open(path) as fh:
        data = yaml.safe_load(fh) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"config file {str(path)!r} must hold a mapping of sections")
    unknown = sorted(set(data) - set(KNOWN_SECTIONS))
    if unknown:
        raise ConfigError(f"config file {str(path)!r}: unknown section(s) {unknown}; "
                          f"known: {list(KNOWN_SECTIONS)}")
    for k, v in data.items():
        if not isinstance(v, dict):
            raise ConfigError(f"config file {str(path)!r}: section {k!r} must be a mapping")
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
    return from_dict({**base, **ov})
