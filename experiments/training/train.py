"""Train the learned comparators (PPO, SAC) in one command, from an RL Zoo hyperparameter file.

    python -m experiments.train --config configs/ppo/ppo.yaml --seeds 0            # -> runs/ppo/seed0/
    python -m experiments.train --config configs/sac/sac.yaml --seeds 0 1 2         # -> runs/sac/seed*/
    python -m experiments.train --config configs/ppo/ppo.yaml --seeds 0 1 2 --ray   # one Ray task per seed
    python -m experiments.train --config configs/ppo/ppo.yaml --seeds 0 --budget-min 1 --out /tmp/smoke

The file loads unchanged in RL Zoo (``python -m rl_zoo3.train --algo ppo --env WaypointQuad-v0
--gym-packages wpmpc_gym -conf configs/ppo/ppo.yaml``): its ``WaypointQuad-v0`` section holds the
algorithm's hyperparameters (``lin_<v>`` schedules included), ``normalize`` (VecNormalize's
arguments) and the training env (``env_kwargs``); the ``wpmpc`` section, which RL Zoo ignores,
holds what this command adds: the algorithm, a curriculum by env steps, the wall-clock budget and
the validation missions.

A run folder that already holds a run (the shipped ``results/ppo/seed*`` included) is never
written into: the command refuses before any work unless ``--overwrite`` is given. Bad input
(config fields, seeds, budgets, output folders) is one line naming the field, exit status 2.

Each seed writes its own run folder ``<out>/seed<k>/``: ``model.zip`` (the policy with the best
validation success, ``PPO.load``/``SAC.load``-able) with ``vecnormalize.pkl``; ``last_model.zip``
with ``last_vecnormalize.pkl`` (the policy at the end); ``run.yaml`` (algorithm, config, seed, env
conventions and observation layout, steps, wall time and its split between rollouts, updates and
validation, machine, throughput, best and last validation); ``progress.csv`` (validation success
against env steps and wall minutes, and PPO's action std); ``learning_curve.png``; checkpoints with their
normalization; optionally TensorBoard logs.

Training runs through the batched SB3 VecEnv (``wpmpc_gym.sb3``) with VecMonitor and
VecNormalize. Every ``eval_freq_steps`` the policy flies the validation missions (seeds
``validation_seeds``, disjoint from every evaluation range, ``experiments.evaluation.seeds``) under the
evaluation rules (no termination on collision, no early end after the last waypoint): selection
never sees held-out missions.
"""

from __future__ import annotations

import argparse
import csv
import functools
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wpmpc_gym.config import ConfigError, load_mapping_file
from wpmpc_gym.files import FileFormatError, load_yaml_file
from wpmpc_gym.sb3 import unwrap

from .. import resolve_path
from ..evaluation.cli import interruptible
from .callbacks import training_callbacks
from .fingerprint import FINGERPRINTS, run_fingerprints
from .options import TrainingOptions
from .options import number as _number

ENV_ID = "WaypointQuad-v0"
#: Algorithm keyword arguments each SB3 algorithm accepts from the hyperparameter section.
ALGO_KEYS = {
    "PPO": ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda",
            "clip_range", "clip_range_vf", "ent_coef", "vf_coef", "max_grad_norm", "target_kl"),
    "SAC": ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma",
            "train_freq", "gradient_steps", "ent_coef", "target_update_interval", "target_entropy",
            "use_sde", "sde_sample_freq", "use_sde_at_warmup",
            "n_steps"),  # SAC's n-step returns (SB3's NStepReplayBuffer), not PPO's rollout length
}
#: Keys RL Zoo reads itself (not algorithm arguments).
ZOO_KEYS = ("policy", "n_envs", "n_timesteps", "normalize", "env_kwargs", "policy_kwargs")
#: Numbers that may be written as RL Zoo's linear schedule "lin_<initial value>".
SCHEDULE_KEYS = ("learning_rate", "clip_range")
#: Seeds of the training envs' generators: far from the evaluation seed ranges.
TRAIN_SEED_BASE = 10_000_000


def linear_schedule(initial: float) -> Any:
    """RL Zoo's ``lin_<v>``: v times the progress remaining (1 at the start, 0 at the end)."""
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial
    return schedule


def algorithm_kwargs(zoo: dict, algorithm: str) -> dict:
    """The SB3 keyword arguments of the hyperparameter section (schedules built, numbers cast)."""
    kwargs: dict[str, Any] = {}
    for k in ALGO_KEYS[algorithm]:
        if k not in zoo:
            continue
        v = zoo[k]
        if k in SCHEDULE_KEYS and isinstance(v, str) and v.startswith("lin_"):
            v = linear_schedule(float(v[4:]))
        elif k == "train_freq" and isinstance(v, list):
            v = tuple(v)
        elif isinstance(v, str) and not (k in ("ent_coef", "target_entropy") and v.startswith("auto")):
            v = float(v)
        kwargs[k] = v
    return kwargs


def normalize_kwargs(zoo: dict) -> dict | None:
    """VecNormalize's keyword arguments from RL Zoo's ``normalize`` (bool or mapping), or None."""
    norm = zoo.get("normalize", False)
    if norm is False:
        return None
    return {} if norm is True else dict(norm)


def load_config(path: str | Path) -> tuple[dict, TrainingOptions, Path]:
    """(hyperparameter section, wpmpc section, resolved path), validated.

    The file is an RL Zoo hyperparameter file (``python -m rl_zoo3.train -conf <file>`` reads
    it unchanged: its ``WaypointQuad-v0`` section, with the training env in ``env_kwargs``)
    plus a ``wpmpc`` section RL Zoo ignores (algorithm, curriculum, budget, validation)."""
    p = resolve_path(path, "ppo")
    data = load_mapping_file(p, "training config")
    if ENV_ID not in data:
        raise ConfigError(f"training config {str(p)!r} needs a {ENV_ID!r} section (RL Zoo format)")
    zoo, ours = data[ENV_ID], data.get("wpmpc", {})
    where = f"training config {str(p)!r}"
    if not isinstance(zoo, dict) or not isinstance(ours, dict):
        raise ConfigError(f"{where}: the {ENV_ID!r} and 'wpmpc' sections must be mappings")
    opts = TrainingOptions.from_dict(ours, where)  # the package's schema loader (build_section)
    algorithm = opts.algorithm
    bad = sorted(set(zoo) - set(ZOO_KEYS) - set(ALGO_KEYS[algorithm]))
    if bad or set(data) - {ENV_ID, "wpmpc"}:
        raise ConfigError(f"{where}: unknown key(s) {bad + sorted(set(data) - {ENV_ID, 'wpmpc'})} "
                          f"(a {algorithm} section takes {sorted(ZOO_KEYS + ALGO_KEYS[algorithm])})")
    _check_zoo(zoo, where)
    env_kwargs = zoo.get("env_kwargs", {})
    if not isinstance(env_kwargs, dict):
        raise ConfigError(f"{where}: {ENV_ID}.env_kwargs must be a mapping of env fields")
    try:  # the training env, validated like any env config (names the field)
        from wpmpc_gym.config import env_config

        base = env_kwargs.get("config")
        cfg = env_config(base, **{k: v for k, v in env_kwargs.items() if k != "config"})
        for st in opts.curriculum:
            cfg.replace(**{k: v for k, v in st.items() if k != "until_steps"})
    except ConfigError as exc:
        raise ConfigError(f"{where}, section {ENV_ID}.env_kwargs or wpmpc.curriculum: {exc}") from exc
    return zoo, opts, p


def _check_zoo(zoo: dict, where: str) -> None:
    """The RL Zoo section's values (RL Zoo's format, read by RL Zoo itself: not a config
    dataclass of the package, so checked here key by key)."""
    if zoo.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ConfigError(f"{where}: policy must be MlpPolicy, got {zoo['policy']!r}")
    for k in ("n_envs", "n_steps", "batch_size", "n_epochs", "buffer_size", "learning_starts",
              "gradient_steps"):
        v = zoo.get(k, 1)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1 and not (k == "learning_starts" and v == 0):
            raise ConfigError(f"{where}: {ENV_ID}.{k} must be an int >= 1, got {v!r}")
    for k in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef",
              "max_grad_norm", "n_timesteps", "target_kl", "tau"):
        if k in zoo:
            v = zoo[k]
            if k in SCHEDULE_KEYS and isinstance(v, str) and v.startswith("lin_"):
                v = v[4:]
            if k == "ent_coef" and isinstance(v, str) and v.startswith("auto"):
                continue
            _number(v, f"{where}: {ENV_ID}.{k}")
    if not isinstance(zoo.get("normalize", False), (bool, dict)):
        raise ConfigError(f"{where}: {ENV_ID}.normalize must be true/false or a mapping of "
                          f"VecNormalize arguments, got {zoo['normalize']!r}")


class Trainer:
    """One seed's run: envs, model, callbacks, outputs."""

    def __init__(self, zoo: dict, ours: TrainingOptions, cfg_path: Path, seed: int, out: Path,
                 budget_min: float | None, total_steps: int | None,
                 on_validation: Any = None, resume: bool = False):
        self.zoo, self.ours, self.seed, self.out = zoo, ours, seed, out
        #: continue the interrupted run in ``out`` (its run.yaml's ``interrupted`` record)
        self.resume: dict | None = read_interrupted(out) if resume else None
        #: called as on_validation(env_steps, result) after each periodic validation (the tuner's
        #: pruning hook; it may raise to stop the run)
        self.on_validation = on_validation
        self.cfg_path = cfg_path
        self.algorithm = ours.algorithm
        #: torch threads of the network updates (the rollout's physics uses numba's own)
        self.torch_threads = int(ours.torch_threads)
        #: cap the update's torch threads before each update to the cores other processes left
        #: free during the rollout (wpmpc_gym.threads.FreeCores): beside another job, a team of
        #: torch threads larger than the free cores waits on a thread with no core
        self.free_cores = None
        if ours.adapt_torch_threads:
            from wpmpc_gym.threads import FreeCores

            self.free_cores = FreeCores()

        env_kwargs = dict(zoo.get("env_kwargs", {}))
        self.base = env_kwargs.pop("config", None)
        self.budget_s = 60.0 * (budget_min if budget_min is not None
                                else float(ours.wall_clock_budget_min))
        self.total = int(total_steps if total_steps is not None else float(zoo.get("n_timesteps", 1e7)))
        self.env_overrides = env_kwargs
        from wpmpc_gym.config import env_config
        from wpmpc_gym.sb3 import EPISODE_FIELDS

        own = env_config(self.base, **env_kwargs)
        #: the training env's own episode fields (what a curriculum returns to after its stages)
        self.episode_fields = {k: getattr(own, k) for k in EPISODE_FIELDS}
        #: an asymmetric critic: the training and validation envs append f_d, which only the
        #: value network reads (experiments.training.policies.PrivilegedCriticPolicy)
        self.privileged = ours.privileged_critic
        #: log of the cap on PPO's action std after each update (None: no cap)
        cap = ours.max_action_std
        self.log_std_max = None if cap is None else float(np.log(float(cap)))
        #: the run this one started from (``wpmpc.init_from``): its folder, steps and commit
        self.started_from: dict | None = None

    def make_env(self, n: int, **extra: Any):
        return _make_env(self.base, self.privileged, self.env_overrides, n, **extra)

    def validation_env(self, n: int, **extra: Any):
        """The validation env: the training env's, its return in the reward's own units (the
        reward's ``scale`` and ``termination_discount`` set to 1), so that validation returns
        compare between files (an off-policy file scales its reward)."""
        reward = {**dict(self.env_overrides.get("reward") or {}), "scale": 1.0, "termination_discount": 1.0}
        return self.make_env(n, reward=reward, **extra)

    def training_env(self) -> Any:
        """A picklable builder of the training env stack (a pipelined run's worker builds its own)."""
        rf = self.ours.replay_failures
        replay = {} if rf is None else {"replay_failures": float(rf["probability"]),
                                        **({"replay_capacity": rf["capacity"]} if "capacity" in rf else {})}
        return functools.partial(_training_env, self.base, self.privileged, self.env_overrides,
                                 int(self.zoo.get("n_envs", 64)), TRAIN_SEED_BASE * (self.seed + 1),
                                 normalize_kwargs(self.zoo), float(self.zoo.get("gamma", 0.99)),
                                 replay, self.ours.safety_filter, float(self.ours.filter_penalty or 0.0))

    def run(self) -> dict:
        """Train, holding the run folder's claim (a second run into it is refused)."""
        from wpmpc_gym.files import FileFormatError, claim_folder

        try:
            claim = claim_folder(self.out)
        except FileFormatError as exc:
            raise ConfigError(str(exc)) from None
        with claim:
            return self._train()

    def _train(self) -> dict:
        import stable_baselines3
        import torch

        torch.set_num_threads(self.torch_threads)
        self.out.mkdir(parents=True, exist_ok=True)
        n_envs = int(self.zoo.get("n_envs", 64))
        norm = normalize_kwargs(self.zoo)
        venv: Any = self.training_env()()
        kwargs = algorithm_kwargs(self.zoo, self.algorithm)
        tb = str(self.out / "tb") if self.ours.tensorboard else None
        algo: Any = getattr(stable_baselines3, self.algorithm)
        if self.ours.pipelined:  # rollouts in a worker process, beside the update
            from .pipelined import PipelinedPPO

            algo = PipelinedPPO
            kwargs["env_factory"] = self.training_env()
        from .policies import PrivilegedCriticPolicy

        policy: Any = PrivilegedCriticPolicy if self.privileged else "MlpPolicy"
        if self.resume is not None:
            if self.ours.pipelined:
                raise ConfigError("--resume does not support a pipelined run (wpmpc.pipelined)")
            model = self._resumed_model(algo, venv, tb)
        else:
            model = algo(policy, venv, seed=self.seed, device="cpu", verbose=0,
                         policy_kwargs=self.zoo.get("policy_kwargs"), tensorboard_log=tb, **kwargs)
            if self.ours.init_from is not None:
                self.started_from = start_from(model, venv, self.ours.init_from, self.algorithm,
                                               self.make_env(1).config)
        start, count = self.ours.validation_range()
        under = self.ours.safety_filter if self.ours.validate_filtered else None
        callback = training_callbacks(
            self, lambda m, env: validate_policy(m, env, self.validation_env, start, count, under))
        t0 = time.perf_counter() - (self.resume or {}).get("wall_time_s", 0.0)
        if self.algorithm == "PPO":
            # PPO collects whole rollouts of n_steps x n_envs: the total is rounded up to them,
            # so that the progress bar's total is what the run does
            rollout = int(self.zoo.get("n_steps", 2048)) * n_envs
            self.total = -(-self.total // rollout) * rollout
        try:
            model.learn(total_timesteps=self.total - int(model.num_timesteps), callback=callback.list,
                        progress_bar=sys.stderr.isatty(), reset_num_timesteps=self.resume is None)
        except KeyboardInterrupt:  # Ctrl-C: a resumable checkpoint, then the interrupt goes on
            self._keep_interrupted(model, callback, time.perf_counter() - t0, norm)
            raise
        wall = time.perf_counter() - t0
        split = callback.split()  # of the training wall time (the final validation comes after it)
        last = callback.evaluate_and_keep(model, final=True)  # the last policy, validated and saved
        meta = self._meta(model, callback, wall, norm, split)
        meta["last_validation_success"], meta["last_validation_collided"] = last["success"], last["collided"]
        batch = unwrap(venv)
        from .filtered import FilteredVecEnv

        layer = venv
        while layer is not None and not isinstance(layer, FilteredVecEnv):  # the filter's layer, if any
            layer = getattr(layer, "venv", None)
        if layer is not None:
            meta["safety_filter"] = {"steps": layer.steps, "interventions": layer.interventions}
        if batch.replay_failures > 0 and not self.ours.pipelined:  # a worker's counts stay there
            meta["failure_replay"] = {"replays": batch.replays, "failures_seen": batch.failures_seen}
        # fingerprints of the model files: loading checks them (agents.learned.check_fingerprints)
        meta[FINGERPRINTS] = run_fingerprints(self.out)
        (self.out / "run.yaml").write_text(yaml.dump(meta, Dumper=_PlainDumper, sort_keys=False))
        plot_learning_curve(self.out / "progress.csv", self.out / "learning_curve.png",
                            f"{self.algorithm} seed {self.seed}")
        venv.close()
        return meta

    def _meta(self, model: Any, callback: Any, wall: float, norm: Any, split: dict) -> dict:
        """run.yaml's record of the run (without its fingerprints); ``split``: the training wall
        time by part (rollout, update, validation), taken before the final validation."""
        import stable_baselines3
        import torch

        import wpmpc_gym
        from wpmpc_gym.observation import layout_id

        env_cfg = self.make_env(1).config
        steps = int(model.num_timesteps)
        meta = {
            "algorithm": self.algorithm, "library": f"stable-baselines3 {stable_baselines3.__version__}",
            "seed": self.seed,
            "config_file": os.path.relpath(self.cfg_path, Path(__file__).resolve().parents[2]),
            "hyperparameters": self.zoo, "wpmpc": self.ours.as_dict(),
            "env": {**self.env_overrides, **({"config": self.base} if self.base else {})},
            "observation_layout": layout_id(env_cfg.observation, env_cfg.observed_obstacles),
            "wpmpc_gym_version": wpmpc_gym.__version__, "commit": _commit(),
            "normalize": norm is not None,
            "env_steps": steps, "wall_time_s": round(wall, 1),
            "env_steps_per_s": round(steps / wall, 1),
            "time_split_s": {k: round(v, 1) for k, v in split.items()},
            "best_validation_success": callback.best, "best_at_steps": callback.best_steps,
            "last_validation_success": None, "last_validation_collided": None,
            "first_at_97_percent": callback.first_97,
            "training_episodes": callback.collisions.episodes,
            "training_episodes_collided": callback.collisions.collided,
            "validation_seeds": dict(zip(("start", "count"), self.ours.validation_range())),
            "train_seed_base": TRAIN_SEED_BASE * (self.seed + 1),
            "machine": {"platform": platform.platform(), "processor": platform.machine(),
                        "cpus": os.cpu_count(), "python": platform.python_version(),
                        "torch": str(torch.__version__), "torch_threads": self.torch_threads,
                        **({"updates_by_torch_threads": dict(sorted(callback.threads.counts.items()))}
                           if self.free_cores is not None else {})},
        }
        if self.resume is not None:
            meta["resumed_at_steps"] = self.resume["env_steps"]
        if self.started_from is not None:
            meta["started_from"] = self.started_from
        return meta

    def _keep_interrupted(self, model: Any, callback: Any, wall: float, norm: Any) -> None:
        """After Ctrl-C: the model and its normalization as ``interrupted_*`` files and a run.yaml
        that says so (``interrupted``: steps, wall time, the best validation so far, the command
        that resumes it); the run's best-so-far ``model.zip`` stays loadable as before."""
        callback.save(model, "interrupted")
        meta = self._meta(model, callback, wall, norm, callback.split())
        meta["interrupted"] = {
            "env_steps": int(model.num_timesteps), "wall_time_s": round(wall, 1),
            "best": callback.best, "best_at_steps": callback.best_steps, "first_97": callback.first_97,
            "next_eval": callback.next_eval, "next_ckpt": callback.next_ckpt,
            "model": "interrupted_model.zip",
            "vecnormalize": "interrupted_vecnormalize.pkl" if norm is not None else None,
            "resume": f"python -m experiments.train --config {meta['config_file']} --seeds {self.seed} "
                      f"--out {self.out.parent} --resume"}
        meta[FINGERPRINTS] = run_fingerprints(self.out)
        (self.out / "run.yaml").write_text(yaml.dump(meta, Dumper=_PlainDumper, sort_keys=False))
        print(f"[{self.algorithm} seed {self.seed}] interrupted at {model.num_timesteps} env steps: "
              f"checkpoint kept in {self.out}/ (resume: {meta['interrupted']['resume']})", file=sys.stderr)

    def _resumed_model(self, algo: Any, venv: Any, tb: str | None) -> Any:
        """The interrupted run's model on ``venv``, with its normalization statistics."""
        from agents.learned import check_fingerprints

        rec = self.resume or {}
        meta_path = self.out / "run.yaml"
        files = [self.out / rec["model"]] + ([self.out / rec["vecnormalize"]] if rec.get("vecnormalize") else [])
        check_fingerprints(read_run(meta_path), meta_path, files)  # before a pickle is read
        model = algo.load(str(files[0]), env=venv, device="cpu", tensorboard_log=tb)
        if rec.get("vecnormalize"):
            saved = read_normalization(files[1])
            venv.obs_rms, venv.ret_rms = saved.obs_rms, saved.ret_rms
        return model


def read_normalization(path: Path) -> Any:
    """A saved VecNormalize (``vecnormalize.pkl``), without its env: its statistics and
    ``normalize_obs``. Only for a file whose fingerprint was checked (a pickle runs code)."""
    import pickle

    with open(path, "rb") as fh:
        return pickle.load(fh)


def start_from(model: Any, venv: Any, folder: str, algorithm: str, env_cfg: Any) -> dict:
    """Load the chosen policy of the run in ``folder`` (``model.zip``, with ``vecnormalize.pkl``'s
    statistics) into the new ``model`` and its ``venv`` (``wpmpc.init_from``: fine-tuning). The
    run's files are checked against its fingerprints before a pickle is read; its algorithm,
    normalization, observation layout and network must be the new run's (ConfigError naming
    the difference). Returns run.yaml's record of where the run started."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.learned import check_fingerprints
    from wpmpc_gym.observation import layout_id

    src = Path(folder)
    if not src.is_absolute() and not src.exists():  # a path from the checkout's root
        src = Path(__file__).resolve().parents[2] / folder
    where = f"wpmpc.init_from {folder!r}"
    meta_path = src / "run.yaml"
    if not meta_path.is_file():
        raise ConfigError(f"{where}: {str(meta_path)!r} does not exist (not a run folder)")
    meta = read_run(meta_path)
    if meta.get("algorithm") != algorithm:
        raise ConfigError(f"{where} holds a {meta.get('algorithm')} run; this file trains {algorithm}")
    normalized = isinstance(venv, VecNormalize)
    if bool(meta.get("normalize")) != normalized:
        raise ConfigError(f"{where}: its run {'used' if meta.get('normalize') else 'did not use'} "
                          f"VecNormalize, this file {'does' if normalized else 'does not'}")
    layout = layout_id(env_cfg.observation, env_cfg.observed_obstacles)
    if meta.get("observation_layout") != layout:
        raise ConfigError(f"{where}: its observation layout {meta.get('observation_layout')!r} is not "
                          f"this run's {layout!r}")
    files = [src / "model.zip"] + ([src / "vecnormalize.pkl"] if normalized else [])
    check_fingerprints(meta, meta_path, files)
    loaded = type(model).load(str(files[0]), device="cpu")
    try:
        model.policy.load_state_dict(loaded.policy.state_dict())
    except RuntimeError as exc:
        raise ConfigError(f"{where}: its network is not this file's policy_kwargs "
                          f"({str(exc).splitlines()[0]})") from None
    if normalized:
        saved = read_normalization(files[1])
        venv.obs_rms, venv.ret_rms = saved.obs_rms, saved.ret_rms
    return {"run": folder, "env_steps": int(meta["env_steps"]), "commit": meta.get("commit")}


def _make_env(base: str | None, privileged: bool, overrides: dict, n: int, **extra: Any) -> Any:
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    return WaypointQuadSB3VecEnv(n, config=base, privileged=privileged, **{**overrides, **extra})


def _training_env(base: str | None, privileged: bool, overrides: dict, n_envs: int, seed: int,
                  norm: dict | None, gamma: float, replay: dict | None = None,
                  safety_filter: dict | None = None, filter_penalty: float = 0.0) -> Any:
    """The training env: the batched env (``replay``: its failure-replay arguments), seeded,
    under the safety filter (if asked: ``experiments.training.filtered``), VecMonitor and (if
    asked) VecNormalize."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    # the collision flag in each step's info: the training collisions (callbacks.TrainingCollisions)
    extra = {**(replay or {}), "info_keys": ("inside_obstacle",)}
    if safety_filter is not None:
        from .filtered import FilteredVecEnv

        inner: Any = FilteredVecEnv(_make_env(base, privileged, {**overrides, "append_paper_observation": True},
                                              n_envs, **extra), safety_filter, filter_penalty)
    else:
        inner = _make_env(base, privileged, overrides, n_envs, **extra)
    venv: Any = VecMonitor(inner)
    venv.seed(seed)
    if norm is not None:
        venv = VecNormalize(venv, gamma=gamma, **norm)
    return venv


class _PlainDumper(yaml.SafeDumper):
    """SafeDumper that writes a mapping shared by two keys (the env of the hyperparameters and of
    the run) twice instead of as a YAML anchor and alias (``&id001`` / ``*id001``)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _commit() -> str | None:
    """The git commit of the code that trained (None outside a checkout)."""
    import subprocess

    try:
        r = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "HEAD"],
                           capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


#: The validation missions when a file's ``wpmpc`` section names none (disjoint from every
#: evaluation range, ``experiments.evaluation.seeds``).
def validation_range(ours: TrainingOptions) -> tuple[int, int]:
    """(first seed, count) of the validation missions of a file's ``wpmpc`` section."""
    return ours.validation_range()


def validate_policy(model: Any, venv_norm: Any, make_env: Any, start: int, count: int,
                    safety_filter: dict | None = None) -> dict:
    """Fly the validation missions (seed start + i in sub-env i), first episode of each, under
    the evaluation rules (no termination on collision, no early end after the last waypoint);
    returns success rate (the evaluation's test, ``report.success``), collision rate and mean
    return (and, under ``safety_filter``, ``changed``: the share of steps it changed). Its own
    loop rather than the evaluation runner's: it runs on the training VecNormalize as it is at
    that moment, and reports the return the runner does not compute. ``safety_filter`` (the
    filter's options): the policy flies under ``agents.SafetyFilter`` (``wpmpc.validate_filtered``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    extra = {} if safety_filter is None else {"append_paper_observation": True}
    env = make_env(count, terminate_on_collision=False, hold_time_s=None,
                   info_keys=("waypoints_reached", "inside_obstacle", "last_waypoint_reached"), **extra)
    filt = None
    if safety_filter is not None:
        from agents.safety_filter import SafetyFilter

        from .filtered import _Given

        given = _Given()
        filt = SafetyFilter.for_env(given, env, filter=safety_filter)
        starts = np.ones(count, dtype=bool)
        changed = steps = 0
    env.seed(start)
    obs = env.reset()
    n_wp = np.array([len(m.waypoints) for m in env.missions()])
    done = np.zeros(count, dtype=bool)
    collided = np.zeros(count, dtype=bool)
    reached = np.zeros(count, dtype=np.int64)
    ret = np.zeros(count)
    while not done.all():
        o = obs if filt is None else obs[:, :filt.policy_dim]
        o = venv_norm.normalize_obs(o) if isinstance(venv_norm, VecNormalize) else o
        act, _ = model.predict(o, deterministic=True)
        if filt is not None:
            given.actions = np.asarray(act, dtype=np.float64).reshape(count, 3)
            act, _ = filt.predict(obs, episode_start=starts)
            changed += int(filt.last_intervened[~done].sum())
            steps += int((~done).sum())
            act = np.asarray(act).astype(env.action_space.dtype)
        obs, r, d, infos = env.step(act)
        if filt is not None:
            starts = np.asarray(d, dtype=bool).copy()
        live = ~done
        ret[live] += r[live]
        for i in np.nonzero(live)[0]:
            collided[i] |= bool(infos[i]["inside_obstacle"])
            reached[i] = infos[i]["waypoints_reached"]
        done |= d
    env.close()
    from ..evaluation.report import success as mission_success  # the evaluation's success test, per mission

    success = np.array([mission_success({"waypoints_reached": int(r), "n_waypoints": int(q),
                                         "collision": bool(c)}) for r, q, c in zip(reached, n_wp, collided)])
    out = {"success": float(success.mean()), "collided": float(collided.mean()),
           "all_waypoints": float((reached >= n_wp).mean()), "return": float(ret.mean())}
    if filt is not None:
        out["changed"] = changed / max(steps, 1)
    return out


def _policy_std(model: Any) -> str:
    """Mean over action dimensions of PPO's state-independent Gaussian std, in normalized action
    units (the action box is [-1, 1]; SB3 clips samples to it): a std far above 1 means the
    training policy's actions are mostly clipped to the box's corners. Blank for SAC, whose std
    depends on the state."""
    log_std = getattr(model.policy, "log_std", None)
    if log_std is None:
        return ""
    return f"{float(log_std.detach().exp().mean()):.3f}"


def plot_learning_curve(progress_csv: Path, png: Path, title: str) -> None:
    """Validation success rate and return against env steps and wall minutes (and PPO's action
    std against env steps)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = list(csv.DictReader(open(progress_csv)))
    if not rows:
        return
    steps = np.array([float(r["env_steps"]) for r in rows]) / 1e6
    wall = np.array([float(r["wall_min"]) for r in rows])
    succ = np.array([float(r["success"]) for r in rows]) * 100
    coll = np.array([float(r["collided"]) for r in rows]) * 100
    ret = np.array([float(r["return"]) for r in rows])
    fig = Figure(figsize=(10, 3.6), dpi=100)
    FigureCanvasAgg(fig)
    a1, a2, a3 = fig.subplots(1, 3)
    a1.plot(steps, succ, "b.-", label="success")
    a1.plot(steps, coll, "r.-", label="collided")
    a1.set_xlabel("env steps [M]")
    a1.set_ylabel("validation missions [%]")
    a1.legend()
    a2.plot(wall, succ, "b.-")
    a2.set_xlabel("wall time [min]")
    a2.set_ylabel("validation success [%]")
    a3.plot(steps, ret, "k.-")
    a3.set_xlabel("env steps [M]")
    a3.set_ylabel("validation return")
    std = [r.get("policy_std") or "" for r in rows]
    if all(std):  # PPO runs (earlier runs have no such column)
        a4 = a3.twinx()
        a4.plot(steps, [float(x) for x in std], "g.-")
        a4.set_ylabel("action std (normalized units)", color="g")
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png)


def train_seed(config: str, seed: int, out: str, budget_min: float | None = None,
               total_steps: int | None = None, torch_threads: int | None = None,
               resume: bool = False) -> dict:
    """One seed's run (also the Ray task); ``resume``: continue the interrupted run in ``out``."""
    zoo, ours, path = load_config(config)
    if torch_threads is not None:
        ours = ours.replace(torch_threads=torch_threads)
    return Trainer(zoo, ours, path, seed, Path(out), budget_min, total_steps, resume=resume).run()


def read_interrupted(out: Path) -> dict:
    """The ``interrupted`` record of the run in ``out`` (ConfigError if there is none)."""
    meta_path = out / "run.yaml"
    if not meta_path.is_file():
        raise ConfigError(f"--resume: {str(meta_path)!r} does not exist (no run to resume there)")
    rec = read_run(meta_path).get("interrupted")
    if not isinstance(rec, dict):
        raise ConfigError(f"--resume: the run in {str(out)!r} was not interrupted (its run.yaml has no "
                          "'interrupted' record): nothing to resume")
    return rec


def choose(runs: Path) -> str:
    """Pick, among ``runs/seed*/``, the run with the best validation success (ties: the lower
    seed) and write ``runs/CHOSEN``; selection sees validation missions only, never held-out ones."""
    if not runs.is_dir():
        raise ConfigError(f"--out {str(runs)!r} is not a folder of runs")
    metas = {}
    for p in runs.glob("seed*/run.yaml"):
        meta = read_run(p)
        if "interrupted" in meta:  # not finished: resume it first (--resume)
            continue
        metas[int(p.parent.name[4:])] = meta
    if not metas:
        raise ConfigError(f"no finished runs (seed*/run.yaml) in {str(runs)!r}")
    best = max(sorted(metas), key=lambda k: metas[k]["best_validation_success"])
    lines = [f"{best}", "", "chosen by `python -m experiments.train --choose`: best validation success "
             f"(seeds {metas[best]['validation_seeds']}), ties to the lower seed", ""]
    lines += [f"seed {k}: best validation success {m['best_validation_success']:.3f} at "
              f"{m['best_at_steps']} steps, last {m.get('last_validation_success', float('nan')):.3f}, "
              f"{m['env_steps']} steps in {m['wall_time_s'] / 60:.1f} min"
              for k, m in sorted(metas.items())]
    (runs / "CHOSEN").write_text("\n".join(lines) + "\n")
    return "\n".join(lines)


RUN_FILES = ("run.yaml", "model.zip", "last_model.zip", "progress.csv")


def check_outputs(out: Path, seeds: list[int], overwrite: bool) -> None:
    """Refuse, before any work, run folders that hold a run (unless ``overwrite``), and output
    places that are files or cannot be written."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a file, not a folder")
    for q in (out, *out.parents):  # named before any work (mkdir would say "File exists")
        if q.is_symlink() and not q.exists():
            raise ConfigError(f"--out {str(out)!r}: {str(q)!r} is a symbolic link to {os.readlink(q)!r}, "
                              "which does not exist")
    for s in seeds:
        d = out / f"seed{s}"
        held = [f for f in RUN_FILES if (d / f).exists()]
        if held and not overwrite:
            raise ConfigError(f"{str(d)!r} already holds a run ({', '.join(held)}): choose another "
                              "--out or pass --overwrite")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not os.access(probe, os.W_OK):
        raise ConfigError(f"--out {str(out)!r}: {str(probe)!r} is not writable")


def read_run(path: Path) -> dict:
    """A run's ``run.yaml``, checked: a mapping with the keys selection needs (names the file)."""
    try:
        meta = load_yaml_file(path)
    except FileFormatError as exc:
        raise ConfigError(f"run file {exc}") from None
    need = ("best_validation_success", "best_at_steps", "env_steps", "wall_time_s", "validation_seeds")
    if not isinstance(meta, dict) or any(k not in meta for k in need):
        raise ConfigError(f"run file {str(path)!r} must be a mapping with {list(need)}")
    return meta


@interruptible("wpmpc-train")
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wpmpc-train", description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="configs/ppo/ppo.yaml", help="training config (RL Zoo format)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (ints >= 0)")
    ap.add_argument("--out", default=None,
                    help="folder of the run folders seed<k>/ (default runs/<algorithm>, e.g. runs/ppo)")
    ap.add_argument("--overwrite", action="store_true", help="write into run folders that hold a run")
    ap.add_argument("--budget-min", type=float, default=None, help="wall-clock budget per seed (> 0)")
    ap.add_argument("--steps", type=int, default=None, help="env steps per seed (upper bound, >= 1)")
    ap.add_argument("--torch-threads", type=int, default=None, help="override the config's torch_threads")
    ap.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                    help="one Ray task per seed (no address: a local instance)")
    ap.add_argument("--resume", action="store_true",
                    help="continue the interrupted runs of --seeds in --out (from their interrupted_* checkpoint)")
    ap.add_argument("--choose", action="store_true",
                    help="only pick the run with the best validation success in --out (writes CHOSEN)")
    args = ap.parse_args(argv)
    if args.out is None:
        try:
            _, ours, _ = load_config(args.config)
        except ConfigError as exc:
            ap.error(str(exc))
        args.out = f"runs/{ours.algorithm.lower()}"
    if args.choose:
        try:
            print(choose(Path(args.out)))
        except ConfigError as exc:
            ap.error(str(exc))
        return 0
    if any(s < 0 for s in args.seeds) or len(set(args.seeds)) != len(args.seeds):
        ap.error(f"--seeds must be distinct ints >= 0, got {args.seeds}")
    if args.budget_min is not None and not args.budget_min > 0:
        ap.error(f"--budget-min must be > 0 minutes, got {args.budget_min}")
    if args.steps is not None and args.steps < 1:
        ap.error(f"--steps must be >= 1, got {args.steps}")
    if args.torch_threads is not None and args.torch_threads < 1:
        ap.error(f"--torch-threads must be >= 1, got {args.torch_threads}")
    try:
        load_config(args.config)
        if args.resume:
            if args.ray is not None:
                raise ConfigError("--resume runs the seeds one after the other (without --ray)")
            for s in args.seeds:
                read_interrupted(Path(args.out) / f"seed{s}")
        else:
            check_outputs(Path(args.out), args.seeds, args.overwrite)
    except ConfigError as exc:
        ap.error(str(exc))

    outs = {s: str(Path(args.out).resolve() / f"seed{s}") for s in args.seeds}  # Ray workers: absolute
    if args.ray is None:
        for s in args.seeds:
            meta = train_seed(args.config, s, outs[s], args.budget_min, args.steps, args.torch_threads,
                              resume=args.resume)
            print(f"seed {s}: {meta['env_steps']} steps in {meta['wall_time_s']} s "
                  f"({meta['env_steps_per_s']} steps/s), best validation success "
                  f"{meta['best_validation_success']:.3f} -> {outs[s]}/")
        return 0
    from ..evaluation.runner import init_ray

    try:
        init_ray(args.ray or None)
    except ConfigError as exc:
        ap.error(str(exc))
    import ray

    task = ray.remote(num_cpus=1)(train_seed)
    metas = ray.get([task.remote(args.config, s, outs[s], args.budget_min, args.steps,
                                 args.torch_threads) for s in args.seeds])
    for s, meta in zip(args.seeds, metas):
        print(f"seed {s}: {meta['env_steps']} steps, best validation success "
              f"{meta['best_validation_success']:.3f} -> {outs[s]}/")
    ray.shutdown()
    return 0


def script() -> None:
    """The console script's entry (``pyproject.toml``): :func:`run_command` of ``main``."""
    from ..evaluation.cli import run_command

    run_command(main)


if __name__ == "__main__":
    script()
