"""WaypointQuad-v0: waypoint guidance of a 6-DOF quadrotor around a polytopic obstacle.

The task of Bezerra, Santos and Prado, *Waypoint-Based Guidance for Multirotor Aerial Vehicles
Using a Model Predictive Controller*: fly through the waypoints w(1..q) at the reference speed
v_ref, hold at the last one, stay inside the position box, avoid the obstacle Theta r <= theta.
Frames: ground G (z up), body B. Units: SI.

## Action space
The guidance command of the paper: the thrust vector f_bar in frame G, newtons,
``Box(f_min, f_max, (3,), float64)`` with Table 1's f_min = (-1, -1, 2) N, f_max = (1, 1, 20) N.
With ``normalize_actions=True`` the action is ``a`` in ``Box(-1, 1, (3,))`` and
f_bar = f_min + (a + 1) / 2 (f_max - f_min) (see ``wpmpc_gym.actions``). A finite action outside the
box is clipped to it (``info["action_clipped"]``); a NaN or inf raises ``ValueError``.

## Observation space
``Box(-inf, inf, (29 + 4 F,), float64)``, F = ``max_obstacle_faces`` (8 by default: 61 entries):

| index | content |
|---|---|
| 0:3 | position r_G (m) |
| 3:6 | velocity v_G (m/s) |
| 6:10 | attitude quaternion [w, x, y, z], rotating B -> G |
| 10:13 | body rates w_B (rad/s) |
| 13:16 | current waypoint w(j) (m) |
| 16:19 | next waypoint w(j+1), or w(j) if it is the last (m) |
| 19 | 1 if w(j) is the last waypoint |
| 20 | 1 once the last waypoint has been reached (hold phase) |
| 21 | reference speed v_ref (m/s) |
| 22:25 | thrust command applied at the previous step, after clipping (N, G) |
| 25:28 | vector from r_G to the nearest point of the obstacle (m; 0 inside or without obstacle) |
| 28 | 1 if there is an obstacle |
| 29: | F rows [Theta_i, theta_i] of the obstacle with unit normals; padding rows [0, 0, 0, 1] |

The disturbance force is not observed (Assumption 1 of the paper).

## Inner loop and physics
One step is one control period T = 0.1 s: the command is held while the physics runs at
``physics_rate_hz`` (1 kHz): inner loop (thrust magnitude |f_bar|, attitude with yaw 0, saturated
PD law tau = J(-Kp sat(e) - Kd w)), mixer, first-order motor lag, RK4 rigid body. See
``dynamics.py`` and ``attitude.py``.

## Reward
Dense, per step, with weights ``reward.*`` of the config (defaults in brackets):
``+progress[1.0] * clip((d_{k} - d_{k+1}) / (v_ref T), -1.5, 1.5)`` en route (d: distance to the
waypoint current at step start), ``-speed[0.2] * |speed - v_ref| / v_ref`` en route,
``-hold[1.0] * d`` (m) once the last waypoint is reached, ``-cross_track[0.5] * e`` (m, distance to
the current leg), ``+waypoint_bonus[5] `` per waypoint reached, ``-collision[10] *`` (fraction of
physics steps inside the obstacle) ``- penetration[10] *`` max depth (m), ``-out_of_bounds[100]``
on leaving the box, ``-effort[0.05] * |Delta f_bar|^2`` (normalized to the box, [-1, 1] units).

## Starting state
At rest and level at w(1) (plus uniform noise of ``initial_position_noise_m``, 0 by default),
rotors at hover speed, previous thrust (0, 0, m g). Eq. (35) is applied at k = 0, so a start
inside the ball of w(1) makes w(2) current at once.

## Episode end
Terminated when the vehicle leaves the position box at any physics step, or, with
``terminate_on_collision=True``, on entering the obstacle (by default collisions are recorded and
flight goes on, as in the paper's figures). Truncated at ``time_limit_s`` (40 s: 400 steps).

## Mission and parameters
Defaults: the paper's trajectory 1, its cube (placement documented in configs/README.md),
v_ref = 3 m/s, lambda = 0.5 m, no disturbance. Every field of ``EnvConfig`` can be set by a config
file (``config="configs/..."``), by ``gym.make`` kwargs and by ``reset(options=...)`` (for that
episode only; keys that would change the spaces are refused at reset). ``random_mission=True``
draws a seeded mission per reset (``mission.sample_mission``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from .actions import action_to_thrust
from .config import ConfigError, EnvConfig, env_config, _canonical
from .core import QuadBatch, obs_dim
from .mission import Mission, sample_mission

#: Keys that change the spaces: allowed in gym.make, refused in reset(options=...).
SPACE_KEYS = ("normalize_actions", "max_obstacle_faces", "thrust_min_n", "thrust_max_n")
#: Keys that only change the mission (no need to rebuild the simulation core).
MISSION_KEYS = ("waypoints_m", "reference_speed_m_s", "detection_radius_m", "obstacle",
                "disturbance_force_n", "random_mission", "initial_position_noise_m")


def action_space(cfg: EnvConfig) -> gym.spaces.Box:
    if cfg.normalize_actions:
        return gym.spaces.Box(-1.0, 1.0, (3,), np.float64)
    return gym.spaces.Box(np.array(cfg.thrust_min_n), np.array(cfg.thrust_max_n), (3,), np.float64)


def observation_space(cfg: EnvConfig) -> gym.spaces.Box:
    return gym.spaces.Box(-np.inf, np.inf, (obs_dim(cfg.max_obstacle_faces),), np.float64)


def episode_config(cfg: EnvConfig, rng: np.random.Generator, options: dict | None) -> EnvConfig:
    """The config of one episode: ``cfg`` with reset options, then a random mission if asked."""
    if options:
        opts = _canonical(options)
        bad = sorted(set(opts) & set(SPACE_KEYS))
        if bad:
            raise ConfigError(f"reset(options=...) cannot change {bad}: they change the spaces; "
                              "pass them to gym.make")
        cfg = cfg.replace(**opts)
    if cfg.random_mission:
        cfg = cfg.replace(**sample_mission(rng, cfg))
    return cfg


def start_episode(core: QuadBatch, i: int, cfg: EnvConfig, rng: np.random.Generator) -> Mission:
    """Reset vehicle i of ``core`` to the episode of ``cfg`` (from :func:`episode_config`).

    Shared by the single and the batched envs, so that both draw from the generator in the same
    order (random mission first, then the start noise): the same seed gives the same episode.
    """
    mission = Mission.from_config(cfg)
    a = cfg.initial_position_noise_m
    noise = rng.uniform(-a, a, 3) if a > 0 else np.zeros(3)
    core.reset_vehicle(i, mission, noise)
    return mission


class WaypointQuadEnv(gym.Env):
    """The paper's guidance task as a Gymnasium env (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, config: str | None = None, **overrides: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.config_path = None if config is None else str(config)
        self.config: EnvConfig = env_config(config, **overrides)
        Mission.from_config(self.config)  # validate the mission at construction
        self.action_space = action_space(self.config)
        self.observation_space = observation_space(self.config)
        self._core = QuadBatch(self.config, 1)
        self.episode_config = self.config
        self.mission: Mission | None = None
        self._path: list[np.ndarray] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cfg = episode_config(self.config, self.np_random, options)
        if any(getattr(cfg, k) != getattr(self._core.cfg, k)
               for k in cfg.__dataclass_fields__ if k not in MISSION_KEYS):
            self._core = QuadBatch(cfg, 1)
        self.episode_config = cfg
        self.mission = start_episode(self._core, 0, cfg, self.np_random)
        obs = self._core.observations()[0]
        self._path = [obs[0:3].copy()]
        return obs, {"position": obs[0:3].copy(), "waypoint_index": int(self._core.wp_index[0])}

    def step(self, action):
        f = action_to_thrust(action, self.action_space, self.config.normalize_actions,
                             self._core.f_min, self._core.f_max)
        reward, terminated, truncated, info = self._core.step(f[None, :])
        obs = self._core.observations()[0]
        info = {k: v[0] for k, v in info.items()}
        q = self._core.n_waypoints[0]
        flags = np.arange(q) < self._core.wp_index[0]
        flags[q - 1] = bool(self._core.last_reached[0])
        info["reached_flags"] = flags
        if self.render_mode is not None:
            self._path.append(obs[0:3].copy())
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from .render import render_scene

        return render_scene(np.array(self._path), self.mission, self.episode_config)
