"""The trainer's callbacks, one job each, combined the SB3 way (``CallbackList``).

* :class:`Timing`: the split of the training wall time into collecting rollouts, updating and
  validating;
* :class:`StdCap`: PPO's action std capped after every update (``wpmpc.max_action_std``);
* :class:`UpdateThreads`: the update's torch threads, capped to the free cores when asked
  (``wpmpc.adapt_torch_threads``);
* :class:`Curriculum`: the mission options by env steps (``wpmpc.curriculum``);
* :class:`Validation`: the periodic validation on the validation missions, ``progress.csv``, and
  the best policy kept with its normalization;
* :class:`Checkpoints`: periodic checkpoints with their normalization;
* :class:`Budget`: the wall-clock budget.

:func:`training_callbacks` builds them for a ``Trainer`` (``experiments.training.train``) in the order in
which SB3 calls them: at each step validation, then the checkpoint, then the budget, as the one
callback they replace did. A resumed run (``Trainer.resume``) starts them where the interrupted
run left off.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from wpmpc_gym.sb3 import unwrap

PROGRESS_COLUMNS = ["env_steps", "wall_min", "success", "collided", "all_waypoints", "return",
                    "curriculum_stage", "checkpoint", "policy_std"]


class Timing(BaseCallback):
    """Wall time by part: ``times`` = {rollout, update, validation} (s). ``t0``: the training's
    start (a resumed run's moved back by the wall time already spent)."""

    def __init__(self, t0: float):
        super().__init__()
        self.t0 = t0
        self.times = {"rollout": 0.0, "update": 0.0, "validation": 0.0}
        self._mark = time.perf_counter()

    def restart(self) -> None:
        """What follows is counted from now (after a validation, which counts itself)."""
        self._mark = time.perf_counter()

    def _on_training_start(self) -> None:
        self.restart()

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        self.times["update"] += now - self._mark
        self._mark = now

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        self.times["rollout"] += now - self._mark
        self._mark = now

    def _on_step(self) -> bool:
        return True


class StdCap(BaseCallback):
    """After every update, PPO's log std clamped to ``log_std_max`` (the entropy bonus alone
    keeps raising it)."""

    def __init__(self, log_std_max: float):
        super().__init__()
        self.log_std_max = log_std_max

    def _on_rollout_start(self) -> None:
        import torch

        log_std: Any = self.model.policy.log_std
        with torch.no_grad():
            log_std.clamp_(max=self.log_std_max)

    def _on_step(self) -> bool:
        return True


class UpdateThreads(BaseCallback):
    """Before each update: torch's threads, at most ``threads`` and, with ``free_cores``
    (``wpmpc_gym.threads.FreeCores``), at most the cores other processes left free during the
    rollout; ``counts`` records how many updates ran on each count."""

    def __init__(self, threads: int, free_cores: Any = None):
        super().__init__()
        self.threads, self.free_cores = threads, free_cores
        self.counts: dict[int, int] = {}

    def _on_rollout_end(self) -> None:
        import torch

        n = self.threads
        if self.free_cores is not None:
            n = max(1, min(n, int(self.free_cores.free() + 0.5)))
        self.counts[n] = self.counts.get(n, 0) + 1
        torch.set_num_threads(n)

    def _on_step(self) -> bool:
        return True


class Curriculum(BaseCallback):
    """Stage k's episode fields (``mission_options`` and/or ``course_difficulty``) hold until
    ``until_steps`` env steps; after the last stage the env's own (``final``: its values of
    every field a stage sets). The stage is brought up to date at the start and by
    :meth:`update` (called at each validation and checkpoint)."""

    def __init__(self, stages: list[dict], final: dict):
        super().__init__()
        self.stages = [(float(st["until_steps"]), {k: v for k, v in st.items() if k != "until_steps"})
                       for st in stages]
        keys = {k for _, fields in self.stages for k in fields}
        self.final = {k: v for k, v in final.items() if k in keys}
        self.stage = -1

    def update(self) -> None:
        stage = next((k for k, (until, _) in enumerate(self.stages) if self.num_timesteps < until),
                     len(self.stages))
        if stage != self.stage and self.stages:
            self.stage = stage
            fields = self.stages[stage][1] if stage < len(self.stages) else self.final
            unwrap(self.training_env).set_episode_fields(**fields)

    def _on_training_start(self) -> None:
        self.update()

    def _on_step(self) -> bool:
        return True


def save_policy(model: Any, training_env: Any, out: Path, prefix: str) -> None:
    """``<prefix>_model.zip`` (``model.zip`` without a prefix) and, under VecNormalize, its
    ``<prefix>_vecnormalize.pkl``."""
    from stable_baselines3.common.vec_env import VecNormalize

    model.save(out / ("model.zip" if not prefix else f"{prefix}_model.zip"))
    if isinstance(training_env, VecNormalize):
        training_env.save(str(out / ("vecnormalize.pkl" if not prefix else f"{prefix}_vecnormalize.pkl")))


class Validation(BaseCallback):
    """Every ``eval_freq`` env steps (the first at the first step): the policy on the validation
    missions, a row of ``progress.csv``, the best kept as ``model.zip`` (ties: the later one);
    ``hook(env_steps, result)`` after each periodic one (the tuner's pruning)."""

    def __init__(self, trainer: Any, timing: Timing, curriculum: Curriculum, eval_freq: int,
                 validate: Any, resume: dict | None):
        super().__init__()
        self.tr, self.timing, self.curriculum, self.eval_freq = trainer, timing, curriculum, eval_freq
        self.validate = validate
        self.next_eval = 0
        self.best, self.best_steps, self.first_97 = -1.0, 0, None
        self.csv_path = trainer.out / "progress.csv"
        if resume is not None:  # where the interrupted run left off; progress.csv goes on
            self.best, self.best_steps, self.first_97 = float(resume["best"]), int(resume["best_at_steps"]), \
                resume["first_97"]
            self.next_eval = int(resume["next_eval"])
            return
        with open(self.csv_path, "w", newline="") as fh:
            csv.writer(fh).writerow(PROGRESS_COLUMNS)

    def evaluate_and_keep(self, model: Any, final: bool = False) -> dict:
        from .train import _policy_std

        t = time.perf_counter()
        res = self.validate(model, self.training_env)
        self.timing.times["validation"] += time.perf_counter() - t
        wall = (time.perf_counter() - self.timing.t0) / 60.0
        with open(self.csv_path, "a", newline="") as fh:
            csv.writer(fh).writerow([self.num_timesteps, f"{wall:.2f}", res["success"],
                                     res["collided"], res["all_waypoints"], f"{res['return']:.2f}",
                                     self.curriculum.stage, "last" if final else "", _policy_std(model)])
        print(f"[{self.tr.algorithm} seed {self.tr.seed}] {self.num_timesteps:>10d} steps {wall:6.1f} min  "
              f"validation success {res['success']:.3f} collided {res['collided']:.3f} "
              f"return {res['return']:.1f}"
              + (f" filter changed {100 * res['changed']:.2f} % of steps" if "changed" in res else ""),
              flush=True)
        if self.first_97 is None and res["success"] >= 0.97:
            self.first_97 = {"env_steps": int(self.num_timesteps), "wall_min": round(wall, 2)}
        if res["success"] >= self.best:
            self.best, self.best_steps = res["success"], self.num_timesteps
            save_policy(model, self.training_env, self.tr.out, "")
        if final:
            save_policy(model, self.training_env, self.tr.out, "last")
        self.timing.restart()  # validation is not counted as rollout or update time
        if not final and self.tr.on_validation is not None:
            self.tr.on_validation(int(self.num_timesteps), res)
        return res

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_eval:
            self.next_eval += self.eval_freq
            self.curriculum.update()
            self.evaluate_and_keep(self.model)
        return True


class Checkpoints(BaseCallback):
    """Every ``freq`` env steps: ``checkpoints/<steps>_steps_model.zip`` with its normalization."""

    def __init__(self, out: Path, freq: int, curriculum: Curriculum, resume: dict | None):
        super().__init__()
        self.out, self.freq, self.curriculum = out, freq, curriculum
        self.next_ckpt = int(resume["next_ckpt"]) if resume is not None else freq

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_ckpt:
            self.next_ckpt += self.freq
            self.curriculum.update()
            ck = self.out / "checkpoints"
            ck.mkdir(exist_ok=True)
            save_policy(self.model, self.training_env, ck, f"{self.num_timesteps}_steps")
        return True


class Budget(BaseCallback):
    """Stop once the wall time since ``timing.t0`` reaches ``seconds``."""

    def __init__(self, timing: Timing, seconds: float):
        super().__init__()
        self.timing, self.seconds = timing, seconds

    def _on_step(self) -> bool:
        return time.perf_counter() - self.timing.t0 < self.seconds


class TrainingCallbacks:
    """The trainer's callbacks and what the trainer reads of them after ``learn``."""

    def __init__(self, trainer: Any, validate: Any):
        ours, resume = trainer.ours, trainer.resume
        t0 = time.perf_counter() - (float(resume["wall_time_s"]) if resume is not None else 0.0)
        self.timing = Timing(t0)
        self.threads = UpdateThreads(trainer.torch_threads, trainer.free_cores)
        self.curriculum = Curriculum(list(ours.curriculum), trainer.episode_fields)
        self.validation = Validation(trainer, self.timing, self.curriculum,
                                     int(float(ours.eval_freq_steps)), validate, resume)
        self.checkpoints = Checkpoints(trainer.out, int(float(ours.checkpoint_freq_steps)),
                                       self.curriculum, resume)
        cap = [StdCap(trainer.log_std_max)] if trainer.log_std_max is not None else []
        from .filtered import StoreFilteredActions, TrainingCollisions

        self.collisions = TrainingCollisions()
        # the applied action into the rollout first: the other callbacks see the stored one
        store = [StoreFilteredActions()] if ours.safety_filter is not None else []
        self.list = CallbackList([*store, self.timing, *cap, self.threads, self.curriculum, self.validation,
                                  self.checkpoints, self.collisions, Budget(self.timing, trainer.budget_s)])

    def split(self) -> dict:
        return dict(self.timing.times)

    def evaluate_and_keep(self, model: Any, final: bool = False) -> dict:
        return self.validation.evaluate_and_keep(model, final)

    def save(self, model: Any, prefix: str) -> None:
        save_policy(model, self.validation.training_env, self.validation.tr.out, prefix)

    @property
    def best(self) -> float:
        return self.validation.best

    @property
    def best_steps(self) -> int:
        return int(self.validation.best_steps)

    @property
    def first_97(self) -> dict | None:
        return self.validation.first_97

    @property
    def next_eval(self) -> int:
        return int(self.validation.next_eval)

    @property
    def next_ckpt(self) -> int:
        return int(self.checkpoints.next_ckpt)


def training_callbacks(trainer: Any, validate: Any) -> TrainingCallbacks:
    """The callbacks of one training run (``validate(model, training_env)`` -> result dict)."""
    return TrainingCallbacks(trainer, validate)
