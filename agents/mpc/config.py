"""MPCConfig: the MPC's parameters (Table 1 and the predictive mode's), validated on load."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wpmpc_gym.config import ConfigError, build_section, check_bool, check_choice, is_real, load_yaml

from ..qp import validate_settings

FACE_RULES = ("max_margin", "nearest")
#: Longest horizon accepted: 200 steps (20 s at T = 0.1 s) make a 600 x 600 QP per vehicle.
MAX_HORIZON = 200
#: Terminal rows: the highest terminal approach speed they cover, above max(speed, v_ref) (m/s).
TERMINAL_SPEED_HEADROOM_M_S = 1.0
NO_FACE_RULES = ("vehicle_face", "ignore")
AVOIDANCE_MODES = ("paper", "predictive")


@dataclass(frozen=True)
class MPCConfig:
    """The controller's parameters (Table 1 and Section 3), the ``mpc`` section of a config."""

    horizon: int = 20  # N
    control_weight: float = 20.0  # rho of eq. (36)
    perception_radius_m: float = 1.0  # beta of eq. (16)
    obstacle_avoidance: bool = True  # False: the paper's "without deviation" column
    avoidance: str = "paper"  # "paper" (Section 3.3) or "predictive" (agents.avoidance)
    # how many of the observed obstacles (the paper observation's slots, nearest first) the QP
    # avoids, one row block each; None: every slot (1: the nearest only, the ablation)
    obstacles_used: int | None = None
    face_rule: str = "max_margin"  # paper mode: which qualifying face (select_face)
    no_face_rule: str = "vehicle_face"  # paper mode: when no face qualifies (select_face)
    # predictive mode (agents.avoidance); each component can be switched off for ablations
    per_step_planes: bool = True  # one plane per predicted step from the previous plan
    speed_activation: bool = True  # beta(v) = beta_0 + v^2/(2a) + v t_r instead of beta
    activation_base_m: float = 1.0  # beta_0
    reaction_time_s: float = 0.5  # t_r
    safety_margin_m: float = 0.2  # d_safe: planes pushed out by it (0: off)
    detour: bool = True  # reference around the obstacle when the leg to w(j) crosses it
    detour_margin_m: float = 0.5  # inflation of the obstacle for the detour test and points
    face_alternatives: bool = True  # planned rows infeasible: try each exterior face first
    # an obstacle is also active when the plan (or, before one, the reference) comes within
    # activation_base_m of it, and a plan point inside an obstacle takes the vehicle's own
    # separating plane instead of the face nearest to that point (MPCAgent._predictive);
    # None = on when the observation holds several obstacles (observed_obstacles > 1)
    plan_activation: bool | None = None
    # with plan activation, the plan points that take the vehicle's own plane: "inside" (those
    # inside an obstacle) or "beyond" (from the first inside one on: past the obstacle too)
    plan_through: str = "inside"
    # the per-step planes of the predictive mode pushed out by half the length of the predicted
    # steps next to each point (those of the previous plan, shifted): a convex obstacle's distance
    # along a step's chord can dip below both ends' by half its length, so at speed the points
    # keep the margin while the path between them cuts a corner (0.7 m per step at 7 m/s)
    intersample_margin: bool = False
    # predictive mode, braking awareness (MPCAgent._predictive, agents.avoidance.polyline_reference)
    terminal_braking: bool = True  # the plan must end where it can still stop short of its plane
    terminal_segments: int = 8  # K: chords of the stopping-distance parabola (K + 1 rows)
    braking_fraction: float = 0.8  # share of the thrust box's braking the terminal condition uses
    speed_governor: bool = True  # slow into waypoints whose overshoot ray meets the obstacle
    governor_braking_fraction: float = 0.5  # share of the weakest braking the governor's profile uses
    governor_margin_m: float = 0.5  # inflation of the obstacle for the governor's overshoot ray
    # the inner loop's lag in the design model: None = on in the predictive mode, off in the paper's
    lag_model: bool | None = None
    lag_time_constant_s: float | None = None  # horizontal thrust lag; None: K_d / K_p of the vehicle
    # the real world (wpmpc_gym.realism): None = off in the paper's mode, on in the predictive one
    # predict over the env's action + observation delay with the inputs already sent
    delay_compensation: bool | None = None
    # a lumped disturbance (m/s^2) estimated from the velocity residual: the braking the terminal
    # rows and the governor count on is the thrust box's plus the estimate's along the direction;
    # None = off (results/robustness: no gain under a push)
    disturbance_estimate: bool | None = None
    disturbance_gain: float = 0.1  # the estimate's filter gain per control step (0, 1]
    # a steady-state Kalman filter on position and velocity (per axis, the double integrator
    # driven by the realized acceleration) before the velocity-form state; None = on in the
    # predictive mode when the env declares sensor noise (then with its declared stds)
    measurement_filter: bool | None = None
    # the filter's noise model when set by hand: measurement std of position (m) and velocity
    # (m/s), and the acceleration it does not model (m/s^2, white)
    filter_position_std_m: float = 0.02
    filter_velocity_std_m_s: float = 0.05
    filter_acceleration_std_m_s2: float = 0.5
    solver: str = "osqp"  # "osqp" or "daqp"
    osqp: dict = field(default_factory=lambda: {
        "eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 20000, "polishing": False,
        "adaptive_rho": True, "verbose": False, "warm_starting": True})
    daqp: dict = field(default_factory=lambda: {"primal_tol": 1e-9})
    soft_weight_linear: float = 1e3  # slack penalty (per m) of the softened fallback QP
    soft_weight_quadratic: float = 1e3  # slack penalty (per m^2) of the softened fallback QP

    def validate(self) -> None:
        h = self.horizon
        if isinstance(h, (bool, np.bool_)) or not isinstance(h, (int, np.integer)) or not 1 <= h <= MAX_HORIZON:
            raise ConfigError(f"mpc.horizon must be an int in [1, {MAX_HORIZON}], got {h!r} (the "
                              "condensed QP holds (3N)^2 numbers per vehicle)")
        u = self.obstacles_used
        if u is not None and (isinstance(u, (bool, np.bool_)) or not isinstance(u, (int, np.integer))
                              or not 1 <= u <= 64):
            raise ConfigError(f"mpc.obstacles_used must be an int in [1, 64] or null, got {u!r}")
        K = self.terminal_segments
        if isinstance(K, (bool, np.bool_)) or not isinstance(K, (int, np.integer)) or not 1 <= K <= 64:
            raise ConfigError(f"mpc.terminal_segments must be an int in [1, 64], got {K!r}")
        for k in ("control_weight", "soft_weight_linear", "soft_weight_quadratic"):
            if not _finite(getattr(self, k)) or getattr(self, k) <= 0:
                raise ConfigError(f"mpc.{k} must be a finite number > 0, got {getattr(self, k)!r}")
        for k in ("perception_radius_m", "activation_base_m", "reaction_time_s",
                  "safety_margin_m", "detour_margin_m", "governor_margin_m"):
            if not _finite(getattr(self, k)) or getattr(self, k) < 0:
                raise ConfigError(f"mpc.{k} must be a finite number >= 0, got {getattr(self, k)!r}")
        for k in ("obstacle_avoidance", "per_step_planes", "speed_activation", "detour",
                  "face_alternatives", "terminal_braking", "speed_governor"):
            check_bool(getattr(self, k), f"mpc.{k}")
        for k in ("braking_fraction", "governor_braking_fraction"):
            v = getattr(self, k)
            if not _finite(v) or not 0 < v <= 1:
                raise ConfigError(f"mpc.{k} must be a number in (0, 1], got {v!r}")
        if self.lag_model is not None:
            check_bool(self.lag_model, "mpc.lag_model")
        if self.plan_activation is not None:
            check_bool(self.plan_activation, "mpc.plan_activation")
        check_bool(self.intersample_margin, "mpc.intersample_margin")
        for k in ("filter_position_std_m", "filter_velocity_std_m_s", "filter_acceleration_std_m_s2"):
            if not _finite(getattr(self, k)) or getattr(self, k) <= 0:
                raise ConfigError(f"mpc.{k} must be a finite number > 0, got {getattr(self, k)!r}")
        for k in ("delay_compensation", "disturbance_estimate", "measurement_filter"):
            if getattr(self, k) is not None:
                check_bool(getattr(self, k), f"mpc.{k}")
        if not _finite(self.disturbance_gain) or not 0 < self.disturbance_gain <= 1:
            raise ConfigError(f"mpc.disturbance_gain must be a number in (0, 1], got {self.disturbance_gain!r}")
        tau = self.lag_time_constant_s
        if tau is not None and (not _finite(tau) or not 0 < tau <= 10):
            raise ConfigError(f"mpc.lag_time_constant_s must be a number in (0, 10] s or null, got {tau!r}")
        check_choice(self.avoidance, "mpc.avoidance", AVOIDANCE_MODES)
        check_choice(self.face_rule, "mpc.face_rule", FACE_RULES)
        check_choice(self.no_face_rule, "mpc.no_face_rule", NO_FACE_RULES)
        check_choice(self.solver, "mpc.solver", ("osqp", "daqp"))
        check_choice(self.plan_through, "mpc.plan_through", ("inside", "beyond"))
        for name in ("osqp", "daqp"):
            validate_settings(name, getattr(self, name))
        if self.detour and self.detour_margin_m <= 0 and self.avoidance == "predictive":
            raise ConfigError("mpc.detour_margin_m must be > 0 when mpc.detour is on")

    @classmethod
    def from_dict(cls, d: Any) -> MPCConfig:
        if not isinstance(d, dict):
            raise ConfigError(f"the mpc section must be a mapping, got {d!r}")
        base = cls()
        d = dict(d)
        for k in ("osqp", "daqp"):
            if k in d:
                if not isinstance(d[k], dict):
                    raise ConfigError(f"mpc.{k} must be a mapping of solver settings, got {d[k]!r}")
                d[k] = {**getattr(base, k), **d[k]}
        cfg = build_section(cls, d, "mpc")  # unknown keys refused as in every other section
        cfg.validate()
        return cfg


def _finite(v: Any) -> bool:
    return is_real(v) and math.isfinite(v)


#: The configs built in this process by ``layered_config``, by their inputs.
_LAYERED: dict[tuple, MPCConfig] = {}


def layered_config(path: str | None, overrides: dict | None = None) -> MPCConfig:
    """The MPC config of its layers, in order: the paper defaults, the ``mpc`` section of the
    YAML file at ``path`` (the env's file; None: none), then ``overrides`` (a scenario's ``mpc``
    items, the command line's ``--mpc`` and ``--solver``), validated. Built once per process for
    the same inputs: the file is read and the layers merged once, not once per agent built."""
    key = (path, repr(sorted((overrides or {}).items())))
    if key not in _LAYERED:
        section = load_yaml(path).get("mpc", {}) if path is not None else {}
        _LAYERED[key] = MPCConfig.from_dict({**section, **(overrides or {})})
    return _LAYERED[key]
