"""Compute cost of the MPC with several obstacles in range against one, same solver, same inputs.

A corridor of 8 boxes (0.6 m, 0.8 m apart, alternating 1.3 m either side of a 12 m straight leg) is flown
once by the predictive MPC avoiding all 8 (DAQP); its observations are recorded. Each agent
below then replays that same observation sequence (a fresh agent per repeat, warm starts as in
flight): the MPC avoiding every observed obstacle (8 row blocks: per-step planes and terminal
rows each) and the MPC avoiding the nearest only (``obstacles_used: 1``, one block), for the
predictive mode and the paper's rule. Reports the median and p95 of every predict() call, over
all steps and over the steps with all 8 obstacles within the predictive mode's activation
distance, and the ratio of the medians (same run, repeats interleaved).

    python -m benchmarks.mpc_obstacles [--repeats 5] [--out results/benchmarks_mpc_obstacles.md]
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent
from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym import observation as ob
from wpmpc_gym.files import write_atomic

K = 8


def corridor_env() -> gym.Env:
    """The 8-box corridor: boxes of 0.6 m centred 1.3 m either side of y = 0, x = 1.5 .. 7.1 m."""
    boxes = []
    for k in range(K):
        x, y = 1.5 + 0.8 * k, (1.3 if k % 2 == 0 else -1.3)
        boxes.append({"box_min_m": [x - 0.3, y - 0.3, 1.7], "box_max_m": [x + 0.3, y + 0.3, 2.3]})
    return gym.make("WaypointQuad-v0", config="paper", waypoints=[[0, 0, 2], [12, 0, 2]],
                    obstacles=boxes, max_obstacles=K, observed_obstacles=K, reference_speed=2.0,
                    time_limit_s=15.0)


def record(env: gym.Env) -> list[np.ndarray]:
    """The observations of one flight by the predictive MPC avoiding all 8 obstacles."""
    agent = MPCAgent.from_env(env, avoidance="predictive", solver="daqp")
    obs, _ = env.reset(seed=0)
    seen = [obs]
    while True:
        a, _ = agent.predict(obs, episode_start=np.array([len(seen) == 1]))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
        seen.append(obs)
    if info["inside_obstacle"]:
        raise RuntimeError("the recording flight entered an obstacle")
    return seen


def in_range(agent: MPCAgent, o: np.ndarray) -> int:
    """Observed obstacles within the predictive mode's activation distance at this speed."""
    v = o[ob.OBS_VELOCITY]
    reach = agent._activation_distance(math.sqrt(float(v @ v)))
    count = 0
    for s in range(K):
        to0, has, _ = ob.obstacle_slot(s, agent.F)
        if o[has] > 0 and np.linalg.norm(o[to0:to0 + 3]) <= reach:
            count += 1
    return count


def replay(env: gym.Env, observations: list[np.ndarray], **mpc) -> np.ndarray:
    """predict() wall time (ms) of a fresh agent at every recorded observation."""
    agent = MPCAgent.from_env(env, solver="daqp", **mpc)
    times = np.empty(len(observations))
    for k, o in enumerate(observations):
        t0 = time.perf_counter()
        agent.predict(o, episode_start=np.array([k == 0]))
        times[k] = time.perf_counter() - t0
    return 1e3 * times


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5, help="replays per agent, interleaved")
    add_report_arguments(ap, "results/benchmarks_mpc_obstacles.md")
    args = parse_report_args(ap, argv)
    env = corridor_env()
    observations = record(env)
    probe = MPCAgent.from_env(env, avoidance="predictive", solver="daqp")
    n_in = np.array([in_range(probe, o) for o in observations])
    full = n_in == K
    variants = [("predictive", "every obstacle (8 blocks)", {"avoidance": "predictive"}),
                ("predictive", "nearest only (1 block)", {"avoidance": "predictive", "obstacles_used": 1}),
                ("paper rule", "every obstacle (8 blocks)", {"perception_radius_m": 1.0}),
                ("paper rule", "nearest only (1 block)", {"perception_radius_m": 1.0, "obstacles_used": 1})]
    samples: dict[int, list[np.ndarray]] = {i: [] for i in range(len(variants))}
    for _ in range(args.repeats):  # interleaved: drift of the machine hits every variant alike
        for i, (_, _, mpc) in enumerate(variants):
            samples[i].append(replay(env, observations, **mpc))
    lines = ["# MPC predict() time with 8 obstacles in range against one (DAQP)", "",
             f"Produced by `python -m benchmarks.mpc_obstacles --repeats {args.repeats}` on "
             f"{platform.machine()} ({platform.processor() or 'cpu'}), nothing else running: the "
             f"8-box corridor of the module docstring, {len(observations)} recorded steps replayed "
             f"{args.repeats} times per agent (interleaved); {int(full.sum())} steps have all 8 obstacles "
             f"within the activation distance (mean {n_in.mean():.1f} in range). Wall time is "
             "machine-dependent; the ratios are the result.", "",
             "| mode | obstacles avoided | median [ms] | p95 [ms] | median, all 8 in range [ms] | "
             "ratio to nearest only (all steps) | ratio, all 8 in range |",
             "|---|---|---|---|---|---|---|"]
    meds = {}
    for i in range(len(variants)):
        t = np.concatenate(samples[i])
        tf = np.concatenate([s[full] for s in samples[i]])
        meds[i] = (float(np.median(t)), float(np.median(tf)) if tf.size else math.nan, float(np.percentile(t, 95)))
    for i, (mode, what, _) in enumerate(variants):
        base = meds[i + 1] if i % 2 == 0 else meds[i]
        med, med_f, p95 = meds[i]
        lines.append(f"| {mode} | {what} | {med:.3f} | {p95:.3f} | {med_f:.3f} | {med / base[0]:.2f} | "
                     f"{med_f / base[1]:.2f} |")
    text = "\n".join(lines) + "\n"
    write_atomic(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
