"""Fine-tuning the shipped PPO policy with the safety filter in the loop: ``finetune.md``.

    python -m experiments.studies.filter_finetune [--workers 2] [--out results/safety_filter]

after the runs it reads (each ``python -m experiments.train --config configs/ppo/<file> --seeds 0
--out results/safety_filter/<name>``; ``RUNS``): the shipped policy fine-tuned from
``results/ppo/seed3`` (``wpmpc.init_from``) under the filter's defaults with the filter's changes
charged in the reward (``ppo_finetune_filtered.yaml``), the same with PPO's action std capped at
0.3 (``ppo_finetune_filtered_std.yaml``: the shipped policy's std is 2.4 in normalized units, so
the uncapped run's filter mostly changed exploration noise), the capped run with w = 5
(``ppo_finetune_filtered_w5.yaml``), and the control, the same
fine-tuning without the filter (``ppo_finetune.yaml``). Each policy (the starting one too) flies

* the 256 validation missions of its training file (seeds 200000-200255, the training
  distribution), under the filter: the choice among them is made here, never on held-out
  missions; the rule: the most successful, then the fewest changed steps;
* the held-out random missions of the comparison (``random_heldout`` and ``random_untouched``,
  seeds 100000-100299) alone and under the filter: what issue 35's held-out targets read
  (changed steps < 5 %, time to the last waypoint within 5 % of the policy's alone).

The table gives success / collided in %, the share of steps the filter changed (and of them the
stall rule's takeovers), and the median time to the last waypoint.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..evaluation.report import success
from ..evaluation.runner import Episode, evaluate
from ..evaluation.scenarios import scenario_set

#: The runs compared: (label, run folder under --out or the shipped run, training file).
RUNS = (("shipped PPO (seed 3), the starting point", "results/ppo/seed3", None),
        ("fine-tuned with the filter in the loop, changes charged", "ppo_finetune_filtered/seed0",
         "configs/ppo/ppo_finetune_filtered.yaml"),
        ("fine-tuned with the filter in the loop, changes charged, std capped at 0.3",
         "ppo_finetune_filtered_std/seed0", "configs/ppo/ppo_finetune_filtered_std.yaml"),
        ("fine-tuned with the filter in the loop, changes charged x10, std capped at 0.3",
         "ppo_finetune_filtered_w5/seed0", "configs/ppo/ppo_finetune_filtered_w5.yaml"),
        ("fine-tuned without the filter (control)", "ppo_finetune/seed0", "configs/ppo/ppo_finetune.yaml"))
HELDOUT = ("configs/scenarios/random_heldout.yaml", "configs/scenarios/random_untouched.yaml")


def validation_under_filter(run: Path, config: str) -> dict:
    """The run's chosen policy on its training file's validation missions under the filter
    (``experiments.training.train.validate_policy``), with the run's normalization; the files
    checked against the run's fingerprints first."""
    from stable_baselines3 import PPO

    from agents.learned import check_fingerprints

    from ..training.train import Trainer, load_config, read_normalization, read_run, validate_policy

    files = [run / "model.zip", run / "vecnormalize.pkl"]
    check_fingerprints(read_run(run / "run.yaml"), run / "run.yaml", files)
    zoo, ours, path = load_config(config)
    trainer = Trainer(zoo, ours, path, 0, run, None, None)
    model = PPO.load(str(files[0]), device="cpu")
    norm = read_normalization(files[1])
    start, count = ours.validation_range()
    return validate_policy(model, norm, trainer.validation_env, start, count, safety_filter={})


def held_out(spec: str, workers: int) -> list[Episode]:
    eps: list[Episode] = []
    for f in HELDOUT:
        eps += evaluate(scenario_set(f), spec, progress=False, workers=workers)
    return eps


def row_of(eps: list[Episode]) -> dict[str, float]:
    m = [e.metrics for e in eps]
    steps = sum(int(x["steps"]) for x in m)
    out = {"success": 100.0 * float(np.mean([success(x) for x in m])),
           "collided": 100.0 * float(np.mean([bool(x["collision"]) for x in m])),
           "time": statistics.median(float(x["time_to_last_waypoint_s"]) for x in m
                                     if np.isfinite(float(x["time_to_last_waypoint_s"])))}
    changed = [float(x["filter_intervention_steps"]) for x in m]
    if all(np.isfinite(changed)):
        out["changed"] = 100.0 * sum(changed) / steps
        out["takeover"] = 100.0 * sum(float(x["filter_takeover_steps"]) for x in m) / steps
    return out


def finetune(out: Path, workers: int) -> int:
    import yaml

    from wpmpc_gym.files import write_atomic

    runs = [(label, Path(folder) if folder.startswith("results/") else out / folder, config)
            for label, folder, config in RUNS]
    missing = [str(run) for _, run, _ in runs if not (run / "run.yaml").is_file()]
    if missing:  # before any flight
        print(f"{', '.join(missing)}: no run (train it first: the module docstring)", file=sys.stderr)
        return 2
    lines, chosen = [], None
    for label, run, config in runs:
        meta: dict[str, Any] = yaml.safe_load((run / "run.yaml").read_text())
        cfg = config or str(meta["config_file"])
        val = validation_under_filter(run, cfg)
        alone, under = row_of(held_out(str(run), workers)), row_of(held_out(f"filtered:{run}", workers))
        flt = meta.get("safety_filter") or {}
        eps, col = meta.get("training_episodes", 0), meta.get("training_episodes_collided", 0)
        train = ("-" if config is None else
                 f"{meta['env_steps']:,} / {float(meta['wall_time_s']) / 60:.1f} / {100.0 * col / max(eps, 1):.2f} / "
                 + (f"{100.0 * flt['interventions'] / max(flt['steps'], 1):.1f}" if flt else "-"))
        key = (val["success"], -val["changed"])
        if chosen is None or key > chosen[0]:
            chosen = (key, label)
        lines.append(f"| {label} | {train} | {100 * val['success']:.1f} / {100 * val['collided']:.1f} / "
                     f"{100 * val['changed']:.2f} | {alone['success']:.1f} / {alone['collided']:.1f} / "
                     f"{alone['time']:.2f} | {under['success']:.1f} / {under['collided']:.1f} / "
                     f"{under['changed']:.2f} ({under['takeover']:.2f}) / {under['time']:.2f} | "
                     f"{100.0 * (under['time'] / alone['time'] - 1.0):+.1f} |")
        print(lines[-1], flush=True)
    assert chosen is not None
    text = ["# Fine-tuning the shipped PPO with the safety filter in the loop", "",
            "Produced by `python -m experiments.studies.filter_finetune` (see its docstring). Training: "
            "env steps / wall minutes / training episodes that collided [%] / steps the filter changed "
            "in training [%]. Validation: the chosen policy (`model.zip`) under the filter on its "
            "training file's 256 validation missions: success / collided / changed steps [%]. Held "
            "out: `random_heldout` and `random_untouched` (300 missions): alone, success / collided / "
            "median time to the last waypoint [s]; under the filter, success / collided / changed "
            "steps [%] (of them the stall rule's takeovers) / median time [s]; and the filtered time "
            "against the same policy alone.", "",
            "| policy | training | validation under the filter | held out alone | held out under the "
            "filter | time under the filter vs alone [%] |", "|---|---|---|---|---|---|", *lines, "",
            f"Best on validation (most successful, then fewest changed steps): **{chosen[1]}**; "
            "whether it replaces the shipped policy under the filter is argued in "
            "`results/safety_filter/README.md`.", ""]
    write_atomic(out / "finetune.md", "\n".join(text))
    print("\n".join(text))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default="results/safety_filter")
    args = ap.parse_args(argv)
    return finetune(Path(args.out), args.workers)


if __name__ == "__main__":
    sys.exit(main())
