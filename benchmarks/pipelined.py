"""Pipelined PPO against plain PPO: seconds per training iteration on this machine.

    python -m benchmarks.pipelined                      # about 2 minutes; writes results/benchmarks_pipelined.md
    python -m benchmarks.pipelined --iterations 10 --repeats 1 --out /tmp/p.md

One iteration is a rollout of the shipped file's 256 envs x 64 steps and one update (4 epochs of
2048-sample minibatches), flown by a shipped PPO run's policy with its VecNormalize statistics
(``--run``, default ``results/ppo/seed2``), so that the episodes (and their resets) are those
of a trained policy. Measured, alternating, ``--repeats`` times each:

* plain PPO (SB3), torch on 2 threads and on 1: the rollout (``collect_rollouts``) and the
  update (``train``) timed apart, their sum the iteration;
* ``experiments.training.pipelined.PipelinedPPO`` on 1 torch thread (the rollout in a worker process on
  the other core): the time between consecutive updates' starts, and the update alone.

Medians over the iterations after a warm-up, then over repeats. The learning-rate schedule and
``target_kl`` are the loaded run's; no results are kept. Run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import statistics
import time
from pathlib import Path
from typing import Any

from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym.files import write_atomic

WARMUP = 3
CONFIG = "configs/ppo/ppo.yaml"


def _env(run: str, seed: int) -> Any:
    """The shipped file's training env (seeded) under the run's VecNormalize statistics."""
    from stable_baselines3.common.vec_env import VecNormalize

    from experiments.training.train import _training_env, load_config

    zoo, _, _ = load_config(CONFIG)
    kw = dict(zoo["env_kwargs"])
    base = kw.pop("config", None)
    venv = _training_env(base, False, kw, int(zoo["n_envs"]), seed, None, float(zoo["gamma"]))
    return VecNormalize.load(str(Path(run) / "vecnormalize.pkl"), venv)


def _kwargs() -> dict:
    from experiments.training.train import load_config

    zoo, _, _ = load_config(CONFIG)
    return {"device": "cpu", "n_steps": int(zoo["n_steps"]), "batch_size": int(zoo["batch_size"]),
            "n_epochs": int(zoo["n_epochs"])}


def plain(run: str, threads: int, iterations: int) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList

    torch.set_num_threads(threads)
    venv = _env(run, 5)
    model = PPO.load(str(Path(run) / "model.zip"), env=venv, **_kwargs())
    model._setup_learn(10**9, None)
    cb = CallbackList([])
    cb.init_callback(model)
    rollout, update = [], []
    for k in range(WARMUP + iterations):
        t = time.perf_counter()
        model.collect_rollouts(venv, cb, model.rollout_buffer, model.n_steps)
        torch.set_num_threads(threads)  # the physics' OpenMP region resets it (experiments.training.train)
        t1 = time.perf_counter()
        model.train()
        t2 = time.perf_counter()
        if k >= WARMUP:
            rollout.append(t1 - t)
            update.append(t2 - t1)
    r, u = statistics.median(rollout), statistics.median(update)
    return {"rollout": r, "update": u, "iteration": r + u, "steps": model.n_steps * model.n_envs}


def pipelined(run: str, iterations: int) -> dict:
    import torch

    from experiments.training.pipelined import PipelinedPPO

    torch.set_num_threads(1)
    factory = functools.partial(_env, run, 5)
    model = PipelinedPPO.load(str(Path(run) / "model.zip"), env=factory(), env_factory=factory,
                              **_kwargs())
    starts, update = [], []
    train = model.train

    def timed() -> None:
        starts.append(time.perf_counter())
        train()
        update.append(time.perf_counter() - starts[-1])

    model.train = timed  # type: ignore[method-assign]
    steps = model.n_steps * model.n_envs
    model.learn(steps * (WARMUP + iterations + 1))
    gaps = [b - a for a, b in zip(starts[WARMUP:], starts[WARMUP + 1:])]
    return {"rollout": float("nan"), "update": statistics.median(update[WARMUP:]),
            "iteration": statistics.median(gaps), "steps": steps}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", default="results/ppo/seed2", help="a shipped PPO run folder")
    ap.add_argument("--iterations", type=int, default=20, help="timed iterations per measurement (>= 2)")
    ap.add_argument("--repeats", type=int, default=3, help="alternating repeats (>= 1)")
    add_report_arguments(ap, "results/benchmarks_pipelined.md")
    args = parse_report_args(ap, argv)
    if args.iterations < 2 or args.repeats < 1:
        ap.error(f"--iterations must be >= 2 and --repeats >= 1, got {args.iterations}, {args.repeats}")
    if not (Path(args.run) / "model.zip").is_file():
        ap.error(f"--run {args.run!r} holds no model.zip")
    runs: dict[str, list[dict]] = {"plain PPO, 2 torch threads": [], "plain PPO, 1 torch thread": [],
                                   "PipelinedPPO, 1 torch thread + worker": []}
    for _ in range(args.repeats):
        runs["plain PPO, 2 torch threads"].append(plain(args.run, 2, args.iterations))
        runs["PipelinedPPO, 1 torch thread + worker"].append(pipelined(args.run, args.iterations))
        runs["plain PPO, 1 torch thread"].append(plain(args.run, 1, args.iterations))

    def med(rows: list[dict], key: str) -> float:
        return statistics.median(r[key] for r in rows)

    base = med(runs["plain PPO, 2 torch threads"], "iteration")
    lines = ["# Pipelined PPO against plain PPO", "",
             f"`python -m benchmarks.pipelined --run {args.run} --iterations {args.iterations} "
             f"--repeats {args.repeats}` on {platform.machine()}, {os.cpu_count()} cores: seconds per "
             "training iteration (256 envs x 64 steps and one update of the shipped file), medians "
             f"of {args.iterations} iterations, then of {args.repeats} alternating repeats.", "",
             "| configuration | rollout [s] | update [s] | iteration [s] | per repeat [s] | env steps/s "
             "| vs plain, 2 threads |",
             "|---|---:|---:|---:|---|---:|---:|"]
    for name, rows in runs.items():
        it = med(rows, "iteration")
        r = med(rows, "rollout")
        each = " / ".join(f"{row['iteration']:.3f}" for row in rows)
        lines.append(f"| {name} | {'hidden' if r != r else f'{r:.3f}'} | {med(rows, 'update'):.3f} | "
                     f"{it:.3f} | {each} | {rows[0]['steps'] / it:,.0f} | {base / it:.2f}x |")
    lines += ["", "Pipelined: the rollout runs in the worker beside the update; the iteration is the "
              "time between consecutive updates' starts.", ""]
    text = "\n".join(lines)
    print(text)
    write_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
