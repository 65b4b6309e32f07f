"""The horizontal thrust each agent realizes against the thrust box it commands in:
``results/robustness/thrust_authority.md``.

    python -m experiments.studies.thrust_authority [--missions 20]

The env clips the *commanded* thrust vector f_bar to the box of eq. (5) (Table 1: +-1 N
horizontally); the rotors then produce T along the body z axis, which lags the commanded
direction through the attitude loop. A policy that switches the vertical command between its
extremes while the vehicle is still tilted from the last one realizes horizontal thrust far
beyond the box (20 N along a 20 degree tilt is 6.8 N sideways). This study measures it, per
agent, on the first missions of the robustness grid's nominal and 1.0 N push cells: over every
control step, the larger of |f_x| and |f_y| of ``info["thrust_realized_n"]`` (the rotors' thrust
vector at the end of the step, G), its median, 95th percentile and maximum, and the share of
steps beyond 1.05 N.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401

CELLS = {"nominal": {}, "push 1.0 N": {"push_force_n": 1.0}}
SEED0 = 940000  # the robustness grid's missions (configs/scenarios/robustness.yaml)


def realized(agent_name: str, extra: dict, missions: int) -> np.ndarray:
    from agents import LearnedAgent, MPCAgent

    from .compare import chosen_seed

    ppo = None
    if agent_name == "PPO":
        ppo = LearnedAgent.load(f"results/ppo/seed{chosen_seed(Path('results/ppo'))}")
    out = []
    for seed in range(SEED0, SEED0 + missions):
        kw = dict(config="paper", random_mission=True, initial_position_noise_m=0.2,
                  mission_options={"p_disturbance": 0.0}, **extra)
        env = gym.make("WaypointQuad-v0", **kw, **(ppo.env_overrides if ppo else {"dtype": "float64"}))
        agent = ppo if ppo else MPCAgent.from_env(env, avoidance="predictive")
        obs, _ = env.reset(seed=seed)
        agent.reset()
        while True:
            a, _ = agent.predict(obs, deterministic=True)
            obs, _, term, trunc, info = env.step(a)
            out.append(float(np.max(np.abs(info["thrust_realized_n"][:2]))))
            if term or trunc:
                break
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--missions", type=int, default=20)
    ap.add_argument("--out", default="results/robustness/thrust_authority.md")
    args = ap.parse_args(argv)
    rows = []
    for cell, extra in CELLS.items():
        for name in ("predictive MPC", "PPO"):
            h = realized("PPO" if name == "PPO" else "MPC", extra, args.missions)
            rows.append(f"| {cell} | {name} | {len(h):,} | {np.median(h):.2f} | {np.percentile(h, 95):.2f} | "
                        f"{h.max():.2f} | {100.0 * np.mean(h > 1.05):.1f} |")
            print(rows[-1], flush=True)
    lines = ["# Realized horizontal thrust against the commanded box", "",
             f"Produced by `python -m experiments.studies.thrust_authority --missions {args.missions}` "
             "(its docstring): the first missions of the robustness grid's cells, seeds "
             f"{SEED0}-{SEED0 + args.missions - 1}; the box allows 1 N on each horizontal axis.", "",
             "| cell | agent | control steps | median max(abs f_x, abs f_y) [N] | 95th percentile | max | "
             "steps beyond 1.05 N [%] |", "|---|---|---|---|---|---|---|", *rows, ""]
    from wpmpc_gym.files import write_atomic

    write_atomic(Path(args.out), "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
