"""Where the cross-track error comes from: en route against the hold at the last waypoint.

    python -m experiments.hold --scenarios configs/scenarios/random_heldout.yaml \\
        --agent mpc --agent results/ppo/seed1 --out results/hold_phase.md

The comparison's cross-track RMS is taken over every control step of the 40 s episode, and most
of those steps come after the last waypoint (the hold), so an agent that circles w(q) scores a
large cross-track error however well it follows the legs. Per agent this flies the set's
missions one at a time (``runner.run_episode``) and reports, as medians over missions: the
cross-track RMS over the whole episode, en route (until w(q) is reached) and in the hold; the
hold's share of the steps; and the RMS distance to w(q) in windows of time since it was reached.
``mpc`` is the MPC with the predictive avoidance mode (the comparison's MPC); any other spec is an
agent spec of ``experiments.evaluation.evaluate``. Deterministic: a rerun writes the same file.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401  (registers the env)
from wpmpc_gym.files import write_atomic

from ..evaluation.agent_spec import make_agent_factory
from ..evaluation.runner import run_episode
from ..evaluation.scenarios import load_scenarios

#: Windows of time since w(q) was reached, s.
WINDOWS_S = ((0.0, 3.0), (3.0, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, 40.0))


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x ** 2))) if len(x) else float("nan")


def hold_metrics(scenario_file: str, spec: str, limit: int | None = None) -> dict[str, float]:
    """Medians over the set's missions (first ``limit``) of the quantities in the module docstring."""
    factory = make_agent_factory(spec, mpc_overrides={"avoidance": "predictive"} if spec == "mpc" else None)
    base, scenarios, _ = load_scenarios(scenario_file)
    rows: dict[str, list[float]] = {}
    for sc in scenarios[:limit]:
        env = gym.make("WaypointQuad-v0", config=str(base) if base else None,
                       **{**sc.env, **factory.env_overrides}, vehicle=sc.vehicle)
        run = run_episode(env, factory(env, sc), seed=sc.seed)
        inner: Any = env.unwrapped
        T = inner.config.control_period_s
        xt = np.array([float(np.ravel(i["cross_track_error_m"])[0]) for i in run["infos"]])
        hold = np.array([bool(np.ravel(i["last_waypoint_reached"])[0]) for i in run["infos"]])
        d = np.linalg.norm(run["path"][1:][hold] - inner.mission.waypoints[-1], axis=1)
        env.close()
        vals = {"all": _rms(xt), "route": _rms(xt[~hold]), "hold": _rms(xt[hold]),
                "hold share": float(hold.mean())}
        for a, b in WINDOWS_S:
            vals[f"{a:g}-{b:g} s"] = _rms(d[int(round(a / T)):int(round(b / T))])
        for k, v in vals.items():
            rows.setdefault(k, []).append(v)
    return {k: float(np.nanmedian(v)) if np.any(np.isfinite(v)) else float("nan") for k, v in rows.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", required=True, help="scenario set")
    ap.add_argument("--agent", action="append", required=True, help="agent spec (repeat); mpc: predictive mode")
    ap.add_argument("--limit", type=int, default=None, help="only the set's first N missions")
    ap.add_argument("--out", default=None, help="Markdown file (default: print only)")
    args = ap.parse_args(argv)
    if args.limit is not None and args.limit < 1:
        ap.error(f"--limit must be >= 1, got {args.limit}")
    n = len(load_scenarios(args.scenarios)[1][:args.limit])
    cmd = " ".join(["python -m experiments.hold", "--scenarios", args.scenarios,
                    *[f"--agent {a}" for a in args.agent], *([f"--limit {args.limit}"] if args.limit else []),
                    *([f"--out {args.out}"] if args.out else [])])
    cols = ["all", "route", "hold", "hold share", *[f"{a:g}-{b:g} s" for a, b in WINDOWS_S]]
    lines = ["# Cross-track error en route and in the hold", "",
             f"Produced by `{cmd}` ({n} missions, medians over missions). Cross-track RMS [m] over "
             "the whole episode (the comparison's column), until w(q) is reached (route) and after "
             "(hold); the hold's share of the steps; then the RMS distance to w(q) [m] in windows "
             "of time since it was reached.", "",
             "| agent | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for spec in args.agent:
        m = hold_metrics(args.scenarios, spec, args.limit)
        name = "MPC, predictive avoidance" if spec == "mpc" else spec
        lines.append(f"| {name} | " + " | ".join(f"{m[c]:.2f}" for c in cols) + " |")
    text = "\n".join(lines) + "\n"
    if args.out:
        write_atomic(Path(args.out), text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
