"""Compute per step of the safety filter against the predictive MPC, same solver, same run.

Each of the first ``--missions`` missions of the filter's tuning set
(``configs/scenarios/filter_tune.yaml``) is flown by the predictive MPC and by the chosen PPO
run under the filter (``agents.SafetyFilter``, its defaults), one single env each, missions
interleaved so that both see the same machine state; every ``predict()`` is timed. Reported per
solver (DAQP, the filter's default, and OSQP): the median and p95 over all steps, and over the
steps with an obstacle block active (the MPC's plan constrained by a separating plane: its
costly steps), for the MPC, the filter's constraint side (its QP work: the call minus the
policy's forward pass) and the filter's whole call; and the ratios of the medians.

Two MPC baselines: the MPC alone, and the MPC after the policy's forward pass (the same MPC on
the same missions, its path and QPs unchanged, with the filtered policy's ``predict()`` on the
observation's policy part run, untimed, before each of its steps, as in the filter's call).
Why the second: a forward pass of the policy before each step slows the QP work after it (the
network's weights and torch's code displace the MPC's data and code from the caches, our
reading; the slowdown stays with torch on one thread, so it is not torch's threads): the table's
two MPC columns. The filter's constraint side always runs after such a pass, so only the second
baseline compares the two QP sides in the same machine state. Both ratios are reported.

    python -m benchmarks.safety_filter [--missions 20] [--out results/benchmarks_safety_filter.md]
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401
from agents import LearnedAgent, MPCAgent, SafetyFilter
from agents.envinfo import config_path_of, env_config_of
from agents.mpc.config import layered_config
from agents.mpc.status import FaceReason
from experiments.evaluation.scenarios import scenario_set
from wpmpc_gym.files import write_atomic
from wpmpc_gym.observation import obs_dim

TUNE = "configs/scenarios/filter_tune.yaml"


def _fly_mpc(sc, base, solver: str, ppo: LearnedAgent | None = None) -> tuple[list[float], list[bool]]:
    """The predictive MPC's steps; with ``ppo``, each after that policy's forward pass (untimed)
    on the policy part of an env that also carries the paper observation, as the filter's env."""
    extra = {} if ppo is None else {**ppo.env_overrides, "append_paper_observation": True}
    env = gym.make("WaypointQuad-v0", config=str(base) if base else None, **{**sc.env, **extra},
                   vehicle=sc.vehicle)
    cfg = env_config_of(env)
    paper = dataclasses.replace(cfg, observation="paper", append_paper_observation=False)
    agent = MPCAgent(paper, layered_config(config_path_of(env), {"avoidance": "predictive", "solver": solver}))
    policy = None if ppo is None else ppo.for_env(env, policy_part=True)
    dim = obs_dim(cfg.max_obstacle_faces, "paper", cfg.observed_obstacles)
    obs, _ = env.reset(seed=sc.seed)
    agent.reset()
    times, active = [], []
    while True:
        if policy is not None:
            policy.predict(obs[:policy.input_dim])  # the filter's forward pass, untimed
        t0 = time.perf_counter()
        a, _ = agent.predict(obs[obs.shape[0] - dim:])
        times.append(time.perf_counter() - t0)
        active.append(agent.last_plans[0].face_reason == FaceReason.PLANES)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            return times, active


def _fly_filter(sc, base, ppo: LearnedAgent, solver: str) -> tuple[list[float], list[float], list[bool]]:
    env = gym.make("WaypointQuad-v0", config=str(base) if base else None,
                   **{**sc.env, **ppo.env_overrides}, append_paper_observation=True, vehicle=sc.vehicle)
    f = SafetyFilter.for_env(ppo.for_env(env, policy_part=True), env, solver=solver)
    obs, _ = env.reset(seed=sc.seed)
    f.reset()
    total, qp, active = [], [], []
    while True:
        t0 = time.perf_counter()
        a, _ = f.predict(obs)
        total.append(time.perf_counter() - t0)
        qp.append(float(f.mpc.last_row_times_s[0]))  # the constraint side: the MPC's row time
        active.append(f.mpc.last_plans[0].face_reason == FaceReason.PLANES)
        obs, _, term, trunc, _ = env.step(a)
        if term or trunc:
            return total, qp, active


def _stats(x: list[float]) -> tuple[float, float]:
    a = 1e3 * np.asarray(x)
    return (float(np.median(a)), float(np.percentile(a, 95))) if len(a) else (float("nan"),) * 2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--missions", type=int, default=20)
    ap.add_argument("--run", default=None, help="the PPO run (default: results/ppo/CHOSEN)")
    ap.add_argument("--out", default=None, help="also write the table here (markdown)")
    args = ap.parse_args(argv)
    from experiments.studies.compare import chosen_seed

    run = args.run or f"results/ppo/seed{chosen_seed(Path('results/ppo'))}"
    ppo = LearnedAgent.load(run)
    sset = scenario_set(TUNE)
    scenarios = sset.scenarios[:args.missions]
    lines = ["# Safety filter: compute per step against the predictive MPC", "",
             f"`python -m benchmarks.safety_filter --missions {args.missions}` on {platform.machine()} "
             f"({platform.processor() or 'cpu'}), {len(scenarios)} missions of `{TUNE}`, one env each, "
             f"missions interleaved; the filter wraps `{run}`. Times in ms per step: median / p95.", "",
             "| solver | steps | MPC | MPC after the policy's pass | filter, constraint side | filter, whole call | "
             "ratio constraint / MPC | ratio constraint / MPC after the pass | ratio whole / MPC |",
             "|---|---|---|---|---|---|---|---|---|"]
    for solver in ("daqp", "osqp"):
        m_t, m_a, p_t, f_t, f_q, f_a = [], [], [], [], [], []
        for sc in scenarios:
            t, a = _fly_mpc(sc, sset.base, solver)
            m_t += t
            m_a += a
            t, a_p = _fly_mpc(sc, sset.base, solver, ppo)
            if a_p != a:  # the same MPC on the same mission: the same path and QPs
                raise RuntimeError(f"the MPC after the policy's pass flew another path on {sc.seed}")
            p_t += t
            t, q, a = _fly_filter(sc, sset.base, ppo, solver)
            f_t += t
            f_q += q
            f_a += a
        for name, sel_m, sel_f in (("all", None, None), ("obstacle active", np.array(m_a), np.array(f_a))):
            mt = np.asarray(m_t) if sel_m is None else np.asarray(m_t)[sel_m]
            pt = np.asarray(p_t) if sel_m is None else np.asarray(p_t)[sel_m]
            ft = np.asarray(f_t) if sel_f is None else np.asarray(f_t)[sel_f]
            fq = np.asarray(f_q) if sel_f is None else np.asarray(f_q)[sel_f]
            (m50, m95), (p50, p95), (q50, q95), (t50, t95) = (_stats(list(x)) for x in (mt, pt, fq, ft))
            lines.append(f"| {solver}, {name} steps | {len(mt)} / {len(ft)} | {m50:.3f} / {m95:.3f} | "
                         f"{p50:.3f} / {p95:.3f} | {q50:.3f} / {q95:.3f} | {t50:.3f} / {t95:.3f} | "
                         f"{q50 / m50:.2f} | {q50 / p50:.2f} | {t50 / m50:.2f} |")
    lines += ["", "Steps: the MPC's / the filter's (the filter flies the policy's path, not the MPC's). "
              "The constraint side is the filter's QP work (its MPC's row time); the whole call adds the "
              "policy's forward pass of one row (in a batched evaluation that cost is shared by the batch). "
              "The MPC after the policy's pass: the MPC's own steps (the same path and QPs as the MPC "
              "column), each timed after the filtered policy's forward pass on the same observation, "
              "untimed: the machine state the filter's constraint side runs in (module docstring).",
              ""]
    text = "\n".join(lines)
    print(text)
    if args.out:
        write_atomic(Path(args.out), text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
