"""Training throughput: env steps per wall second of one training run, and where the time goes.

    python -m benchmarks.training                   # PPO, 2 minutes; writes results/benchmarks_training.md
    python -m benchmarks.training --config configs/sac/sac.yaml --minutes 1 --out /tmp/sac.md
    python -m benchmarks.training --busy-core --out results/benchmarks_training_busy.md   # beside another job

Runs ``experiments.training.train`` with a shipped config (its seed 99 into a temporary folder, never a
shipped run) for ``--minutes`` and reports what the run measured: env steps per second and the
split of the wall time between collecting rollouts (the batched env and the policy's forward
passes), updating the networks, and validating. Run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile

from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym.files import write_atomic


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--config", default="configs/ppo/ppo.yaml", help="training config")
    ap.add_argument("--minutes", type=float, default=2.0, help="wall-clock budget of the run (> 0)")
    ap.add_argument("--torch-threads", type=int, default=None,
                    help="override the config's torch_threads (>= 1)")
    ap.add_argument("--busy-core", action="store_true",
                    help="hold one core with a busy process during the run (a machine with another job)")
    add_report_arguments(ap, "results/benchmarks_training.md")
    args = parse_report_args(ap, argv)
    if not args.minutes > 0:
        ap.error(f"--minutes must be > 0, got {args.minutes}")
    if args.torch_threads is not None and args.torch_threads < 1:
        ap.error(f"--torch-threads must be >= 1, got {args.torch_threads}")
    from experiments.training.train import train_seed

    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if args.busy_core else None
    try:
        with tempfile.TemporaryDirectory() as d:
            meta = train_seed(args.config, 99, os.path.join(d, "seed99"), budget_min=args.minutes,
                              torch_threads=args.torch_threads)
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    split = meta["time_split_s"]
    wall = float(meta["wall_time_s"])
    rows = [(k, v, 100.0 * v / wall) for k, v in split.items()]
    hp = meta["hyperparameters"]
    lines = ["# Training throughput", "",
             f"`python -m benchmarks.training --config {args.config} --minutes {args.minutes:g}"
             + (f" --torch-threads {args.torch_threads}" if args.torch_threads else "")
             + (" --busy-core" if args.busy_core else "") + "` on "
             f"{platform.machine()}, {os.cpu_count()} cores, torch {meta['machine']['torch']} with "
             f"{meta['machine']['torch_threads']} thread(s)"
             + (f" (updates by thread count: {meta['machine']['updates_by_torch_threads']})"
                if "updates_by_torch_threads" in meta["machine"] else "")
             + f"; {meta['algorithm']}, {hp.get('n_envs')} batched envs"
             + ("; one core held by a busy process throughout" if args.busy_core else "") + ".", "",
             f"**{meta['env_steps_per_s']:,.0f} env steps per wall second** ({meta['env_steps']:,} steps in "
             f"{wall:.0f} s, validation included).", "",
             "| part | wall [s] | share [%] |", "|---|---|---|",
             *[f"| {k} | {v:.1f} | {p:.0f} |" for k, v, p in rows],
             f"| other (callbacks, logging, start) | {wall - sum(split.values()):.1f} | "
             f"{100 * (wall - sum(split.values())) / wall:.0f} |", ""]
    text = "\n".join(lines)
    print(text)
    write_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
