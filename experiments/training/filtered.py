"""Training with the safety filter in the loop (the trainer's ``wpmpc.safety_filter``).

PPO's sampled action goes through ``agents.SafetyFilter`` inside the env step
(:class:`FilteredVecEnv`, under VecMonitor and VecNormalize), and the rollout stores the action
that was applied, with its log-probability under the policy that sampled it
(:class:`StoreFilteredActions`), so that the update learns from what the vehicle did (Pizarro
Bejarano et al., RA-L 2024, filter during training). Validation flies the policy alone.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from agents.safety_filter import SafetyFilter


class _Given:
    """The filter's "policy" inside the env step: the actions PPO sampled, as set."""

    def __init__(self) -> None:
        self.actions = np.zeros((0, 3))

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        return self.actions, None

    def reset(self) -> None:
        """No memory."""


class FilteredVecEnv(VecEnvWrapper):
    """The batched env (made with ``append_paper_observation=True``) with every action through
    the safety filter; the learner sees only the policy's entries (the observation before the
    paper part, terminal observations included). ``infos[i]`` gains ``filtered_action`` (the
    applied action, the env's action units) and ``filter_intervened``; ``interventions`` and
    ``steps`` count them over the run. ``penalty``: each step's reward less ``penalty`` times
    ||u_L - u||^2, the squared change of the action (the env's action units; the trainer's
    ``wpmpc.filter_penalty``), the price of a refused proposal."""

    def __init__(self, venv: VecEnv, filter_options: dict | None = None, penalty: float = 0.0):
        self._given = _Given()
        self.penalty = float(penalty)
        self.filter = SafetyFilter.for_env(self._given, venv, filter=filter_options)
        k = self.filter.policy_dim
        space = venv.observation_space
        assert isinstance(space, gym.spaces.Box)
        super().__init__(venv, observation_space=gym.spaces.Box(space.low[:k], space.high[:k],
                                                                dtype=space.dtype))
        self._k = k
        self._obs = np.zeros((venv.num_envs, space.shape[0]))
        self._starts = np.ones(venv.num_envs, dtype=bool)
        self._applied = np.zeros((venv.num_envs, 3))
        self._changed = np.zeros(venv.num_envs, dtype=bool)
        self.interventions = 0
        self.steps = 0

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        self._obs = np.asarray(obs)
        self._starts[:] = True
        return self._obs[:, :self._k]

    def step_async(self, actions: np.ndarray) -> None:
        self._given.actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 3)
        applied, _ = self.filter.predict(self._obs, episode_start=self._starts)
        self._starts[:] = False
        self._applied = np.asarray(applied).reshape(self.num_envs, 3)
        self._changed = self.filter.last_intervened.copy()
        self.interventions += int(self._changed.sum())
        self.steps += self.num_envs
        self.venv.step_async(self._applied.astype(self.venv.action_space.dtype))

    def step_wait(self) -> Any:
        obs, rewards, dones, infos = self.venv.step_wait()
        if self.penalty > 0.0:
            change = ((self._applied - self._given.actions) ** 2).sum(axis=1)
            rewards = rewards - (self.penalty * change).astype(rewards.dtype)
        self._obs = np.asarray(obs)
        self._starts = np.asarray(dones, dtype=bool).copy()
        for i, info in enumerate(infos):
            info["filtered_action"] = self._applied[i].copy()
            info["filter_intervened"] = bool(self._changed[i])
            term = info.get("terminal_observation")
            if term is not None:
                info["terminal_observation"] = np.asarray(term)[:self._k]
        return self._obs[:, :self._k], rewards, dones, infos


class StoreFilteredActions(BaseCallback):
    """After each env step of PPO's rollout (before the rollout buffer takes it): the rows the
    filter changed store the applied action and its log-probability under the policy, so the
    update's importance ratio refers to the action the env received."""

    def _on_step(self) -> bool:
        import torch

        infos = self.locals["infos"]
        changed = [i for i, info in enumerate(infos) if info.get("filter_intervened")]
        if not changed:
            return True
        actions = self.locals["actions"]
        log_probs = self.locals["log_probs"]
        obs_tensor = self.locals["obs_tensor"]
        for i in changed:
            actions[i] = infos[i]["filtered_action"]
        idx = torch.as_tensor(changed)
        policy: Any = self.model.policy
        with torch.no_grad():
            _, lp, _ = policy.evaluate_actions(obs_tensor[idx],
                                               torch.as_tensor(actions[changed], dtype=obs_tensor.dtype))
        log_probs[idx] = lp.to(log_probs.dtype)
        return True


class TrainingCollisions(BaseCallback):
    """Counts the training episodes and those that ended inside an obstacle (every run; the
    training env copies ``inside_obstacle`` into each step's info)."""

    def __init__(self) -> None:
        super().__init__()
        self.episodes = 0
        self.collided = 0

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                self.episodes += 1
                self.collided += bool(info.get("inside_obstacle", False))
        return True
