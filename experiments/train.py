"""Train the PPO comparator in one command, from a YAML config (RL Zoo hyperparameter format).

    python -m experiments.train --config configs/ppo/ppo.yaml --seeds 0            # -> runs/ppo/seed0/
    python -m experiments.train --config configs/ppo/ppo.yaml --seeds 0 1 2 --ray   # one Ray task per seed
    python -m experiments.train --config configs/ppo/ppo.yaml --seeds 0 --budget-min 1 --out /tmp/smoke

A run folder that already holds a run (the shipped ``results/ppo/seed*`` included) is never
written into: the command refuses before any work unless ``--overwrite`` is given. Bad input
(config fields, seeds, budgets, output folders) is one line naming the field, exit status 2.

Each seed writes its own run folder ``<out>/seed<k>/``: ``ppo_model.zip`` (``PPO.load``-able),
``vecnormalize.pkl``, ``run.yaml`` (config, seed, env conventions, steps, wall time, machine,
throughput), ``progress.csv`` (validation success rate and return against env steps and wall
minutes), ``learning_curve.png``, checkpoints and, optionally, TensorBoard logs.

Training runs through the batched SB3 VecEnv (``wpmpc_gym.sb3``) with VecMonitor and
VecNormalize. Every ``eval_freq_steps`` the policy flies the validation missions (seeds
``validation_seeds``, disjoint from the held-out evaluation seeds) under the evaluation rules
(no termination on collision); the model with the best validation success is kept as
``ppo_model.zip`` (the last one as ``last_model.zip``): selection never sees held-out missions.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback

from wpmpc_gym.config import ConfigError
from wpmpc_gym.files import FileFormatError, load_yaml_file

from . import resolve_path
from .seeds import overlap

ENV_ID = "WaypointQuad-v0"
PPO_KEYS = ("n_steps", "batch_size", "n_epochs", "learning_rate", "gamma", "gae_lambda",
            "clip_range", "ent_coef", "vf_coef", "max_grad_norm")
ZOO_KEYS = PPO_KEYS + ("policy", "n_envs", "n_timesteps", "normalize", "normalize_kwargs",
                       "policy_kwargs")
WPMPC_KEYS = ("base_config", "env", "curriculum", "wall_clock_budget_min", "torch_threads",
              "validation_seeds", "eval_freq_steps", "checkpoint_freq_steps", "tensorboard")
#: Seeds of the training envs' generators: far from the evaluation seed ranges.
TRAIN_SEED_BASE = 10_000_000


def load_config(path: str | Path) -> tuple[dict, dict, Path]:
    """(zoo hyperparameters, wpmpc section, resolved path), validated."""
    p = resolve_path(path)
    if not p.is_file():
        raise ConfigError(f"training config {str(p)!r} does not exist")
    try:
        data = load_yaml_file(p) or {}
    except FileFormatError as exc:
        raise ConfigError(f"training config {exc}") from None
    if not isinstance(data, dict) or ENV_ID not in data:
        raise ConfigError(f"training config {str(p)!r} needs a {ENV_ID!r} section (RL Zoo format)")
    zoo, ours = data[ENV_ID], data.get("wpmpc", {})
    bad = sorted(set(zoo) - set(ZOO_KEYS)) + sorted(set(ours) - set(WPMPC_KEYS))
    if bad or set(data) - {ENV_ID, "wpmpc"}:
        raise ConfigError(f"training config {str(p)!r}: unknown key(s) "
                          f"{bad + sorted(set(data) - {ENV_ID, 'wpmpc'})}")
    where = f"training config {str(p)!r}"
    if zoo.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ConfigError(f"{where}: policy must be MlpPolicy, got {zoo['policy']!r}")
    for k in ("n_envs", "n_steps", "batch_size", "n_epochs"):
        v = zoo.get(k, 1)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ConfigError(f"{where}: {ENV_ID}.{k} must be an int >= 1, got {v!r}")
    for k in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef",
              "max_grad_norm", "n_timesteps"):
        if k in zoo:
            _number(zoo[k], f"{where}: {ENV_ID}.{k}")
    for k in ("wall_clock_budget_min", "eval_freq_steps", "checkpoint_freq_steps"):
        if k in ours and _number(ours[k], f"{where}: wpmpc.{k}") <= 0:
            raise ConfigError(f"{where}: wpmpc.{k} must be > 0, got {ours[k]!r}")
    start, count = _validation_seeds(ours.get("validation_seeds", {"start": 200000, "count": 64}))
    hit = overlap(start, count)
    if hit:
        raise ConfigError(f"{where}: wpmpc.validation_seeds {start}-{start + count - 1} overlap the "
                          f"evaluation range {hit}: model selection would see test missions")
    base = (p.parent / ours["base_config"]).resolve() if "base_config" in ours else None
    if not isinstance(ours.get("env", {}), dict):
        raise ConfigError(f"{where}: wpmpc.env must be a mapping of env fields")
    try:  # the training env's section, validated like any env config (names the field)
        from wpmpc_gym.config import env_config

        env_config(base, **ours.get("env", {}))
    except ConfigError as exc:
        raise ConfigError(f"{where}, section wpmpc.env: {exc}") from exc
    return zoo, ours, p


def _number(v: Any, name: str) -> float:
    """A real number from a YAML value (YAML 1.1 reads 1e-4 as a string: accepted here)."""
    if isinstance(v, bool):
        raise ConfigError(f"{name} must be a number, got {v!r}")
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {v!r}") from None


class _Trainer:
    """One seed's run: envs, model, callbacks, outputs."""

    def __init__(self, zoo: dict, ours: dict, cfg_path: Path, seed: int, out: Path,
                 budget_min: float | None, total_steps: int | None):
        self.zoo, self.ours, self.seed, self.out = zoo, ours, seed, out
        self.cfg_path = cfg_path
        self.base = str((cfg_path.parent / ours["base_config"]).resolve()) \
            if "base_config" in ours else None
        self.budget_s = 60.0 * (budget_min if budget_min is not None
                                else float(ours.get("wall_clock_budget_min", 60)))
        self.total = int(total_steps if total_steps is not None else float(zoo.get("n_timesteps", 1e7)))
        self.env_overrides = dict(ours.get("env", {}))

    def make_env(self, n: int, **extra: Any):
        from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

        return WaypointQuadSB3VecEnv(n, config=self.base, **{**self.env_overrides, **extra})

    def run(self) -> dict:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

        torch.set_num_threads(int(self.ours.get("torch_threads", 1)))
        self.out.mkdir(parents=True, exist_ok=True)
        n_envs = int(self.zoo.get("n_envs", 64))
        venv: Any = VecMonitor(self.make_env(n_envs))
        venv.seed(TRAIN_SEED_BASE * (self.seed + 1))
        if self.zoo.get("normalize", False):
            venv = VecNormalize(venv, gamma=float(self.zoo.get("gamma", 0.99)),
                                **self.zoo.get("normalize_kwargs", {}))
        kwargs = {k: self.zoo[k] for k in PPO_KEYS if k in self.zoo}
        for k in ("learning_rate", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef",
                  "max_grad_norm"):
            if k in kwargs:
                kwargs[k] = float(kwargs[k])
        tb = str(self.out / "tb") if self.ours.get("tensorboard", False) else None
        model = PPO("MlpPolicy", venv, seed=self.seed, device="cpu", verbose=0,
                    policy_kwargs=self.zoo.get("policy_kwargs"), tensorboard_log=tb, **kwargs)
        callback = _Callback(self)
        t0 = time.perf_counter()
        # PPO collects whole rollouts of n_steps x n_envs: the total is rounded up to them, so
        # that the progress bar's total is what the run does
        rollout = int(self.zoo.get("n_steps", 2048)) * n_envs
        self.total = -(-self.total // rollout) * rollout
        model.learn(total_timesteps=self.total, callback=callback, progress_bar=sys.stderr.isatty())
        wall = time.perf_counter() - t0
        steps = int(model.num_timesteps)
        model.save(self.out / "last_model.zip")
        if isinstance(venv, VecNormalize):
            venv.save(str(self.out / "last_vecnormalize.pkl"))
        callback.evaluate_and_keep(model)  # a final validation of the last policy
        meta = {
            "algorithm": "PPO (stable-baselines3)", "seed": self.seed,
            "config_file": os.path.relpath(self.cfg_path, Path(__file__).resolve().parents[1]),
            "hyperparameters": self.zoo, "wpmpc": self.ours, "env": self.env_overrides,
            "normalize": bool(self.zoo.get("normalize", False)),
            "env_steps": steps, "wall_time_s": round(wall, 1),
            "env_steps_per_s": round(steps / wall, 1),
            "best_validation_success": callback.best, "best_at_steps": callback.best_steps,
            "validation_seeds": self.ours.get("validation_seeds"),
            "train_seed_base": TRAIN_SEED_BASE * (self.seed + 1),
            "machine": {"platform": platform.platform(), "processor": platform.machine(),
                        "cpus": os.cpu_count(), "python": platform.python_version(),
                        "torch": str(torch.__version__), "torch_threads": torch.get_num_threads()},
        }
        (self.out / "run.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
        plot_learning_curve(self.out / "progress.csv", self.out / "learning_curve.png",
                            f"PPO seed {self.seed}")
        venv.close()
        return meta


def _validation_seeds(spec: Any) -> tuple[int, int]:
    if isinstance(spec, dict) and set(spec) == {"start", "count"}:
        a, n = spec["start"], spec["count"]
        if all(isinstance(x, int) and not isinstance(x, bool) for x in (a, n)) and a >= 0 and n >= 1:
            return a, n
    raise ConfigError(f"wpmpc.validation_seeds must be {{start: int >= 0, count: int >= 1}}, got {spec!r}")


def validate_policy(model: Any, venv_norm: Any, make_env: Any, start: int, count: int) -> dict:
    """Fly the validation missions (seed start + i in sub-env i), first episode of each, under
    the evaluation rules; returns success rate (every waypoint, no collision), collision rate and
    mean return."""
    from stable_baselines3.common.vec_env import VecNormalize

    env = make_env(count, terminate_on_collision=False,
                   info_keys=("waypoints_reached", "inside_obstacle", "last_waypoint_reached"))
    env.seed(start)
    obs = env.reset()
    n_wp = np.array([len(m.waypoints) for m in env.missions()])
    done = np.zeros(count, dtype=bool)
    collided = np.zeros(count, dtype=bool)
    reached = np.zeros(count, dtype=np.int64)
    ret = np.zeros(count)
    while not done.all():
        o = venv_norm.normalize_obs(obs) if isinstance(venv_norm, VecNormalize) else obs
        act, _ = model.predict(o, deterministic=True)
        obs, r, d, infos = env.step(act)
        live = ~done
        ret[live] += r[live]
        for i in np.nonzero(live)[0]:
            collided[i] |= bool(infos[i]["inside_obstacle"])
            reached[i] = infos[i]["waypoints_reached"]
        done |= d
    env.close()
    success = (reached >= n_wp) & ~collided
    return {"success": float(success.mean()), "collided": float(collided.mean()),
            "all_waypoints": float((reached >= n_wp).mean()), "return": float(ret.mean())}


class _Callback(BaseCallback):
    """Wall-clock budget, curriculum, periodic validation (keeps the best), checkpoints."""

    def __init__(self, trainer: _Trainer):
        super().__init__()
        self.tr = trainer
        self.t0 = time.perf_counter()
        self.start, self.count = _validation_seeds(trainer.ours.get("validation_seeds",
                                                                     {"start": 200000, "count": 64}))
        self.eval_freq = int(float(trainer.ours.get("eval_freq_steps", 1e6)))
        self.ckpt_freq = int(float(trainer.ours.get("checkpoint_freq_steps", 5e6)))
        self.curriculum = list(trainer.ours.get("curriculum", []))
        self.stage = -1
        self.next_eval = 0
        self.next_ckpt = self.ckpt_freq
        self.best = -1.0
        self.best_steps = 0
        self.csv_path = trainer.out / "progress.csv"
        with open(self.csv_path, "w", newline="") as fh:
            csv.writer(fh).writerow(["env_steps", "wall_min", "success", "collided",
                                     "all_waypoints", "return", "curriculum_stage"])

    def _progress(self) -> float:
        return max((time.perf_counter() - self.t0) / self.tr.budget_s,
                   self.num_timesteps / self.tr.total)

    def _set_stage(self) -> None:
        frac = self._progress()
        stage = next((k for k, st in enumerate(self.curriculum) if frac < float(st["until"])),
                     len(self.curriculum) - 1)
        if stage != self.stage and self.curriculum:
            self.stage = stage
            opts = dict(self.curriculum[stage].get("mission_options", {}))
            base: Any = self.training_env
            while hasattr(base, "venv"):  # through VecNormalize and VecMonitor to the batch
                base = base.venv
            base.set_mission_options(opts)

    def evaluate_and_keep(self, model: Any) -> dict:
        res = validate_policy(model, self.training_env, self.tr.make_env, self.start, self.count)
        wall = (time.perf_counter() - self.t0) / 60.0
        with open(self.csv_path, "a", newline="") as fh:
            csv.writer(fh).writerow([self.num_timesteps, f"{wall:.2f}", res["success"],
                                     res["collided"], res["all_waypoints"], f"{res['return']:.2f}",
                                     self.stage])
        print(f"[seed {self.tr.seed}] {self.num_timesteps:>10d} steps {wall:6.1f} min  "
              f"validation success {res['success']:.3f} collided {res['collided']:.3f} "
              f"return {res['return']:.1f}", flush=True)
        # keep the best validated policy (ties: the later one, trained longer)
        if res["success"] >= self.best:
            self.best, self.best_steps = res["success"], self.num_timesteps
            model.save(self.tr.out / "ppo_model.zip")
            from stable_baselines3.common.vec_env import VecNormalize

            if isinstance(self.training_env, VecNormalize):
                self.training_env.save(str(self.tr.out / "vecnormalize.pkl"))
        return res

    def _on_training_start(self) -> None:
        self._set_stage()

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_eval:
            self.next_eval += self.eval_freq
            self._set_stage()
            self.evaluate_and_keep(self.model)
        if self.num_timesteps >= self.next_ckpt:
            self.next_ckpt += self.ckpt_freq
            ck = self.tr.out / "checkpoints"
            ck.mkdir(exist_ok=True)
            self.model.save(ck / f"ppo_{self.num_timesteps}_steps.zip")
        return time.perf_counter() - self.t0 < self.tr.budget_s


def plot_learning_curve(progress_csv: Path, png: Path, title: str) -> None:
    """Validation success rate and return against env steps and wall minutes."""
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
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png)


def train_seed(config: str, seed: int, out: str, budget_min: float | None = None,
               total_steps: int | None = None, torch_threads: int | None = None) -> dict:
    """One seed's run (also the Ray task)."""
    zoo, ours, path = load_config(config)
    if torch_threads is not None:
        ours = {**ours, "torch_threads": torch_threads}
    return _Trainer(zoo, ours, path, seed, Path(out), budget_min, total_steps).run()


def choose(runs: Path) -> str:
    """Pick, among ``runs/seed*/``, the run with the best validation success (ties: the lower
    seed) and write ``runs/CHOSEN``; selection sees validation missions only, never held-out ones."""
    if not runs.is_dir():
        raise ConfigError(f"--out {str(runs)!r} is not a folder of runs")
    metas = {}
    for p in runs.glob("seed*/run.yaml"):
        meta = read_run(p)
        metas[int(p.parent.name[4:])] = meta
    if not metas:
        raise ConfigError(f"no finished runs (seed*/run.yaml) in {str(runs)!r}")
    best = max(sorted(metas), key=lambda k: metas[k]["best_validation_success"])
    lines = [f"{best}", "", "chosen by `python -m experiments.train --choose`: best validation success "
             f"(seeds {metas[best]['validation_seeds']}), ties to the lower seed", ""]
    lines += [f"seed {k}: best validation success {m['best_validation_success']:.3f} at "
              f"{m['best_at_steps']} steps, {m['env_steps']} steps in {m['wall_time_s'] / 60:.1f} min"
              for k, m in sorted(metas.items())]
    (runs / "CHOSEN").write_text("\n".join(lines) + "\n")
    return "\n".join(lines)


RUN_FILES = ("run.yaml", "ppo_model.zip", "last_model.zip", "progress.csv")


def check_outputs(out: Path, seeds: list[int], overwrite: bool) -> None:
    """Refuse, before any work, run folders that hold a run (unless ``overwrite``), and output
    places that are files or cannot be written."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a file, not a folder")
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wpmpc-train", description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="configs/ppo/ppo.yaml", help="training config (RL Zoo format)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds (ints >= 0)")
    ap.add_argument("--out", default="runs/ppo", help="folder of the run folders seed<k>/ (default runs/ppo)")
    ap.add_argument("--overwrite", action="store_true", help="write into run folders that hold a run")
    ap.add_argument("--budget-min", type=float, default=None, help="wall-clock budget per seed (> 0)")
    ap.add_argument("--steps", type=int, default=None, help="env steps per seed (upper bound, >= 1)")
    ap.add_argument("--torch-threads", type=int, default=None, help="override the config's torch_threads")
    ap.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                    help="one Ray task per seed (no address: a local instance)")
    ap.add_argument("--choose", action="store_true",
                    help="only pick the run with the best validation success in --out (writes CHOSEN)")
    args = ap.parse_args(argv)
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
        check_outputs(Path(args.out), args.seeds, args.overwrite)
    except ConfigError as exc:
        ap.error(str(exc))

    outs = {s: str(Path(args.out).resolve() / f"seed{s}") for s in args.seeds}  # Ray workers: absolute
    if args.ray is None:
        for s in args.seeds:
            meta = train_seed(args.config, s, outs[s], args.budget_min, args.steps, args.torch_threads)
            print(f"seed {s}: {meta['env_steps']} steps in {meta['wall_time_s']} s "
                  f"({meta['env_steps_per_s']} steps/s), best validation success "
                  f"{meta['best_validation_success']:.3f} -> {outs[s]}/")
        return 0
    from .runner import init_ray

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


if __name__ == "__main__":
    sys.exit(main())
