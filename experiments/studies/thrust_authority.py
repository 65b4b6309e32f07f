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

Then, from the robustness grid's own episodes (``results/robustness/<agent>/episodes.csv``, the
100 missions of the 1.0 N push cell, flown by ``experiments.studies.robustness``), each agent's
success against the authority the push leaves in the box: 1 N minus the push's larger horizontal
component (the push's direction is drawn per episode; it is read back here by resetting the
cell's env with the mission's seed, the draw the grid flew). A push along an axis leaves the
box nothing on that axis to hold against it.
"""

from __future__ import annotations

import argparse
import functools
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


#: Bins of the authority the 1.0 N push leaves on its stronger axis, N: [low, high).
AUTHORITY_BINS = ((0.0, 0.05), (0.05, 0.1), (0.1, 0.2), (0.2, 0.3))
@functools.lru_cache(maxsize=1)
def _push_cell() -> tuple:
    """(base config, one scenario) of the grid's push 1.0 N cell, from its scenario file."""
    from ..evaluation.scenarios import load_scenarios
    from .robustness import SCENARIOS

    base, scenarios, _ = load_scenarios(SCENARIOS)
    return base, next(sc for sc in scenarios if sc.labels.get("cell") == "push 1.0 N")


def push_authority_left(seed: int) -> float:
    """1 N minus the larger horizontal component of the push the grid's 1.0 N cell draws for
    ``seed``: its env built from the scenario file as the evaluation builds it, then reset."""
    base, sc = _push_cell()
    env = gym.make("WaypointQuad-v0", config=str(base), **sc.env, vehicle=sc.vehicle)
    _, info = env.reset(seed=seed)
    return 1.0 - float(np.max(np.abs(np.asarray(info["push_n"])[:2])))


def authority_rows(grid: Path) -> list[str]:
    """Success per authority bin and agent, from the grid's push 1.0 N episodes."""
    from ..evaluation.report import read_episodes_csv, success
    from .robustness import SUMMARY

    rows: list[str] = []
    left: dict[int, float] = {}
    for folder, name in SUMMARY:
        path = grid / folder / "episodes.csv"
        if not path.is_file():
            continue
        eps = [r for r in read_episodes_csv(path) if r["cell"] == "push 1.0 N"]
        ok = np.array([success(r) for r in eps])
        a = np.array([left.setdefault(int(r["seed"]), push_authority_left(int(r["seed"]))) for r in eps])
        cells = []
        for lo, hi in AUTHORITY_BINS:
            m = (a >= lo) & (a < hi)
            cells.append(f"{int(ok[m].sum())} / {int(m.sum())}" if m.any() else "-")
        rows.append(f"| {name} | " + " | ".join(cells) + f" | {int(ok.sum())} / {len(ok)} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--missions", type=int, default=20)
    ap.add_argument("--out", default="results/robustness/thrust_authority.md")
    ap.add_argument("--grid", default="results/robustness", help="the robustness grid's agent folders")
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
    auth = authority_rows(Path(args.grid))
    if auth:
        lines += ["## The 1.0 N push cell by the authority the push leaves", "",
                  f"Missions succeeded / flown in the grid's push 1.0 N cell (`{args.grid}/<agent>/episodes.csv`), "
                  "by the authority the push leaves in the box on its stronger horizontal axis (1 N minus "
                  "that component; the push's direction drawn per episode, read back by a reset with "
                  "the mission's seed).", "",
                  "| agent | " + " | ".join(f"[{lo:.2f}, {hi:.2f}) N" for lo, hi in AUTHORITY_BINS) + " | all |",
                  "|---|" + "---|" * (len(AUTHORITY_BINS) + 1), *auth, ""]
    from wpmpc_gym.files import write_atomic

    write_atomic(Path(args.out), "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
