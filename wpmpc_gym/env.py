"""``WaypointQuad-v0``, the single env; its specification is the class docstring (``help(env.unwrapped)``)."""


from __future__ import annotations

import importlib.util
import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from .actions import action_to_thrust
from .config import ConfigError, EnvConfig, canonical_fields, env_config
from .core import QuadBatch
from .courses import sample_course
from .mission import Mission, sample_mission
from .observation import obs_dim, paper_bounds, rl_bounds

#: pygame importable (the `render` extra): the human render mode is offered
_HAS_PYGAME = importlib.util.find_spec("pygame") is not None

#: Keys that change the spaces (gym.make only; like every non-mission key, refused in reset options).
SPACE_KEYS = ("normalize_actions", "max_obstacle_faces", "thrust_min_n", "thrust_max_n",
              "observation", "dtype", "max_obstacles", "observed_obstacles",
              "append_paper_observation")
#: Keys that only change the mission: the only ones ``reset(options=...)`` takes, in the single
#: and the batched envs alike (the rest is the simulation, fixed at construction).
MISSION_KEYS = ("waypoints_m", "reference_speed_m_s", "detection_radius_m", "obstacle", "obstacles",
                "disturbance_force_n", "random_mission", "initial_position_noise_m",
                "mission_options", "course_difficulty", "vehicle_randomization", "wind",
                "push_force_n")


def action_space(cfg: EnvConfig) -> gym.spaces.Box:
    dtype = np.dtype(cfg.dtype)
    if cfg.normalize_actions:
        return gym.spaces.Box(-1.0, 1.0, (3,), dtype)
    return gym.spaces.Box(np.array(cfg.thrust_min_n, dtype), np.array(cfg.thrust_max_n, dtype),
                          (3,), dtype)


def observation_space(cfg: EnvConfig) -> gym.spaces.Box:
    lo, hi = paper_bounds(cfg) if cfg.observation == "paper" else rl_bounds(cfg)
    assert lo.shape == (obs_dim(cfg.max_obstacle_faces, cfg.observation, cfg.observed_obstacles),)
    if cfg.append_paper_observation:  # [rl entries; paper entries] (agents that read both)
        plo, phi = paper_bounds(cfg)
        lo, hi = np.concatenate([lo, plo]), np.concatenate([hi, phi])
    return gym.spaces.Box(lo.astype(cfg.dtype), hi.astype(cfg.dtype), dtype=np.dtype(cfg.dtype))


def episode_config(cfg: EnvConfig, rng: np.random.Generator, options: Any) -> EnvConfig:
    """The config of one episode: ``cfg`` with reset options, then a random mission if asked."""
    if options is not None and not isinstance(options, Mapping):
        raise ConfigError(f"reset(options=...) must be a mapping of config fields or None, "
                          f"got {type(options).__name__}: {options!r}")
    if options:
        opts = canonical_fields(options)
        bad = sorted(set(opts) & set(SPACE_KEYS))
        if bad:
            raise ConfigError(f"reset(options=...) cannot change {bad}: they change the spaces; "
                              "pass them to gym.make")
        bad = sorted(set(opts) - set(MISSION_KEYS))
        if bad:
            raise ConfigError(f"reset(options=...) can only change the mission {list(MISSION_KEYS)}; "
                              f"got {bad} (the simulation is fixed at construction: pass them to "
                              "gym.make)")
        cfg = cfg.replace(**opts)
    if cfg.random_mission:
        cfg = cfg.replace(**sample_mission(rng, cfg, **cfg.mission_options))
    elif cfg.course_difficulty is not None:
        cfg = cfg.replace(**sample_course(rng, cfg, cfg.course_difficulty))
    return cfg


def start_episode(core: QuadBatch, i: int, cfg: EnvConfig, rng: np.random.Generator) -> Mission:
    """Reset vehicle i of ``core`` to the episode of ``cfg`` (from :func:`episode_config`).

    Shared by the single and the batched envs, so that both draw from the generator in the same
    order (random mission first, then the start noise): the same seed gives the same episode.
    """
    mission = Mission.from_config(cfg)
    a = cfg.initial_position_noise_m
    noise = rng.uniform(-a, a, 3) if a > 0 else np.zeros(3)
    # the real world's draws after the mission's and the start noise's, only for the features
    # that are on: the defaults draw exactly what they always drew (wpmpc_gym.realism)
    randomization = cfg.realism[0]
    drawn: dict = {}
    if randomization is not None:
        changes = randomization.draw_values(rng, cfg.vehicle)
        drawn.update({f"vehicle_{k}": np.array(v) if isinstance(v, tuple) else v for k, v in changes.items()})
        core.reset_vehicle(i, mission, noise, params=randomization.param_row(core.default_params, changes),
                           hover_params=core.default_params)
    else:
        core.reset_vehicle(i, mission, noise)
    drawn.update(core.reset_realism(i, cfg, rng))
    core.episode_draws[i] = drawn
    return mission


class WaypointQuadEnv(gym.Env):
    """WaypointQuad-v0: waypoint guidance of a 6-DOF quadrotor around a polytopic obstacle.

    ## Description
    The task of Bezerra, Santos and Prado, *Waypoint-Based Guidance for Multirotor Aerial Vehicles
    Using a Model Predictive Controller*: fly through the waypoints w(1..q) at the reference speed
    v_ref, hold at the last one, stay inside the position box and out of the convex obstacle
    {r : Theta r <= theta}. The agent is the guidance law: every T = 0.1 s it commands the thrust
    vector f_bar in the ground frame; an inner saturated-PD attitude loop, the motors and the rigid
    body run at 1 kHz underneath (``dynamics.py``, ``attitude.py``). Frames: ground G (z up),
    body B. Units: SI.

    ## Action Space
    ``Box(thrust_min_n, thrust_max_n, (3,), dtype)``: f_bar in frame G, newtons (Table 1:
    (-1, -1, 2) to (1, 1, 20) N). With ``normalize_actions=True``: ``Box(-1, 1, (3,), dtype)``, mapped
    piecewise linearly with 0 at the hover thrust (0, 0, m g) (``wpmpc_gym.actions``). A finite action
    outside the box is clipped (``info["action_clipped"]``); NaN, inf, a complex, bool or string
    action, or a wrong shape raises ``ValueError``.

    ## Observation Space
    ``observation="paper"`` (default): the 29 + 4F quantities the paper's MPC reads, physical units,
    plus 4 + 4F per obstacle slot beyond the first (``observed_obstacles`` = M, nearest first);
    ``observation="rl"``: 46 + 5F features scaled to order one, derived from the same information
    (layout rl@3: with several obstacles, those of the nearest; with ``observed_obstacles`` M > 1,
    layout rl@4: rl@3's entries, a flag for any obstacle on the leg and 8 + 5F per further
    obstacle slot). ``append_paper_observation=True`` (rl only) appends the paper observation
    after the rl entries, for an agent that reads both (``agents.SafetyFilter``: its policy reads
    the rl part, its constraint set the paper part). Layouts with Min/Max per entry:
    ``wpmpc_gym.observation`` (F = ``max_obstacle_faces`` = 8).
    The disturbance force is never observed (Assumption 1 of the paper).

    ## Rewards
    Potential-based progress along the remaining route, a time cost until the route is done, bounded
    speed, cross-track and clearance terms, waypoint and success bonuses, a non-negative hold term,
    collision and box-exit penalties, and a termination charge that makes ending early never pay.
    The term table with weights and bounds: ``wpmpc_gym.reward``.

    ## Starting State
    At rest and level at w(1) plus uniform noise of +-``initial_position_noise_m`` per axis (0 by
    default), rotors at hover speed, previous thrust (0, 0, m g). Eq. (35) is applied at k = 0, so a
    start inside the ball of w(1) makes w(2) current at once. ``random_mission=True`` draws the
    mission from the episode's generator first (``mission.sample_mission``). ``reset(options=...)``
    takes the mission fields (``MISSION_KEYS``) for one episode; any other field is refused
    (ConfigError: pass it to ``gym.make``), as in the batched envs.

    ## Episode End
    1. Termination: the vehicle leaves the position box at any physics step (``out_of_bounds``).
    2. Termination: with ``terminate_on_collision=True``, the vehicle enters an obstacle (by default
       collisions are recorded, ``inside_obstacle``, and flight goes on, as in the paper's figures).
    3. Truncation: ``time_limit_s`` (40 s, 400 steps) is reached, or, with ``hold_time_s`` set
       (training), that long after the last waypoint was reached.

    ``env.spec.max_episode_steps`` is None on purpose: the env truncates itself at
    ``time_limit_s``, which a config or ``reset(options=...)`` may change; a ``TimeLimit`` wrapper
    with a fixed step count would end episodes at another length.

    After an episode ends, ``step`` raises ``gymnasium.error.ResetNeeded`` until ``reset`` is called
    (as before the first reset); the batched envs reset ended sub-envs themselves (autoreset).

    ## Arguments
    ``gym.make("WaypointQuad-v0", config=None, render_mode=None, **fields)``: every field of
    ``EnvConfig`` (``wpmpc_gym.config``), from a YAML file's ``env``/``vehicle``/``reward``
    sections, then keyword arguments, validated at construction (``ConfigError`` names the field):

    | field | default | unit | meaning |
    |---|---|---|---|
    | waypoints_m (alias waypoints) | the paper's trajectory 1 | m | (q, 3) waypoints, q <= 16 |
    | reference_speed_m_s (reference_speed) | 3.0 | m/s | v_ref of eq. (33) |
    | detection_radius_m (detection_radius) | 0.5 | m | lambda of eq. (35) |
    | obstacle | the trajectory-1 cube | m | ``{box_min_m, box_max_m}``, ``{normals, offsets}``, ``{kind: ..., ...}`` (``wpmpc_gym.obstacle``), a ``Polytope`` or None |
    | obstacles | None | m | several obstacles: a list of what ``obstacle`` takes (``obstacle`` is then None; giving both is refused, a later layer's form replaces the other's) |
    | disturbance_force_n (disturbance_force) | (0, 0, 0) | N | constant f_d in G, within the thrust authority |
    | position_min_m / position_max_m | (-5,)*3 / (50,)*3 | m | position box, eq. (3) |
    | thrust_min_n / thrust_max_n | (-1, -1, 2) / (1, 1, 20) | N | thrust box, eq. (5), must contain hover |
    | physics_rate_hz | 1000 | Hz | physics and inner-loop rate |
    | control_period_s | 0.1 | s | T, one env step |
    | time_limit_s | 40 | s | truncation |
    | hold_time_s | null | s | also truncate this long after the last waypoint is reached (training episodes); null: off |
    | terminate_on_collision | False | - | end the episode on entering the obstacle |
    | normalize_actions | False | - | [-1, 1]^3 actions, 0 = hover |
    | max_obstacle_faces | 8 | - | F, padding of the face rows |
    | max_obstacles | 1 | - | K, the most obstacles a mission may hold (sizes the arrays; construction only) |
    | course_difficulty (difficulty) | None | - | draw a certified course of this tier ("easy", "medium", "hard") at every reset (``wpmpc_gym.courses``; ``WaypointQuadCourse-v0``) |
    | observed_obstacles | 1 | - | M, obstacle slots of the paper observation, nearest first (``wpmpc_gym.observation``) |
    | observation | "paper" | - | "paper" or "rl" |
    | append_paper_observation | False | - | rl only: the paper observation appended after the rl entries (construction only) |
    | dtype | "float32" | - | dtype of both spaces ("float64" for the paper evaluation) |
    | initial_position_noise_m | 0 | m | uniform start noise per axis |
    | random_mission | False | - | a seeded random mission at every reset |
    | mission_options | {} | - | keyword arguments of ``mission.sample_mission`` (the mission distribution) |
    | hold_radius_m | 1.0 | m | radius of the hold term and the "held" metric |
    | vehicle_randomization | {} | 1 | {vehicle field: [lo, hi]}: factors drawn per episode (``wpmpc_gym.realism``; the nominal hover stays the action map's centre) |
    | wind | None | m/s | {mean_m_s or mean_speed_m_s, turbulence, altitude_m}: mean wind plus Dryden turbulence, acting through ``vehicle.drag_coefficients_n_s_m`` |
    | sensor_noise | None | SI | "nominal" or {scale, std, bias_std}: white noise plus a per-episode bias on position, velocity, attitude and body rates in the observation (the truth stays in info; construction only) |
    | push_force_n | 0 | N | a constant horizontal push of this size in a direction drawn per episode, added to f_d |
    | action_delay_steps / observation_delay_steps | 0 / 0 | control steps | the action applied d steps late; the observation d steps old (construction only) |
    | vehicle.* | the paper's quadrotor | SI | ``VehicleConfig`` |
    | reward.* | see ``wpmpc_gym.reward`` | - | ``RewardConfig`` |

    ``reset(options=...)`` takes a mapping of the same fields for that episode only; fields that
    change the spaces are refused there.

    ## Information
    Per-step ``info`` keys with units: ``wpmpc_gym.info``.

    ## Vectorized environment
    ``gym.make_vec("WaypointQuad-v0", num_envs=n, vectorization_mode="vector_entry_point")`` steps
    all vehicles together in compiled code (``vector_env.py``); ``wpmpc_gym.sb3.WaypointQuadSB3VecEnv``
    is the same core as a Stable-Baselines3 ``VecEnv``. Sub-env i seeded with seed + i reproduces the
    single env seeded with seed + i bit for bit.

    ## Version History
    * v0: first release (the reward was redesigned and the normalized action centred on hover before
      any result was published with them).
    * v0, wpmpc-gym 0.3: the integrator became fourth order through motor transients (rotor speeds at
      the RK4 stage times) and rotor commands are capped in every path; trajectories differ from 0.2
      by millimetres (3 of 3,141 committed episode outcomes changed, ``results/physics_change/``).
      Stepping an ended episode now raises ``ResetNeeded``. The id is kept: the task, spaces and
      reward are unchanged.
    * v0, wpmpc-gym 0.4: the RL observation gained one step of history (layout rl@2:
      RL_VELOCITY_CHANGE, 86 entries instead of 83; policies trained on rl@1 are refused); the reward's
      waypoint and success bonuses went from 2 and 20 to 10 and 100, and the speed term from
      0.2 min(e, 1) to 1.0 min(e, 3) (e = abs(speed - v_ref) / v_ref; above the time weight, so that
      flying faster than v_ref no longer pays), the collision penalty from 100 to 500 (a late crash
      must cost more than hovering); returns are not comparable with 0.3, ``reward.py`` says why; ``hold_time_s`` can end episodes after the last waypoint;
      ``mission_options.p_paper_like`` mixes in the paper-like mission family (``families.py``). The
      paper observation, the dynamics and the random family's missions of a seed are unchanged, so
      every MPC result is too; the id is kept.
    * v0, wpmpc-gym 0.4.1: ``reset(options=...)`` takes the mission fields only, as the batched envs
      always did (the single env used to rebuild its simulation for any other field: pass those to
      ``gym.make``); obstacles have kinds (``{kind: ..., ...}``, ``wpmpc_gym.obstacle``; the box and
      polytope forms read as before); the RL observation is computed in compiled code, bit-identical
      in float32 to 0.4's. Observations, rewards, dynamics and every committed episode are unchanged.
    * v0, wpmpc-gym 0.5: RL observation layout rl@3: in the hold phase RL_VELOCITY_ERROR's
      reference is (w(q) - r) / 1 s capped at v_ref instead of v_ref towards w(q), and
      RL_WAYPOINT_DIR shrinks to 0 within 1 m of w(j) (``observation.py``: policies trained on rl@2
      circled w(q)); rl@2 runs are refused. The paper observation, the reward's defaults, the
      dynamics and every MPC episode are unchanged; the id is kept.
    * v0, after 0.5 (unreleased): several obstacles per mission (``obstacles``, ``max_obstacles``,
      ``observed_obstacles``; defaults keep one), two info keys (``obstacle_hit``,
      ``nearest_obstacle``), each vehicle of a batch with its own parameters, and the course task
      ``WaypointQuadCourse-v0`` (``wpmpc_gym/courses.py``); the RL layout rl@4 for several
      observed obstacles (M = 1 keeps rl@3). With the defaults the spaces, observations, rewards,
      dynamics and every committed episode are unchanged; the id is kept.
    * v0, after 0.5 (unreleased): the real world, each feature off by default
      (``wpmpc_gym.realism``): vehicle randomization, wind through a body drag, sensor noise,
      action and observation delays; one info key (``wind_m_s``) and the episode's draws in the
      reset info. With the defaults every committed episode is unchanged (re-flown).

    ## Example
    >>> import gymnasium as gym, wpmpc_gym
    >>> env = gym.make("WaypointQuad-v0", obstacle=None, waypoints=[[0, 0, 0], [5, 0, 2]])
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, obs.dtype
    ((61,), dtype('float32'))
    >>> obs, reward, terminated, truncated, info = env.step([0.5, 0.0, 10.5])
    >>> bool(terminated), bool(truncated), round(float(info["time_s"]), 1)
    (False, False, 0.1)
    """

    # "human" is listed only where pygame (the `render` extra) is installed: Gymnasium's
    # check_env makes the env in every listed mode, and must pass on a base install
    metadata = {"render_modes": ["rgb_array"] + (["human"] if _HAS_PYGAME else []),
                "render_fps": 10}  # 10 Hz = 1 / T

    def __init__(self, render_mode: str | None = None, config: str | None = None, **overrides: Any):
        if render_mode == "human" and not _HAS_PYGAME:
            raise ValueError('render_mode="human" needs pygame: pip install -e ".[render]" '
                             '(render_mode="rgb_array" needs nothing more)')
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, "
                             f"got {render_mode!r}")
        self.render_mode = render_mode
        self.config_path = None if config is None else str(config)
        self.config: EnvConfig = env_config(config, **overrides)
        Mission.from_config(self.config)  # validate the mission at construction
        self.action_space = action_space(self.config)
        self.observation_space = observation_space(self.config)
        self._dtype = np.dtype(self.config.dtype)
        self._core = QuadBatch(self.config, 1)
        self.episode_config = self.config
        self.mission: Mission | None = None
        self._done = False
        self._path: list[np.ndarray] = []
        self._renderer: Any = None  # render3d.SceneRenderer of the episode
        self._last_info: dict = {}
        self._window: Any = None  # human mode: the pygame window and its clock

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        cfg = episode_config(self.config, self.np_random, options)
        self.episode_config = cfg
        self.mission = start_episode(self._core, 0, cfg, self.np_random)
        self._done = False
        pos = self._core.state[0, 0:3].copy()
        self._path = [pos]
        self._renderer, self._last_info = None, {}
        obs = self._core.observations()[0].astype(self._dtype)
        if self.render_mode == "human":
            self.render()
        return obs, {"position": pos.copy(), "velocity": self._core.state[0, 3:6].copy(),
                     "waypoint_index": int(self._core.progress.wp_index[0]),
                     **self._core.episode_draws[0]}

    def step(self, action):
        if self.mission is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._done:
            raise gym.error.ResetNeeded("the episode has ended (terminated or truncated): call "
                                        "reset() before step()")
        core = self._core
        f = action_to_thrust(action, self.action_space, self.config.normalize_actions,
                             core.f_min, core.f_max, core.f_hover[0])
        if f.shape != (3,):
            raise ValueError(f"action must have shape (3,), got {f.shape}")
        reward, terminated, truncated, info = core.step(f[None, :])
        obs = core.observations()[0].astype(self._dtype)
        info = {k: v[0] for k, v in info.items()}
        q = core.routes.n_waypoints[0]
        flags = np.arange(q) < core.progress.wp_index[0]
        flags[q - 1] = bool(core.progress.last_reached[0])
        info["reached_flags"] = flags
        if self.render_mode is not None:
            self._path.append(info["position"].copy())
            self._last_info = info
        self._done = bool(terminated[0] or truncated[0])
        if self.render_mode == "human":
            self.render()
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), info

    def _frame(self) -> np.ndarray:
        """The 3D view of the current instant (``render3d``), (H, W, 3) uint8."""
        from .render3d import Frame, SceneRenderer

        if self.mission is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        if self._renderer is None:
            self._renderer = SceneRenderer(self.mission, self.episode_config)
        core, info = self._core, self._last_info
        pg = core.progress
        return self._renderer.draw(Frame(
            trail=np.array(self._path), quaternion=core.state[0, 6:10].copy(),
            thrust_n=info.get("thrust_realized_n", core.f_hover[0]),
            time_s=float(pg.steps[0] * core.T), speed_m_s=float(np.linalg.norm(core.state[0, 3:6])),
            waypoint_index=int(pg.wp_index[0]), last_reached=bool(pg.last_reached[0]),
            clearance_m=float(np.linalg.norm(pg.to_obstacle[0])) if core.obstacles.n_faces[0].any() else math.inf,
            clipped=bool(info.get("action_clipped", False))))

    def render(self):
        """``rgb_array``: the frame; ``human``: show it in a window (pygame) at render_fps."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array' or 'human' "
                            "to gym.make")
            return None
        img = self._frame()
        if self.render_mode == "rgb_array":
            return img
        import pygame  # the `render` extra

        if self._window is None:
            pygame.init()
            pygame.display.set_caption("WaypointQuad-v0")
            self._window = (pygame.display.set_mode((img.shape[1], img.shape[0])), pygame.time.Clock())
        screen, clock = self._window
        pygame.event.pump()
        screen.blit(pygame.surfarray.make_surface(img.swapaxes(0, 1)), (0, 0))
        pygame.display.flip()
        clock.tick(self.metadata["render_fps"])
        return None

    def close(self):
        if self._window is not None:
            import pygame

            pygame.display.quit()
            pygame.quit()
            self._window = None
