"""Natively batched vector envs over ``QuadBatch``: all vehicles stepped together in compiled code.

* ``WaypointQuadVectorEnv``: a ``gymnasium.vector.VectorEnv`` (gymnasium 1.x conventions: batched
  spaces, dict-of-arrays infos with ``_key`` masks, autoreset in NEXT_STEP mode by default or
  SAME_STEP). Registered as the env's ``vector_entry_point``:
  ``gym.make_vec("WaypointQuad-v0", num_envs=256, vectorization_mode="vector_entry_point")``.
* ``WaypointQuadSB3VecEnv``: a Stable-Baselines3 ``VecEnv`` over the same core (same-step
  autoreset, ``terminal_observation`` and ``TimeLimit.truncated`` in the per-env info dicts), so
  ``PPO("MlpPolicy", WaypointQuadSB3VecEnv(64))`` trains on the batched physics directly.

Sub-env i seeded with ``seed + i`` gives, bit for bit, the trajectory of the single env
``gym.make("WaypointQuad-v0").reset(seed=seed + i)`` under the same actions: both run the same
``QuadBatch`` code and draw from a per-env generator in the same order.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .actions import action_to_thrust
from .config import ConfigError, _canonical, env_config
from .core import QuadBatch
from .env import MISSION_KEYS, action_space, episode_config, observation_space, start_episode
from .mission import Mission


class _Batch:
    """n episodes over one QuadBatch: per-env generators, configs and resets."""

    def __init__(self, num_envs: int, config: str | None, overrides: dict):
        if not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        self.n = num_envs
        self.config_path = None if config is None else str(config)
        self.config = env_config(config, **overrides)
        Mission.from_config(self.config)
        self.core = QuadBatch(self.config, num_envs)
        self.rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self.single_action_space = action_space(self.config)
        self.single_observation_space = observation_space(self.config)

    def seed(self, seed: int | Sequence[int | None] | None) -> None:
        seeds = seed if isinstance(seed, (list, tuple, np.ndarray)) else (
            [None] * self.n if seed is None else [seed + i for i in range(self.n)])
        if len(seeds) != self.n:
            raise ValueError(f"need {self.n} seeds, got {len(seeds)}")
        self.rngs = [seeding.np_random(s)[0] for s in seeds]

    def reset_env(self, i: int, options: dict | None) -> None:
        if options:
            bad = sorted(set(_canonical(options)) - set(MISSION_KEYS))
            if bad:
                raise ConfigError(f"vector env reset(options=...) can only change the mission "
                                  f"{list(MISSION_KEYS)}; got {bad} (they are shared by all "
                                  "vehicles: pass them at construction)")
        start_episode(self.core, i, episode_config(self.config, self.rngs[i], options), self.rngs[i])

    def thrust(self, actions: Any) -> np.ndarray:
        f = action_to_thrust(actions, self.single_action_space, self.config.normalize_actions,
                             self.core.f_min, self.core.f_max)
        if f.shape != (self.n, 3):
            raise ValueError(f"actions must have shape ({self.n}, 3), got {f.shape}")
        return f


class WaypointQuadVectorEnv(VectorEnv):
    """``num_envs`` WaypointQuad-v0 vehicles stepped together (see the module docstring)."""

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, config: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **overrides: Any):
        if render_mode is not None:
            raise ValueError("the batched env does not render; use the single env for images")
        self._b = _Batch(num_envs, config, overrides)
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

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict | None = None):
        options = dict(options or {})
        mask = np.asarray(options.pop("reset_mask", np.ones(self.num_envs, dtype=bool)))
        if seed is not None:
            self._b.seed(seed)
            self.action_space.seed(seed if isinstance(seed, int) else None)
        for i in np.nonzero(mask)[0]:
            self._b.reset_env(int(i), options)
        self._needs_reset[mask] = False
        return self._b.core.observations(), {}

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
        obs = core.observations()
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            info["final_obs"] = obs.copy()
            info["_final_obs"] = done.copy()
            for i in np.nonzero(done)[0]:
                self._b.reset_env(int(i), None)
            obs = core.observations()
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._needs_reset = done.copy()
        for k in list(info):
            if not k.startswith("_"):
                info["_" + k] = np.ones(self.num_envs, dtype=bool)
        return obs, reward, term, trunc, info


def _sb3_vecenv_base():
    from stable_baselines3.common.vec_env import VecEnv

    return VecEnv


class WaypointQuadSB3VecEnv(_sb3_vecenv_base()):
    """A Stable-Baselines3 VecEnv over the batched core (same-step autoreset).

    Args:
        num_envs: number of vehicles.
        config, **overrides: as for ``gym.make("WaypointQuad-v0", ...)``.
        info_keys: per-step metrics of the core's info copied into each env's info dict
            (default none: building dicts is the costly part at 256 envs).
    """

    def __init__(self, num_envs: int, config: str | None = None, info_keys: Sequence[str] = (),
                 **overrides: Any):
        self._b = _Batch(num_envs, config, overrides)
        self.config = self._b.config
        self.config_path = self._b.config_path
        self.info_keys = tuple(info_keys)
        self.render_mode = None  # the batched env does not render
        self._seeds: list[int | None] = [None] * num_envs
        self._options: list[dict] = [{} for _ in range(num_envs)]
        super().__init__(num_envs, self._b.single_observation_space, self._b.single_action_space)
        self._actions = None

    def reset(self):
        for i in range(self.num_envs):
            if self._seeds[i] is not None:
                self._b.rngs[i] = seeding.np_random(self._seeds[i])[0]
            self._b.reset_env(i, self._options[i] or None)
        self._seeds = [None] * self.num_envs
        self._reset_infos = [{} for _ in range(self.num_envs)]
        return self._b.core.observations()

    def seed(self, seed: int | None = None):
        # SB3 >= 2 stores seeds and applies them at the next reset()
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return self._seeds

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        core = self._b.core
        reward, term, trunc, info = core.step(self._b.thrust(self._actions))
        done = term | trunc
        obs = core.observations()
        infos = [{k: info[k][i] for k in self.info_keys} for i in range(self.num_envs)]
        for i in np.nonzero(done)[0]:
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            self._b.reset_env(int(i), None)
        if done.any():
            obs = core.observations()
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
