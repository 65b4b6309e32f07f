"""Hyperparameter search for the learned comparators (Optuna), on the shipped training files.

    python -m experiments.tune --config configs/ppo/ppo.yaml --trials 12 --steps 5000000 \\
        --budget-min 50 --out results/ppo_tuning
    python -m experiments.tune --config configs/sac/sac.yaml --trials 4 --steps 70000 \\
        --budget-min 40 --workers 2 --out results/sac_tuning

The searched space is the algorithm's (``SPACES``): PPO's optimizer and clipping, SAC's
gamma and learning_starts (the issue's "chosen by a short search"; a SAC trial's gamma is also
its reward's ``termination_discount``, so that the charge stays the discounted bound).
``--workers N`` runs N trials at a time, each in its own process on the study's SQLite
storage (Optuna's multi-process mode), one torch thread each.

Each trial is one training run of ``experiments.training.train`` (same env, curriculum, VecNormalize and
validation missions as the shipped runs; seed 0) with a few hyperparameters drawn from a small
space (``SPACES``), stopped after ``--steps`` env steps. Everything else, including
``n_timesteps`` (so the linear schedules decay exactly as in a full run), is the file's. The
objective is the validation success of the policy at the end of the trial (the 256 validation
missions of the file, disjoint from every evaluation range): "how far does a real run get in its
first ``--steps`` steps". Trials are pruned by Optuna's median rule on the periodic validations.
Trial 0 is the file's own values, so the study says whether the search beat them.

Outputs in ``--out``: ``study.db`` (the Optuna study, SQLite: reload it with
``optuna.load_study(study_name="ppo", storage="sqlite:///<out>/study.db")``), ``trials.csv``,
``summary.md`` (space, budget, machine, trials ranked, the best values) and ``best.yaml`` (the
training file with the best trial's values). Trial run folders go to ``<out>/trials/`` (not meant
for committing: models of partial runs).
"""

from __future__ import annotations

import argparse
import copy
import csv
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from wpmpc_gym.config import ConfigError
from wpmpc_gym.files import FileFormatError, check_new_file

from ..evaluation.cli import INTERRUPTED, interruptible
from .options import TrainingOptions
from .train import ENV_ID, Trainer, load_config

#: The searched spaces per algorithm: name -> (kind, choices or (low, high)).
PPO_SPACE: dict[str, tuple[str, Any]] = {
    "learning_rate": ("log", (1.0e-4, 1.5e-3)),   # initial value of the linear schedule
    "ent_coef": ("float", (0.0, 0.01)),
    "n_epochs": ("int", [2, 4, 8]),
    "batch_size": ("int", [2048, 4096, 8192]),
    "gae_lambda": ("float", [0.9, 0.95, 0.98]),
    "clip_range": ("float", [0.1, 0.2, 0.3]),
    "pi_width": ("int", [64, 128]),                 # actor: two hidden layers of this width
}
SAC_SPACE: dict[str, tuple[str, Any]] = {
    "gamma": ("float", [0.98, 0.99, 0.995]),
    "learning_starts": ("int", [2000, 10000, 30000]),
}
SPACES = {"PPO": PPO_SPACE, "SAC": SAC_SPACE}


def _initial(v: Any) -> float:
    return float(v[4:]) if isinstance(v, str) and v.startswith("lin_") else float(v)


def file_values(zoo: dict, algorithm: str = "PPO") -> dict[str, Any]:
    """The training file's own values of the searched parameters (trial 0)."""
    if algorithm == "SAC":
        return {"gamma": float(zoo.get("gamma", 0.99)), "learning_starts": int(zoo.get("learning_starts", 100))}
    return {"learning_rate": _initial(zoo["learning_rate"]), "ent_coef": float(zoo.get("ent_coef", 0.0)),
            "n_epochs": int(zoo["n_epochs"]), "batch_size": int(zoo["batch_size"]),
            "gae_lambda": float(zoo.get("gae_lambda", 0.95)), "clip_range": _initial(zoo.get("clip_range", 0.2)),
            "pi_width": int(zoo["policy_kwargs"]["net_arch"]["pi"][0])}


def apply(zoo: dict, values: dict[str, Any], algorithm: str = "PPO") -> dict:
    """The hyperparameter section with ``values`` written in (schedules kept linear)."""
    z = copy.deepcopy(zoo)
    if algorithm == "SAC":
        z["gamma"] = float(values["gamma"])
        z["learning_starts"] = int(values["learning_starts"])
        env = dict(z.get("env_kwargs") or {})
        reward = dict(env.get("reward") or {})
        if reward.get("termination_discount", 1.0) != 1.0:  # the charge follows gamma
            reward["termination_discount"] = float(values["gamma"])
            env["reward"] = reward
            z["env_kwargs"] = env
        return z
    lin = isinstance(zoo.get("learning_rate"), str)
    z["learning_rate"] = f"lin_{values['learning_rate']:.3g}" if lin else float(values["learning_rate"])
    z["ent_coef"] = float(values["ent_coef"])
    z["n_epochs"] = int(values["n_epochs"])
    z["batch_size"] = int(values["batch_size"])
    z["gae_lambda"] = float(values["gae_lambda"])
    z["clip_range"] = float(values["clip_range"])
    pk = dict(z.get("policy_kwargs") or {})
    arch = dict(pk.get("net_arch") or {})
    arch["pi"] = [int(values["pi_width"])] * 2
    pk["net_arch"] = arch
    z["policy_kwargs"] = pk
    return z


def suggest(trial: Any, algorithm: str = "PPO") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, (kind, dom) in SPACES[algorithm].items():
        if isinstance(dom, list):
            out[name] = trial.suggest_categorical(name, dom)
        elif kind == "log":
            out[name] = trial.suggest_float(name, dom[0], dom[1], log=True)
        else:
            out[name] = trial.suggest_float(name, dom[0], dom[1])
    return out


@interruptible("wpmpc-tune")
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.tune", description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="configs/ppo/ppo.yaml", help="training config (RL Zoo format)")
    ap.add_argument("--trials", type=int, default=12, help="most trials (>= 1)")
    ap.add_argument("--steps", type=int, default=5_000_000, help="env steps per trial (>= 1)")
    ap.add_argument("--budget-min", type=float, default=50.0,
                    help="wall-clock budget of the study: no trial starts after it (> 0)")
    ap.add_argument("--sampler-seed", type=int, default=0, help="seed of the TPE sampler")
    ap.add_argument("--out", default="runs/ppo_tuning", help="output folder")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing study in --out")
    ap.add_argument("--workers", type=int, default=1,
                    help="trials at a time, one process each with one torch thread (>= 1)")
    args = ap.parse_args(argv)
    if args.trials < 1 or args.steps < 1 or not args.budget_min > 0 or args.workers < 1:
        ap.error("--trials, --steps and --workers must be >= 1 and --budget-min > 0")
    try:
        zoo, ours, path = load_config(args.config)
        out = Path(args.out)
        check_new_file(str(out / "summary.md"), args.overwrite)
    except (ConfigError, FileFormatError) as exc:
        ap.error(str(exc))
    import optuna

    algorithm = ours.algorithm
    out.mkdir(parents=True, exist_ok=True)
    db = out / "study.db"
    if db.exists():
        db.unlink()  # --overwrite was checked above
    study = optuna.create_study(
        study_name=algorithm.lower(), storage=f"sqlite:///{db}", direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=args.sampler_seed, n_startup_trials=4),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=2))
    study.enqueue_trial(file_values(zoo, algorithm))
    # the study records its own arguments, so that its outputs can be rewritten from study.db alone
    study.set_user_attr("arguments", {k: v for k, v in vars(args).items() if k != "overwrite"})
    t_start = time.perf_counter()
    try:
        if args.workers == 1:
            _optimize(args.config, str(out), args.steps, args.trials, 60.0 * args.budget_min, None)
        else:  # Optuna's multi-process mode: each worker process on the same SQLite study
            import multiprocessing as mp

            ctx = mp.get_context("spawn")
            procs = [ctx.Process(target=_optimize, args=(args.config, str(out), args.steps, args.trials,
                                                          60.0 * args.budget_min, 1))
                     for _ in range(args.workers)]
            for p in procs:
                p.start()
                time.sleep(2.0)  # the sampler sees the earlier worker's trial as running
            for p in procs:
                p.join()
    except KeyboardInterrupt:  # Ctrl-C: the finished trials are written (the one in flight is not)
        wall_s = round(time.perf_counter() - t_start, 1)
        study.set_user_attr("wall_s", wall_s)
        study.set_user_attr("interrupted", True)
        if any(t.state.name == "COMPLETE" for t in study.trials):
            write_outputs(study, zoo, out, args, wall_s, path, _validation_count(ours))
        print(f"wpmpc-tune: interrupted: the finished trials are in {out}/", file=sys.stderr)
        return INTERRUPTED
    wall_s = round(time.perf_counter() - t_start, 1)
    study = optuna.load_study(study_name=algorithm.lower(), storage=f"sqlite:///{db}")
    study.set_user_attr("wall_s", wall_s)
    write_outputs(study, zoo, out, args, wall_s, path, _validation_count(ours))
    return 0


def _optimize(config: str, out: str, steps: int, trials: int, timeout_s: float,
              torch_threads: int | None) -> None:
    """Run trials of the study in ``out`` until it holds ``trials`` (over every worker) or
    ``timeout_s`` passed (a worker process's target; ``torch_threads``: its torch threads)."""
    import optuna
    from optuna.study import MaxTrialsCallback

    zoo, ours, path = load_config(config)
    algorithm = ours.algorithm
    # no validation overhead beyond the file's: periodic validations are the pruning points
    ours = ours.replace(checkpoint_freq_steps=10 ** 12, tensorboard=False)
    if torch_threads is not None:  # beside other workers: one thread each, no adapting
        ours = ours.replace(torch_threads=torch_threads, adapt_torch_threads=False)
    folder = Path(out)
    study = optuna.load_study(study_name=algorithm.lower(), storage=f"sqlite:///{folder / 'study.db'}")

    def objective(trial: Any) -> float:
        values = suggest(trial, algorithm)
        t0 = time.perf_counter()

        def report(steps_done: int, res: dict) -> None:
            trial.set_user_attr("last_validation_return", round(float(res["return"]), 2))
            trial.report(res["success"], step=steps_done)
            if trial.should_prune():
                trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 1))
                raise optuna.TrialPruned()

        run = Trainer(apply(zoo, values, algorithm), ours, path, 0,
                      folder / "trials" / f"trial{trial.number}", None, steps, on_validation=report)
        run.budget_s = float("inf")  # trials end by steps (the study has the wall-clock budget)
        meta = run.run()
        with open(run.out / "progress.csv") as fh:  # the final validation's return (its last row)
            trial.set_user_attr("last_validation_return", round(float(list(csv.DictReader(fh))[-1]["return"]), 2))
        trial.set_user_attr("wall_s", meta["wall_time_s"])
        trial.set_user_attr("env_steps_per_s", meta["env_steps_per_s"])
        trial.set_user_attr("best_validation_success", meta["best_validation_success"])
        trial.set_user_attr("last_validation_collided", meta["last_validation_collided"])
        return float(meta["last_validation_success"])

    study.optimize(objective, timeout=timeout_s,
                   callbacks=[MaxTrialsCallback(trials, states=None)])


def resummarize(out: str, config: str | None = None) -> None:
    """Rewrite ``summary.md``, ``trials.csv`` and ``best.yaml`` from an existing ``study.db``:
    the arguments and wall time from the study's attributes (studies before they were recorded:
    read back from the old summary's text)."""
    import re

    import optuna

    folder = Path(out)
    storage = f"sqlite:///{folder / 'study.db'}"
    study = optuna.load_study(study_name=optuna.get_all_study_names(storage)[0], storage=storage)
    if "arguments" in study.user_attrs:
        args = argparse.Namespace(**study.user_attrs["arguments"])
        zoo, ours, path = load_config(config or args.config)
        write_outputs(study, zoo, folder, args, float(study.user_attrs.get("wall_s", 0.0)), path,
                      _validation_count(ours))
        return
    zoo, ours, path = load_config(config or "configs/ppo/ppo.yaml")
    old = (folder / "summary.md").read_text()
    cmd = re.search(r"`python -m experiments.tune (.*?)`", old)
    wall = re.search(r"in ([0-9.]+) min on", old)
    ap = argparse.ArgumentParser()
    for a in ("--config", "--out"):
        ap.add_argument(a)
    for a in ("--trials", "--steps"):
        ap.add_argument(a, type=int)
    ap.add_argument("--budget-min", type=float)
    ap.add_argument("--sampler-seed", type=int, default=0)
    args = ap.parse_args(cmd.group(1).split() if cmd else [])
    write_outputs(study, zoo, folder, args, 60.0 * float(wall.group(1)) if wall else 0.0, path,
                  _validation_count(ours))


def _validation_count(ours: TrainingOptions) -> int:
    """How many validation missions the training file's ``wpmpc`` section scores a policy on."""
    return ours.validation_range()[1]


def write_outputs(study: Any, zoo: dict, out: Path, args: argparse.Namespace, wall_s: float,
                  path: Path, validation_count: int) -> None:
    """trials.csv, summary.md and best.yaml from the study."""
    import optuna

    trials = study.get_trials(deepcopy=False)
    algorithm = study.study_name.upper()
    names = list(SPACES[algorithm])
    with open(out / "trials.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["trial", "state", "validation_success", "last_reported_step", *names,
                    "last_validation_return", "wall_s"])
        for t in trials:
            step = max(t.intermediate_values) if t.intermediate_values else ""
            value = t.value if t.value is not None else (t.intermediate_values[step] if step != "" else "")
            w.writerow([t.number, t.state.name, value, step, *[t.params.get(k, "") for k in names],
                        t.user_attrs.get("last_validation_return", ""), t.user_attrs.get("wall_s", "")])
    done = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    lines = [f"# {algorithm} hyperparameter search (Optuna)", "",
             f"Produced by `python -m experiments.tune --config {args.config} --trials {args.trials} "
             f"--steps {args.steps} --budget-min {args.budget_min:g} --out {args.out}`; the study is "
             "`study.db` beside this file.", "",
             f"Objective: validation success (the file's {validation_count} validation missions) of the policy after "
             f"{args.steps:,} env steps of a training run with everything else as in `{args.config}` "
             "as it was when the study ran (seed 0; the linear schedules decay over the file's "
             "n_timesteps, as in a full run). "
             "Median pruning on the periodic validations; TPE sampler, seed "
             f"{args.sampler_seed}; trial 0 is that file's own values. Ties in success are ranked "
             "(and the best chosen) by the last validation's return, in the reward's own units.", "",
             f"Trials: {len(trials)} ({len(done)} complete, "
             f"{sum(t.state == optuna.trial.TrialState.PRUNED for t in trials)} pruned) in "
             f"{wall_s / 60:.1f} min on {platform.machine()} with {os.cpu_count()} CPUs.", "",
             "Complete trials first (by their final validation success), then pruned ones (by the last "
             "validation before the pruning, at the step given). Wall time is per trial, on a "
             "machine shared with other work: compare it between trials only roughly.", "",
             "| rank | trial | state | validation success | " + " | ".join(names)
             + " | validation return | wall s | env steps/s |",
             "|---:|---:|---|---:|" + "---:|" * len(names) + "---:|---:|---:|"]

    def key(t: Any) -> tuple[int, float, float]:
        complete = t.state == optuna.trial.TrialState.COMPLETE
        last = t.intermediate_values[max(t.intermediate_values)] if t.intermediate_values else -1.0
        ret = float(t.user_attrs.get("last_validation_return", float("-inf")))
        return (1 if complete else 0, float(t.value) if complete else float(last), ret)

    for rank, t in enumerate(sorted(trials, key=key, reverse=True), 1):
        if t.state == optuna.trial.TrialState.COMPLETE:
            v = f"{t.value:.3f}"
        elif t.intermediate_values:
            step = max(t.intermediate_values)
            v = f"{t.intermediate_values[step]:.3f} at {step / 1e6:.1f} M steps"
        else:
            v = "-"
        ps = [f"{t.params[k]:.3g}" if isinstance(t.params.get(k), float) else str(t.params.get(k, ""))
              for k in names]
        lines.append(f"| {rank} | {t.number} | {t.state.name.lower()} | {v} | " + " | ".join(ps)
                     + f" | {t.user_attrs.get('last_validation_return', '')}"
                     + f" | {t.user_attrs.get('wall_s', '')} | {t.user_attrs.get('env_steps_per_s', '')} |")
    if done:
        best = max(done, key=key)
        lines += ["", f"Best: trial {best.number}, validation success {best.value:.3f} "
                  f"(trial 0, the file's values: "
                  f"{trials[0].value if trials[0].value is not None else 'pruned'}). "
                  "`best.yaml` is the training file with its values."]
        data = yaml.safe_load(open(path))
        data[ENV_ID] = apply(zoo, best.params, algorithm)
        (out / "best.yaml").write_text(
            f"# {args.config} with the values of trial {best.number} of {out / 'study.db'}\n"
            + yaml.safe_dump(data, sort_keys=False))
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
