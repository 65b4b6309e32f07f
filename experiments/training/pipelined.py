"""PPO that collects its next rollout in a second process while its networks update.

SB3's PPO alternates: collect n_steps x n_envs env steps with the current policy, then update.
On this 2-core machine a second thread barely speeds up either half (the shipped 256 x 64
rollout: collecting 0.26-0.32 s with one thread, 0.23-0.26 s with two; the update 0.25 s and
0.22-0.24 s), so running the halves side by side on one core each nearly halves the wall time
of an iteration. A rollout *thread* does not: it holds the GIL for most of its Python-level
stepping, and the update beside it slowed from 0.25 to 0.42 s (37,500 env steps/s against
38,000-39,800 for plain PPO), so the rollout runs in a process of its own.

:class:`PipelinedPPO`:

* iteration k's update trains on rollout R_k while the worker collects R_{k+1}. R_{k+1} is
  collected with the policy as it was before update k (its weights are sent when update k
  starts): a policy lag of one update. PPO's importance ratio and clipping are taken against the
  behaviour policy's log-probabilities stored in the buffer, as in asynchronous PPO variants;
* the worker owns the stepped env (built by ``env_factory``, seeded like the main process's), its
  VecNormalize statistics, which it sends back with each rollout, and a copy of the policy. The
  main process's env is used for its spaces, and its VecNormalize receives the worker's
  statistics, so validation and saved ``vecnormalize.pkl`` files read what the rollouts saw;
* callbacks run in the main process once per rollout, between the worker's rollouts: validation,
  checkpoints and the wall-clock budget see a consistent policy and statistics, and a change of
  the main env's episode fields (the curriculum) reaches the worker with the next weights.
  Their step counts are rollout boundaries (multiples of n_steps x n_envs);
* deterministic: the worker's torch generator is seeded from the model's seed and the two
  processes exchange data only at the iteration boundary, so a seed gives the same run however
  the processes are scheduled.

The saved model is an ordinary PPO zip (``PPO.load``).

Measured on this machine (2 vCPUs): ``python -m benchmarks.pipelined``
(``results/benchmarks_pipelined.md``) gives 1.13-1.46x plain PPO's iterations per second in
steady state on a shipped policy, and two back-to-back 2-minute ``benchmarks.training`` runs of
``results/ppo_trials/t19/config.yaml`` gave 50,500 and 46,300 env steps/s against 38,700 for
the shipped file. In a contended hour it gave nothing: 1-minute pairs ran +3 %, and the t19
trials at 33,400-36,200 env steps/s, their update taking 0.39 s beside the worker against
0.25 s alone. Two busy vCPUs do not always give two cores' worth of work here. The shipped file
does not use it (``results/ppo_trials/README.md``, t19).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import obs_as_tensor
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from wpmpc_gym.sb3 import unwrap

#: RolloutBuffer arrays a rollout message carries, each (n_steps, n_envs, ...).
BUFFER_FIELDS = ("observations", "actions", "rewards", "returns", "episode_starts", "values",
                 "log_probs", "advantages")


def collect(policy: Any, env: VecEnv, buffer: RolloutBuffer, obs: Any, starts: np.ndarray,
            n_steps: int, gamma: float) -> tuple[Any, np.ndarray, list[dict]]:
    """Fill ``buffer`` with n_steps x n_envs env steps of ``policy`` from ``obs``, as SB3's
    ``collect_rollouts`` does (clipped actions, time limits bootstrapped with the terminal
    observation's value, SB3 #633), without callbacks; returns the last observations and
    episode starts and the VecMonitor episode infos."""
    space = env.action_space
    low, high = space.low, space.high  # type: ignore[attr-defined]
    buffer.reset()
    episodes: list[dict] = []
    dones = np.zeros(env.num_envs, dtype=bool)
    for _ in range(n_steps):
        with th.no_grad():
            actions, values, log_probs = policy(obs_as_tensor(obs, policy.device))
        actions = actions.cpu().numpy()
        new_obs, rewards, dones, infos = env.step(np.clip(actions, low, high))
        trunc = [i for i in np.nonzero(dones)[0] if infos[i].get("TimeLimit.truncated", False)
                 and infos[i].get("terminal_observation") is not None]
        if trunc:  # one forward pass for all the step's truncated episodes
            term = np.stack([infos[i]["terminal_observation"] for i in trunc])
            with th.no_grad():
                v = policy.predict_values(obs_as_tensor(term, policy.device)).cpu().numpy()
            rewards = rewards.copy()
            rewards[trunc] += gamma * v[:, 0]
        episodes += [infos[i]["episode"] for i in np.nonzero(dones)[0] if "episode" in infos[i]]
        buffer.add(obs, actions, rewards, starts, values, log_probs)
        obs, starts = new_obs, dones
    with th.no_grad():
        last = policy.predict_values(obs_as_tensor(obs, policy.device))
    buffer.compute_returns_and_advantage(last_values=last, dones=dones)
    return obs, starts, episodes


def _no_schedule(progress_remaining: float) -> float:
    """The worker's policy never steps its optimizer: a picklable stand-in learning rate."""
    return 0.0


def _worker(conn: Any, env_factory: Callable[[], VecEnv], policy_spec: tuple[type, dict], n_steps: int,
            gamma: float, gae_lambda: float, seed: int | None, numba_threads: int) -> None:
    """The rollout process: wait for (weights, mission options), collect, send the rollout.
    Ctrl-C is the main process's to handle (it keeps a checkpoint and stops this worker)."""
    import signal

    import numba

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    th.set_num_threads(1)
    numba.set_num_threads(numba_threads)
    if seed is not None:
        th.manual_seed(seed)
    try:
        cls, params = policy_spec
        policy = cls(**params)
        env = env_factory()
        obs = env.reset()
        starts = np.ones(env.num_envs, dtype=bool)
        buffer = RolloutBuffer(n_steps, env.observation_space, env.action_space, device="cpu",
                               gamma=gamma, gae_lambda=gae_lambda, n_envs=env.num_envs)
        policy.set_training_mode(False)
        while True:
            msg = conn.recv()
            if msg is None:
                break
            state, options = msg
            policy.load_state_dict(state)
            base = unwrap(env)
            if options is not None and base.episode_fields() != options:
                base.set_episode_fields(**options)
            obs, starts, episodes = collect(policy, env, buffer, obs, starts, n_steps, gamma)
            stats = ({"obs_rms": env.obs_rms, "ret_rms": env.ret_rms, "returns": env.returns}
                     if isinstance(env, VecNormalize) else {})
            conn.send({"buffer": {k: getattr(buffer, k) for k in BUFFER_FIELDS},
                       "episodes": episodes, "stats": stats})
    except BaseException as exc:  # reported to the main process, which raises it
        conn.send({"error": f"{type(exc).__name__}: {exc}"})
    finally:
        conn.close()


class PipelinedPPO(PPO):
    """:class:`stable_baselines3.PPO` with rollout collection in a worker process, overlapped
    with the update (see the module docstring for the schedule and its one-update lag).

    Args:
        policy, env: as for ``PPO``; ``env`` is the main process's env (spaces, statistics).
        env_factory: a picklable callable returning the env the worker steps: the same stack
            and seeds as ``env`` (``env`` itself is never stepped).
        rollout_numba_threads: numba threads of the batched physics in the worker.
        **kwargs: as for ``PPO`` (``use_sde`` is not supported). Use ``torch.set_num_threads(1)``
            in the main process, so that each half has one of two cores.
    """

    def __init__(self, policy: Any, env: Any, env_factory: Callable[[], VecEnv] | None = None,
                 rollout_numba_threads: int = 1, **kwargs: Any):
        super().__init__(policy, env, **kwargs)
        if self.use_sde:
            raise ValueError("PipelinedPPO does not support use_sde")
        self.env_factory = env_factory
        self.rollout_numba_threads = int(rollout_numba_threads)
        self._proc: Any = None
        self._conn: Any = None
        self._pending = False  # a rollout is being collected

    def _excluded_save_params(self) -> list[str]:  # saved zips are plain PPO files
        return [*super()._excluded_save_params(), "env_factory", "_proc", "_conn", "_pending"]

    def _spawn(self) -> None:
        if self.env_factory is None:
            raise ValueError("PipelinedPPO needs env_factory to build the worker's env")
        ctx = mp.get_context("spawn")  # not fork: the parent's OpenMP threads do not survive a fork
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_worker, name="rollout", daemon=True,
                                 args=(child, self.env_factory, self._policy_spec(), self.n_steps, self.gamma,
                                       self.gae_lambda, self.seed, self.rollout_numba_threads))
        self._proc.start()
        child.close()

    def _policy_spec(self) -> tuple[type, dict]:
        """The policy's class and constructor arguments (its weights follow with each rollout)."""
        params = dict(self.policy._get_constructor_parameters())
        params["lr_schedule"] = _no_schedule
        return type(self.policy), params

    def _start(self) -> None:
        """Send the learner's weights (and the main env's mission options): the next rollout."""
        base = unwrap(self.env)
        options = base.episode_fields() if hasattr(base, "episode_fields") else None
        self._conn.send(({k: v.detach().clone() for k, v in self.policy.state_dict().items()}, options))
        self._pending = True

    def _receive(self, buffer: RolloutBuffer) -> None:
        """Wait for the running rollout and copy it into ``buffer``."""
        try:
            msg = self._conn.recv()
        except EOFError:
            raise RuntimeError("the rollout worker process exited") from None
        self._pending = False
        if "error" in msg:
            raise RuntimeError(f"the rollout worker failed: {msg['error']}")
        buffer.reset()
        for k, v in msg["buffer"].items():
            getattr(buffer, k)[...] = v
        buffer.pos, buffer.full = buffer.buffer_size, True
        self._update_info_buffer([{"episode": e} for e in msg["episodes"]])
        if isinstance(self.env, VecNormalize) and msg["stats"]:
            for k, v in msg["stats"].items():
                setattr(self.env, k, v)

    def collect_rollouts(self, env: VecEnv, callback: BaseCallback, rollout_buffer: RolloutBuffer,
                         n_rollout_steps: int) -> bool:
        """Hand the update the rollout collected during the previous update, then start the next.

        The first call collects R_0 with the initial policy (nothing to overlap with) and starts
        R_1 with it too; call k returns R_k and starts R_{k+1} with the policy update k-1 gave."""
        if n_rollout_steps != self.n_steps:
            raise ValueError(f"n_rollout_steps {n_rollout_steps} != n_steps {self.n_steps}")
        callback.on_rollout_start()
        if self._proc is None:
            self._spawn()
        if not self._pending:
            self._start()
        self._receive(rollout_buffer)
        self.num_timesteps += env.num_envs * n_rollout_steps
        callback.update_locals(locals())
        go = callback.on_step()  # validation, checkpoints, curriculum, budget: between rollouts
        if go and self.num_timesteps < self._total_timesteps:  # else learn() ends after this update
            self._start()
        callback.on_rollout_end()
        return go

    def close_worker(self) -> None:
        """Stop the worker (a rollout still running is finished and discarded)."""
        if self._proc is None:
            return
        try:
            if self._pending:
                self._conn.recv()
            self._conn.send(None)
        except (BrokenPipeError, EOFError, OSError):
            pass
        self._proc.join(timeout=30)
        if self._proc.is_alive():
            self._proc.terminate()
        self._conn.close()
        self._proc = self._conn = None
        self._pending = False

    def learn(self, *args: Any, **kwargs: Any) -> PipelinedPPO:
        try:
            return super().learn(*args, **kwargs)
        finally:
            self.close_worker()
