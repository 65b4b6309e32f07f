"""The batched WaypointQuad core as a Stable-Baselines3 ``VecEnv``.

Same-step autoreset, ``terminal_observation`` and ``TimeLimit.truncated`` in the per-env info
dicts, so ``PPO("MlpPolicy", WaypointQuadSB3VecEnv(64))`` trains on the batched physics directly.
This module imports SB3 (and so torch); ``wpmpc_gym.vector_env`` does not.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv

from .vector_env import _Batch


class WaypointQuadSB3VecEnv(VecEnv):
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
        self._actions: np.ndarray | None = None

    def reset(self):
        for i in range(self.num_envs):
            if self._seeds[i] is not None:
                self._b.rngs[i] = seeding.np_random(self._seeds[i])[0]
            self._b.reset_env(i, self._options[i] or None)
        self._seeds = [None] * self.num_envs
        batched = self._b.reset_infos()  # the single env's reset info keys, per sub-env
        self.reset_infos = [{k: v[i] for k, v in batched.items()}
                            for i in range(self.num_envs)]
        return self._b.observations()

    def seed(self, seed: int | None = None):
        # SB3 >= 2 stores seeds and applies them at the next reset()
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        return self._seeds

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        core = self._b.core
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        reward, term, trunc, info = core.step(self._b.thrust(self._actions))
        done = term | trunc
        obs = self._b.observations()
        infos = [{k: info[k][i] for k in self.info_keys} for i in range(self.num_envs)]
        for i in np.nonzero(done)[0]:
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            self._b.reset_env(int(i), None)
        if done.any():
            obs = self._b.observations()
        return obs, reward.astype(np.float32), done, infos

    def set_mission_options(self, options: dict) -> None:
        """Change the random-mission distribution (``mission_options``) from the next resets on
        (a curriculum); validated like the config field."""
        self._b.config = self._b.config.replace(mission_options=dict(options))
        self.config = self._b.config

    def missions(self) -> list:
        """The current ``Mission`` of every sub-env."""
        return list(self._b.core.missions)

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """The attribute of the batch, once per index asked (every sub-env shares the batch's)."""
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set an attribute of the batch: the sub-envs share one core, so a value for only some
        of them cannot be kept; asking for a strict subset raises instead of setting all."""
        if indices is not None and sorted(set(self._get_indices(indices))) != list(range(self.num_envs)):
            raise NotImplementedError(f"set_attr({attr_name!r}) on sub-envs {list(self._get_indices(indices))}: "
                                      "the batched env's sub-envs share their attributes; set all of them")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices=None, **kwargs) -> list[Any]:
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
