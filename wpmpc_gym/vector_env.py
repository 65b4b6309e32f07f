"""Natively batched vector envs over ``QuadBatch``: all vehicles stepped together in compiled code.

* ``WaypointQuadVectorEnv``: a ``gymnasium.vector.VectorEnv`` (gymnasium 1.x conventions: batched
  spaces, dict-of-arrays infos with ``_key`` masks, autoreset in NEXT_STEP mode by default or
  SAME_STEP). Registered as the env's ``vector_entry_point``:
  ``gym.make_vec("WaypointQuad-v0", num_envs=256, vectorization_mode="vector_entry_point")``.
* ``wpmpc_gym.sb3.WaypointQuadSB3VecEnv``: the same batch as a Stable-Baselines3 ``VecEnv`` (in
  its own module, so that this one never imports SB3 or torch).

Sub-env i seeded with ``seed + i`` gives, bit for bit, the trajectory of the single env
``gym.make("WaypointQuad-v0").reset(seed=seed + i)`` under the same actions: both run the same
``QuadBatch`` code and draw from a per-env generator in the same order.
"""

from __future__ import annotations

import copy
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .actions import action_to_thrust
from .config import EnvConfig, env_config
from .core import QuadBatch
from .env import action_space, episode_config, observation_space, start_episode
from .mission import Mission

#: Most vehicles in one batched env, and the memory each needs (state, mission, observations).
MAX_NUM_ENVS = 65536
BYTES_PER_VEHICLE = 4096


class EpisodeBatch:
    """n episodes over one QuadBatch: per-env generators, configs and resets."""

    def __init__(self, num_envs: Any, config: str | None, overrides: dict):
        if not isinstance(num_envs, numbers.Integral) or isinstance(num_envs, (bool, np.bool_)) \
                or int(num_envs) < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        self.n: int = int(num_envs)
        num_envs = self.n
        if num_envs > MAX_NUM_ENVS:
            raise ValueError(f"num_envs={num_envs} is more than {MAX_NUM_ENVS} vehicles (about "
                             f"{num_envs * BYTES_PER_VEHICLE / 2**30:.1f} GiB of state, and a reset "
                             "of minutes); step several batches instead")
        self.config_path: str | None = None if config is None else str(config)
        self.config: EnvConfig = env_config(config, **overrides)
        Mission.from_config(self.config)
        self.core: QuadBatch = QuadBatch(self.config, num_envs)
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.single_action_space: gym.spaces.Box = action_space(self.config)
        self.single_observation_space: gym.spaces.Box = observation_space(self.config)
        self.dtype: np.dtype = np.dtype(self.config.dtype)
        self.started: np.ndarray = np.zeros(num_envs, dtype=bool)  # reset at least once
        #: the config of each env's current episode (its mission drawn)
        self.episode_configs: list[EnvConfig | None] = [None] * num_envs

    def seed(self, seed: int | Sequence[int | None] | None, mask: np.ndarray | None = None) -> None:
        """Per-env generators from ``seed`` (int: seed + i; a sequence: one per env; None: fresh
        entropy). With ``mask``, only the masked envs get a new generator."""
        seeds: Sequence[int | None]
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = list(seed)
        elif seed is None:
            seeds = [None] * self.n
        elif isinstance(seed, numbers.Integral):
            seeds = [int(seed) + i for i in range(self.n)]
        else:
            raise ValueError(f"seed must be an int, a sequence of {self.n} ints or None, got {seed!r}")
        if len(seeds) != self.n:
            raise ValueError(f"need {self.n} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            if mask is None or mask[i]:
                self.rngs[i] = seeding.np_random(s)[0]

    def reset_envs(self, idx: Sequence[int], options: Sequence[Any], reseed: Any = None) -> None:
        """Reset envs ``idx`` (``options[k]`` for env ``idx[k]``) after ``reseed()`` (which may give
        them new generators), all or none: every episode is drawn and checked before any env is
        reset, and on an error every generator of ``idx`` is as it was."""
        saved = {i: copy.deepcopy(self.rngs[i]) for i in idx}
        try:
            if reseed is not None:
                reseed()
            cfgs = [self.episode(i, o) for i, o in zip(idx, options)]
        except BaseException:
            for i, g in saved.items():
                self.rngs[i] = g
            raise
        for i, cfg in zip(idx, cfgs):
            self.replay_env(i, cfg)

    def reset_env(self, i: int, options: dict | None) -> None:
        self.replay_env(i, self.episode(i, options, check=False))  # start_episode builds the mission

    def episode(self, i: int, options: Any, check: bool = True) -> EnvConfig:
        """Env i's next episode config, drawn from its generator and (``check``) its mission
        built, without resetting it. ``episode_config`` refuses non-mission options: the same
        rule as the single env's."""
        cfg = episode_config(self.config, self.rngs[i], options)
        if check:
            Mission.from_config(cfg)
        return cfg

    def check_env_options(self, per_env: Any) -> list[dict] | None:
        """``reset(options={"env_options": ...})`` as n dicts (None entries as {}), or None;
        ValueError naming the problem (not a sequence, the wrong length, an entry that is not a
        mapping)."""
        if per_env is None:
            return None
        if isinstance(per_env, (str, bytes, Mapping)) or not isinstance(per_env, (Sequence, np.ndarray)):
            raise ValueError(f"env_options must be a list of {self.n} mappings (or None entries), got "
                             f"{type(per_env).__name__}")
        if len(per_env) != self.n:
            raise ValueError(f"env_options must have one entry per env ({self.n}), got {len(per_env)}")
        out: list[dict] = []
        for i, e in enumerate(per_env):
            if e is not None and not isinstance(e, Mapping):
                raise ValueError(f"env_options[{i}] must be a mapping of mission fields or None, got "
                                 f"{type(e).__name__}: {e!r}")
            out.append(dict(e or {}))
        return out

    def replay_env(self, i: int, cfg: EnvConfig) -> None:
        """Start env i on the episode config ``cfg`` (from :func:`episode_config`: no new mission
        is drawn; the start noise is)."""
        start_episode(self.core, i, cfg, self.rngs[i])
        self.episode_configs[i] = cfg
        self.started[i] = True

    def observations(self) -> np.ndarray:
        return self.core.observations().astype(self.dtype)

    def reset_infos(self) -> dict[str, np.ndarray]:
        """The reset info of every env, batched: the single env's keys, (n, ...) arrays."""
        info = {"position": self.core.state[:, 0:3].copy(), "velocity": self.core.state[:, 3:6].copy(),
                "waypoint_index": self.core.progress.wp_index.copy()}
        draws = self.core.episode_draws
        for k in sorted({k for d in draws for k in d}):  # the realism draws, where every env has them
            if all(k in d for d in draws):
                info[k] = np.array([d[k] for d in draws])
        return info

    def thrust(self, actions: Any) -> np.ndarray:
        if not self.started.all():
            raise gym.error.ResetNeeded(f"call reset() before step(): sub-envs "
                                        f"{np.nonzero(~self.started)[0].tolist()} were never reset")
        f = action_to_thrust(actions, self.single_action_space, self.config.normalize_actions,
                             self.core.f_min, self.core.f_max, self.core.f_hover)
        if f.shape != (self.n, 3):
            raise ValueError(f"actions must have shape ({self.n}, 3), got {f.shape}")
        return f


class WaypointQuadVectorEnv(VectorEnv):
    """``num_envs`` WaypointQuad-v0 vehicles stepped together (see the module docstring)."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, config: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **overrides: Any):
        if render_mode is not None:
            raise ValueError("the batched env does not render; use the single env for images")
        self._b = EpisodeBatch(num_envs, config, overrides)
        self.num_envs = num_envs
        self.config = self._b.config
        self.config_path = self._b.config_path
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be NEXT_STEP or SAME_STEP, got {mode}")
        self.autoreset_mode = mode
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.single_action_space = self._b.single_action_space
        self.single_observation_space = self._b.single_observation_space
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset the envs of ``reset_mask`` (default all), gymnasium's conventions.

        ``options``: mission fields (``MISSION_KEYS``) for every reset env, plus
        ``reset_mask`` ((n,) bool) and ``env_options`` (a sequence of n mappings or None: each
        env's own mission fields, on top of the shared ones). With a mask, only the masked envs
        are reseeded. Returns the observations and the reset info of every env (position,
        velocity, waypoint index), as (n, ...) arrays.
        """
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        if mask.shape != (self.num_envs,) or mask.dtype != bool:
            raise ValueError(f"reset_mask must be a ({self.num_envs},) bool array, got "
                             f"{mask.dtype} of shape {mask.shape}")
        per_env = self._b.check_env_options(options.pop("env_options", None))
        idx = [int(i) for i in np.nonzero(mask)[0]]
        self._b.reset_envs(idx, [{**options, **(per_env[i] if per_env is not None else {})} for i in idx],
                           None if seed is None else lambda: self._b.seed(seed, mask))
        if seed is not None:
            self.action_space.seed(seed if isinstance(seed, int) else None)
        self._needs_reset[mask] = False
        return self._b.observations(), self._b.reset_infos()

    @property
    def missions(self) -> list[Mission | None]:
        """The mission each env is flying (None before its first reset)."""
        return list(self._b.core.missions)

    def step(self, actions):
        core = self._b.core
        f = self._b.thrust(actions)
        reward, term, trunc, info = core.step(f)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._needs_reset.any():
            # the envs done last step are reset now: their action is ignored, reward 0
            for i in np.nonzero(self._needs_reset)[0]:
                self._b.reset_env(int(i), None)
            r = self._needs_reset
            reward[r], term[r], trunc[r] = 0.0, False, False
        done = term | trunc
        obs = self._b.observations()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            info["final_obs"] = obs.copy()
            info["_final_obs"] = done.copy()
            for i in np.nonzero(done)[0]:
                self._b.reset_env(int(i), None)
            obs = self._b.observations()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._needs_reset = done.copy()
        for k in list(info):
            if not k.startswith("_"):
                info["_" + k] = np.ones(self.num_envs, dtype=bool)
        return obs, reward, term, trunc, info
