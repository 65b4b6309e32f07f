"""Speed benchmark: env throughput (single and batched) and MPC time per step, with the naive
alternatives each replaces, measured in the same run. Prints and writes results/benchmarks.md.

    python -m benchmarks.run            # about a minute
    python -m benchmarks.run --quick    # a few seconds, for CI
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401
from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym.files import write_atomic

REPEATS = 5


def _rate(step, seconds: float) -> float:
    """Calls of step() per wall second: the median of REPEATS runs of seconds / REPEATS each
    (after a warm-up), so that a burst of load from elsewhere on the machine does not decide it."""
    for _ in range(3):
        step()
    rates = []
    for _ in range(REPEATS):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / REPEATS:
            step()
            n += 1
        rates.append(n / (time.perf_counter() - t0))
    return float(np.median(rates))


def single_env_rate(seconds: float) -> float:
    env = gym.make("WaypointQuad-v0")  # with gym.make's default wrappers
    env.reset(seed=0)
    a = np.array([0.2, 0.1, 9.9])

    def step():
        *_, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()

    return _rate(step, seconds)


def batched_rate(n: int, seconds: float) -> float:
    venv = gym.make_vec("WaypointQuad-v0", num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    a = np.tile([0.2, 0.1, 9.9], (n, 1))
    return n * _rate(lambda: venv.step(a), seconds)


def sync_rate(n: int, seconds: float) -> float:
    venv = gym.make_vec("WaypointQuad-v0", num_envs=n, vectorization_mode="sync")
    venv.reset(seed=0)
    a = np.tile([0.2, 0.1, 9.9], (n, 1))
    return n * _rate(lambda: venv.step(a), seconds)


def mpc_times(solver: str, fresh_setup: bool = False, steps: int = 400) -> np.ndarray:
    """Per-step wall time (s) of the whole predict() over the paper's trajectory 1 at v = 4 m/s,
    beta = 1 m (obstacle rows active). ``fresh_setup``: a new agent (QP set up) every step."""
    from agents.mpc import MPCAgent

    env = gym.make("WaypointQuad-v0", reference_speed=4.0, dtype="float64")
    agent = MPCAgent.from_env(env, solver=solver)
    obs, _ = env.reset(seed=0)
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        if fresh_setup and agent.qps:
            agent.qps[0].reset()  # a freshly set-up QP (as built anew), memory kept
        a, _ = agent.predict(obs)
        times.append(time.perf_counter() - t0)
        obs, *_ , term, trunc, _ = env.step(a)
        if term or trunc:
            break
    return np.array(times)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short timings (a few seconds), for CI")
    add_report_arguments(ap, "results/benchmarks.md")
    args = parse_report_args(ap, argv)
    sec = 0.3 if args.quick else 3.0
    T = 0.1
    rows = []
    single = single_env_rate(sec)
    rows.append(("single env, gym.make (default wrappers)", 1, single))
    batched = {}
    for n in (1, 16, 256):
        batched[n] = batched_rate(n, sec)
        rows.append(("batched VectorEnv", n, batched[n]))
    sync = {n: sync_rate(n, sec) for n in (16,) if True}
    rows.append(("gymnasium SyncVectorEnv over single envs (naive)", 16, sync[16]))
    steps = 60 if args.quick else 400
    mpc = {s: mpc_times(s, steps=steps) for s in ("osqp", "daqp")}
    fresh = mpc_times("osqp", fresh_setup=True, steps=min(steps, 100))

    def ms(a):
        return f"{1e3 * np.median(a):.3f} | {1e3 * np.percentile(a, 95):.3f} | {1e3 * a.max():.3f}"

    lines = [
        "# Benchmarks",
        "",
        f"Produced by `python -m benchmarks.run{' --quick' if args.quick else ''}` on "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}. Physics at 1 kHz "
        "(100 RK4 steps of the full 6-DOF model with the inner loop per control step, T = 0.1 s). "
        f"Throughputs are the median of {REPEATS} runs; the default mission (trajectory 1 with its "
        "cube, one constant action, autoreset on episode end).",
        "",
        "## Environment throughput",
        "",
        "| env | vehicles | control steps / s | simulated s / wall s |",
        "|---|---|---|---|",
    ]
    for name, n, r in rows:
        lines.append(f"| {name} | {n} | {r:,.0f} | {r * T:,.0f} |")
    lines += [
        "",
        f"Batched at 16 vs SyncVectorEnv at 16: **{batched[16] / sync[16]:.1f}x**. "
        f"Batched at 256 vs 1: {batched[256] / batched[1]:.1f}x.",
        "",
        "## MPC agent, whole predict() per step (paper trajectory 1, v = 4 m/s, beta = 1 m)",
        "",
        "| variant | steps | median [ms] | p95 [ms] | max [ms] | real-time factor (T / median) |",
        "|---|---|---|---|---|---|",
    ]
    for s, a in mpc.items():
        lines.append(f"| {s}, set up once, warm-started | {len(a)} | {ms(a)} | {T / np.median(a):,.0f}x |")
    lines.append(f"| osqp, QP set up afresh every step (naive) | {len(fresh)} | {ms(fresh)} | "
                 f"{T / np.median(fresh):,.0f}x |")
    lines += ["", f"OSQP set up once vs afresh: **{np.median(fresh) / np.median(mpc['osqp']):.1f}x** "
              f"faster (median). DAQP vs OSQP: {np.median(mpc['osqp']) / np.median(mpc['daqp']):.1f}x.", ""]
    text = "\n".join(lines)
    print(text)
    write_atomic(args.out, text)


if __name__ == "__main__":
    main()
