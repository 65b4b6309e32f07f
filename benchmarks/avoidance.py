"""Compute cost of the MPC's predictive avoidance mode against the paper's rule, same solver.

Flies the held-out random missions (seeds 100000 + k) with each (solver, avoidance mode) and
reports the median and p95 of every predict() call, and the ratio to the paper rule's median.

    python -m benchmarks.avoidance [--missions 100] [--out results/avoidance_timing.md]
"""

from __future__ import annotations

import argparse
import platform

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent
from experiments import CONFIGS
from experiments.evaluation.cli import add_report_arguments, parse_report_args
from experiments.evaluation.runner import run_episode
from wpmpc_gym.files import write_atomic


def step_times(solver: str, mode: str, missions: int) -> np.ndarray:
    times: list[float] = []
    for k in range(missions):
        env = gym.make("WaypointQuad-v0", config=str(CONFIGS / "paper.yaml"), random_mission=True,
                       initial_position_noise_m=0.2)
        agent = MPCAgent.from_env(env, solver=solver, avoidance=mode)
        times += run_episode(env, agent, seed=100000 + k)["times"]
        env.close()
    return 1e3 * np.array(times)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--missions", type=int, default=100, help="held-out missions flown per (solver, mode)")
    add_report_arguments(ap, "results/avoidance_timing.md")
    args = parse_report_args(ap, argv)
    lines = ["# predict() time: predictive avoidance vs the paper's rule", "",
             f"Produced by `python -m benchmarks.avoidance --missions {args.missions}` on "
             f"{platform.machine()} ({platform.processor() or 'cpu'}), {args.missions} held-out "
             "missions (seeds 100000+), every step of every episode. Wall time: machine-dependent, "
             "+-30 % between runs here.", "",
             "| solver | mode | steps | median [ms] | p95 [ms] | max [ms] | median / paper's |",
             "|---|---|---|---|---|---|---|"]
    for solver in ("daqp", "osqp"):
        base = None
        for mode in ("paper", "predictive"):
            t = step_times(solver, mode, args.missions)
            med = float(np.median(t))
            base = med if base is None else base
            lines.append(f"| {solver} | {mode} | {len(t)} | {med:.3f} | {np.percentile(t, 95):.3f} | "
                         f"{t.max():.1f} | {med / base:.2f} |")
            print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    write_atomic(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
