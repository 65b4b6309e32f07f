"""The batched WaypointQuad core as a Stable-Baselines3 ``VecEnv``.

Same-step autoreset, ``terminal_observation`` and ``TimeLimit.truncated`` in the per-env info
dicts, so ``PPO("MlpPolicy", WaypointQuadSB3VecEnv(64))`` trains on the batched physics directly.
This module imports SB3 (and so torch); ``wpmpc_gym.vector_env`` does not.

For training with an asymmetric critic: ``privileged=True`` appends the disturbance force f_d
(frame G, in N) to every observation, and ``experiments.training.policies.PrivilegedCriticPolicy``
feeds those entries to the value network only; the actor's network never receives them (the disturbance stays
unobserved by the policy, Assumption 1 of the paper).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv

from .vector_env import EpisodeBatch

#: The config fields a training curriculum may change between resets (``set_episode_fields``).
EPISODE_FIELDS = ("mission_options", "course_difficulty")

#: Entries ``privileged=True`` appends to an observation: f_d in frame G [N].
PRIVILEGED_DIM = 3


def unwrap(venv: Any) -> Any:
    """The VecEnv under SB3's wrappers (VecNormalize, VecMonitor, ...): their ``venv`` chain."""
    while hasattr(venv, "venv"):
        venv = venv.venv
    return venv


class WaypointQuadSB3VecEnv(VecEnv):
    """A Stable-Baselines3 VecEnv over the batched core (same-step autoreset).

    Args:
        num_envs: number of vehicles.
        config, **overrides: as for ``gym.make("WaypointQuad-v0", ...)``.
        info_keys: per-step metrics of the core's info copied into each env's info dict
            (default none: building dicts is the costly part at 256 envs).
        privileged: append f_d (frame G, N; ``PRIVILEGED_DIM`` entries) to each observation, for
            a critic that sees it (``experiments.training.policies.PrivilegedCriticPolicy``); training only.
        replay_failures: probability in [0, 1) that an autoreset, instead of drawing a new
            mission, replays the mission of an episode that failed (ended without reaching the
            last waypoint, or terminated: a collision or a box exit), drawn uniformly from the
            ``replay_capacity`` most recent failures (a failure replayed and failed again is
            stored again, so missions that keep failing come back more often); training only.
            0 (default): no replay, and no draw is spent on it.
        replay_capacity: failures kept (int >= 1).
    """

    def __init__(self, num_envs: int, config: str | None = None, info_keys: Sequence[str] = (),
                 privileged: bool = False, replay_failures: float = 0.0, replay_capacity: int = 1024,
                 **overrides: Any):
        if isinstance(replay_failures, bool) or not isinstance(replay_failures, (int, float)) \
                or not 0.0 <= replay_failures < 1.0:
            raise ValueError(f"replay_failures must be a probability in [0, 1), got {replay_failures!r}")
        if isinstance(replay_capacity, bool) or not isinstance(replay_capacity, int) or replay_capacity < 1:
            raise ValueError(f"replay_capacity must be an int >= 1, got {replay_capacity!r}")
        self.replay_failures = float(replay_failures)
        self._failures: deque = deque(maxlen=replay_capacity)
        self._replay_rng = np.random.default_rng(0)
        #: autoresets that replayed a failure, and failures recorded (diagnostics)
        self.replays, self.failures_seen = 0, 0
        self._b = EpisodeBatch(num_envs, config, overrides)
        self.config = self._b.config
        self.config_path = self._b.config_path
        self.info_keys = tuple(info_keys)
        self.privileged = bool(privileged)
        self.render_mode = None  # the batched env does not render
        self._seeds: list[int | None] = [None] * num_envs
        self._options: list[dict] = [{} for _ in range(num_envs)]
        space = self._b.single_observation_space
        if self.privileged:
            big = np.full(PRIVILEGED_DIM, np.inf)
            space = gym.spaces.Box(np.concatenate([space.low, -big]).astype(space.dtype),
                                   np.concatenate([space.high, big]).astype(space.dtype), dtype=space.dtype)
        super().__init__(num_envs, space, self._b.single_action_space)
        self._actions: np.ndarray | None = None

    def _observations(self) -> np.ndarray:
        obs = self._b.observations()
        if not self.privileged:
            return obs
        return np.concatenate([obs, self._b.core.routes.disturbance.astype(obs.dtype)], axis=1)

    def reset(self):
        opts = self._b.check_env_options(list(self._options))  # set_options' entries, checked first

        def reseed() -> None:  # SB3 >= 2: the seeds of seed(), applied at this reset
            for i, s in enumerate(self._seeds):
                if s is not None:
                    self._b.rngs[i] = seeding.np_random(s)[0]

        per_env: list[dict | None] = list(opts) if opts is not None else [None] * self.num_envs
        self._b.reset_envs(range(self.num_envs), [o or None for o in per_env], reseed)
        self._seeds = [None] * self.num_envs
        batched = self._b.reset_infos()  # the single env's reset info keys, per sub-env
        self.reset_infos = [{k: v[i] for k, v in batched.items()}
                            for i in range(self.num_envs)]
        return self._observations()

    def seed(self, seed: int | None = None):
        # SB3 >= 2 stores seeds and applies them at the next reset()
        self._seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        self._replay_rng = np.random.default_rng(None if seed is None else (seed, 1))
        return self._seeds

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        core = self._b.core
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        reward, term, trunc, info = core.step(self._b.thrust(self._actions))
        done = term | trunc
        obs = self._observations()  # before the resets: a terminal observation keeps its f_d
        infos = [{k: info[k][i] for k in self.info_keys} for i in range(self.num_envs)]
        # failed episodes (replay only): no last waypoint, or terminated; read before the resets
        failed = term | ~core.progress.last_reached if self.replay_failures else term
        for i in np.nonzero(done)[0]:
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            self._autoreset(int(i), bool(failed[i]))
        if done.any():
            obs = self._observations()
        return obs, reward.astype(np.float32), done, infos

    def _autoreset(self, i: int, failed: bool) -> None:
        if self.replay_failures == 0.0:
            self._b.reset_env(i, None)
            return
        if failed:
            self._failures.append(self._b.episode_configs[i])
            self.failures_seen += 1
        if self._failures and self._replay_rng.random() < self.replay_failures:
            self._b.replay_env(i, self._failures[int(self._replay_rng.integers(len(self._failures)))])
            self.replays += 1
        else:
            self._b.reset_env(i, None)

    def set_mission_options(self, options: dict) -> None:
        """Change the random-mission distribution (``mission_options``) from the next resets on
        (a curriculum); validated like the config field."""
        self.set_episode_fields(mission_options=dict(options))

    def set_episode_fields(self, **fields: Any) -> None:
        """Change the fields that shape the next resets' missions (``EPISODE_FIELDS``:
        ``mission_options``, ``course_difficulty``), from the next resets on (a curriculum);
        validated like the config's fields."""
        unknown = set(fields) - set(EPISODE_FIELDS)
        if unknown:
            raise ValueError(f"set_episode_fields takes {list(EPISODE_FIELDS)}, got {sorted(unknown)}")
        self._b.config = self._b.config.replace(**fields)
        self.config = self._b.config

    def episode_fields(self) -> dict[str, Any]:
        """The current values of ``EPISODE_FIELDS`` (what a curriculum stage sets)."""
        return {k: getattr(self.config, k) for k in EPISODE_FIELDS}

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
