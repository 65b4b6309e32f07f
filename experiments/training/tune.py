"""Hyperparameter search for the PPO comparator (Optuna), on the shipped training file.

    python -m experiments.tune --config configs/ppo/ppo.yaml --trials 12 --steps 5000000 \\
        --budget-min 50 --out results/ppo_tuning

Each trial is one training run of ``experiments.training.train`` (same env, curriculum, VecNormalize and
validation missions as the shipped runs; seed 0) with a few hyperparameters drawn from a small
space (``SPACE``), stopped after ``--steps`` env steps. Everything else, including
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

#: The searched space: name -> (kind, choices or (low, high)).
SPACE: dict[str, tuple[str, Any]] = {
    "learning_rate": ("log", (1.0e-4, 1.5e-3)),   # initial value of the linear schedule
    "ent_coef": ("float", (0.0, 0.01)),
    "n_epochs": ("int", [2, 4, 8]),
    "batch_size": ("int", [2048, 4096, 8192]),
    "gae_lambda": ("float", [0.9, 0.95, 0.98]),
    "clip_range": ("float", [0.1, 0.2, 0.3]),
    "pi_width": ("int", [64, 128]),                 # actor: two hidden layers of this width
}


def _initial(v: Any) -> float:
    return float(v[4:]) if isinstance(v, str) and v.startswith("lin_") else float(v)


def file_values(zoo: dict) -> dict[str, Any]:
    """The training file's own values of the searched parameters (trial 0)."""
    return {"learning_rate": _initial(zoo["learning_rate"]), "ent_coef": float(zoo.get("ent_coef", 0.0)),
            "n_epochs": int(zoo["n_epochs"]), "batch_size": int(zoo["batch_size"]),
            "gae_lambda": float(zoo.get("gae_lambda", 0.95)), "clip_range": _initial(zoo.get("clip_range", 0.2)),
            "pi_width": int(zoo["policy_kwargs"]["net_arch"]["pi"][0])}


def apply(zoo: dict, values: dict[str, Any]) -> dict:
    """The hyperparameter section with ``values`` written in (schedules kept linear)."""
    z = copy.deepcopy(zoo)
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


def suggest(trial: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, (kind, dom) in SPACE.items():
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
    args = ap.parse_args(argv)
    if args.trials < 1 or args.steps < 1 or not args.budget_min > 0:
        ap.error("--trials and --steps must be >= 1 and --budget-min > 0")
    try:
        zoo, ours, path = load_config(args.config)
        if ours.algorithm != "PPO":
            raise ConfigError(f"{args.config}: the search space is PPO's; got {ours.algorithm}")
        out = Path(args.out)
        check_new_file(str(out / "summary.md"), args.overwrite)
    except (ConfigError, FileFormatError) as exc:
        ap.error(str(exc))
    import optuna

    out.mkdir(parents=True, exist_ok=True)
    db = out / "study.db"
    if db.exists():
        db.unlink()  # --overwrite was checked above
    study = optuna.create_study(
        study_name="ppo", storage=f"sqlite:///{db}", direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=args.sampler_seed, n_startup_trials=4),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=2))
    study.enqueue_trial(file_values(zoo))
    # the study records its own arguments, so that its outputs can be rewritten from study.db alone
    study.set_user_attr("arguments", {k: v for k, v in vars(args).items() if k != "overwrite"})
    # no validation overhead beyond the file's: periodic validations are the pruning points
    ours = ours.replace(checkpoint_freq_steps=10 ** 12, tensorboard=False)

    def objective(trial: Any) -> float:
        values = suggest(trial)
        t0 = time.perf_counter()

        def report(steps: int, res: dict) -> None:
            trial.report(res["success"], step=steps)
            if trial.should_prune():
                trial.set_user_attr("wall_s", round(time.perf_counter() - t0, 1))
                raise optuna.TrialPruned()

        run = Trainer(apply(zoo, values), ours, path, 0, out / "trials" / f"trial{trial.number}",
                       None, args.steps, on_validation=report)
        run.budget_s = float("inf")  # trials end by steps (the study has the wall-clock budget)
        meta = run.run()
        trial.set_user_attr("wall_s", meta["wall_time_s"])
        trial.set_user_attr("env_steps_per_s", meta["env_steps_per_s"])
        trial.set_user_attr("best_validation_success", meta["best_validation_success"])
        trial.set_user_attr("last_validation_collided", meta["last_validation_collided"])
        return float(meta["last_validation_success"])

    t_start = time.perf_counter()
    try:
        study.optimize(objective, n_trials=args.trials, timeout=60.0 * args.budget_min)
    except KeyboardInterrupt:  # Ctrl-C: the finished trials are written (the one in flight is not)
        wall_s = round(time.perf_counter() - t_start, 1)
        study.set_user_attr("wall_s", wall_s)
        study.set_user_attr("interrupted", True)
        if any(t.state.name == "COMPLETE" for t in study.trials):
            write_outputs(study, zoo, out, args, wall_s, path, _validation_count(ours))
        print(f"wpmpc-tune: interrupted: the finished trials are in {out}/", file=sys.stderr)
        return INTERRUPTED
    wall_s = round(time.perf_counter() - t_start, 1)
    study.set_user_attr("wall_s", wall_s)
    write_outputs(study, zoo, out, args, wall_s, path, _validation_count(ours))
    return 0


def resummarize(out: str, config: str | None = None) -> None:
    """Rewrite ``summary.md``, ``trials.csv`` and ``best.yaml`` from an existing ``study.db``:
    the arguments and wall time from the study's attributes (studies before they were recorded:
    read back from the old summary's text)."""
    import re

    import optuna

    folder = Path(out)
    study = optuna.load_study(study_name="ppo", storage=f"sqlite:///{folder / 'study.db'}")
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
    names = list(SPACE)
    with open(out / "trials.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["trial", "state", "validation_success", "last_reported_step", *names, "wall_s"])
        for t in trials:
            step = max(t.intermediate_values) if t.intermediate_values else ""
            value = t.value if t.value is not None else (t.intermediate_values[step] if step != "" else "")
            w.writerow([t.number, t.state.name, value, step, *[t.params.get(k, "") for k in names],
                        t.user_attrs.get("wall_s", "")])
    done = [t for t in trials if t.state == optuna.trial.TrialState.COMPLETE]
    lines = ["# PPO hyperparameter search (Optuna)", "",
             f"Produced by `python -m experiments.tune --config {args.config} --trials {args.trials} "
             f"--steps {args.steps} --budget-min {args.budget_min:g} --out {args.out}`; the study is "
             "`study.db` beside this file.", "",
             f"Objective: validation success (the file's {validation_count} validation missions) of the policy after "
             f"{args.steps:,} env steps of a training run with everything else as in `{args.config}` "
             "as it was when the study ran (seed 0; the linear schedules decay over the file's "
             "n_timesteps, as in a full run). "
             "Median pruning on the periodic validations; TPE sampler, seed "
             f"{args.sampler_seed}; trial 0 is that file's own values.", "",
             f"Trials: {len(trials)} ({len(done)} complete, "
             f"{sum(t.state == optuna.trial.TrialState.PRUNED for t in trials)} pruned) in "
             f"{wall_s / 60:.1f} min on {platform.machine()} with {os.cpu_count()} CPUs.", "",
             "Complete trials first (by their final validation success), then pruned ones (by the last "
             "validation before the pruning, at the step given). Wall time is per trial, on a "
             "machine shared with other work: compare it between trials only roughly.", "",
             "| rank | trial | state | validation success | " + " | ".join(names) + " | wall s | env steps/s |",
             "|---:|---:|---|---:|" + "---:|" * len(names) + "---:|---:|"]

    def key(t: Any) -> tuple[int, float]:
        complete = t.state == optuna.trial.TrialState.COMPLETE
        last = t.intermediate_values[max(t.intermediate_values)] if t.intermediate_values else -1.0
        return (1 if complete else 0, float(t.value) if complete else float(last))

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
                     + f" | {t.user_attrs.get('wall_s', '')} | {t.user_attrs.get('env_steps_per_s', '')} |")
    if done:
        best = study.best_trial
        lines += ["", f"Best: trial {best.number}, validation success {best.value:.3f} "
                  f"(trial 0, the file's values: "
                  f"{trials[0].value if trials[0].value is not None else 'pruned'}). "
                  "`best.yaml` is the training file with its values."]
        data = yaml.safe_load(open(path))
        data[ENV_ID] = apply(zoo, best.params)
        (out / "best.yaml").write_text(
            f"# {args.config} with the values of trial {best.number} of {out / 'study.db'}\n"
            + yaml.safe_dump(data, sort_keys=False))
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    sys.exit(main())
