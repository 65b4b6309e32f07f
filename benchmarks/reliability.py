"""Reliability: a soak of the batched env, an MPC sweep over seeded missions, forced faults.

    python -m benchmarks.reliability                 # full: 10^7 env steps, 1,000 missions x 2 solvers
    python -m benchmarks.reliability --quick         # the short version CI runs (tests/test_reliability.py)

Writes ``results/reliability.md`` (or ``--out``).

* Soak: the batched ``WaypointQuadVectorEnv`` (256 random missions, same-step autoreset) under two
  action models, uniform over the thrust box (mostly ends by leaving the box) and hover plus
  noise with a weak pull to the current waypoint (reaches waypoints and the time limit), half of the steps with
  ``terminate_on_collision``, so that every termination cause occurs. Every step: observations,
  rewards and every info array finite, quaternions of unit norm. RSS at start and end.
* MPC sweep: seeds 500000+ (outside every held-out, validation and training range), OSQP and
  DAQP, paper rule and predictive mode; undisturbed and disturbed missions counted apart; every
  exception, non-finite action, fallback and infeasible step counted.
* Faults: a QP solver limited to one iteration, a solver that raises, a truncated model file
  given to the evaluation CLI.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent
from agents.qp import RaisingBackend, make_backend
from experiments import CONFIGS
from experiments.evaluation.cli import add_report_arguments, parse_report_args
from experiments.evaluation.runner import EvaluationError, evaluate, run_episode
from wpmpc_gym.files import load_yaml_file, write_atomic
from wpmpc_gym.observation import OBS_POSITION, OBS_QUATERNION, OBS_VELOCITY, OBS_WAYPOINT
from wpmpc_gym.vector_env import WaypointQuadVectorEnv

#: Info keys that are +inf when the mission has no obstacle (wpmpc_gym.info).
INF_WITHOUT_OBSTACLE = ("clearance_m", "min_signed_distance_m")


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return float(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def soak(model: str, steps: int, n: int = 256, seed: int = 0) -> dict:
    """``steps`` env steps (over n vehicles) under an action model; counts and checks."""
    counts = {"steps": 0, "terminated_out_of_bounds": 0, "terminated_collision": 0, "truncated": 0,
              "collision_steps": 0, "waypoints_reached": 0, "last_waypoint_reached": 0,
              "non_finite": 0, "quaternion_off": 0}
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-1.0, -1, 2]), np.array([1.0, 1, 20])
    for terminate in (False, True):
        venv = WaypointQuadVectorEnv(n, config=str(CONFIGS / "random_missions.yaml"),
                                     autoreset_mode="SameStep", terminate_on_collision=terminate,
                                     dtype="float64")
        obs, _ = venv.reset(seed=seed + int(terminate) * 10_000)
        for _ in range(steps // (2 * n)):
            if model == "uniform":
                a = rng.uniform(lo, hi, size=(n, 3))
            else:  # hover + noise, pulled weakly to the current waypoint (PD on the observation)
                pull = 0.3 * (obs[:, OBS_WAYPOINT] - obs[:, OBS_POSITION]) - 0.8 * obs[:, OBS_VELOCITY]
                a = np.array([0.0, 0.0, 9.81]) + np.clip(pull, -1.5, 1.5) \
                    + rng.normal(0.0, [0.3, 0.3, 0.5], size=(n, 3))
            obs, r, term, trunc, info = venv.step(a)
            counts["steps"] += n
            bad = ~np.isfinite(obs).all(axis=1) | ~np.isfinite(r)
            for k, v in info.items():
                if not k.startswith("_") and np.issubdtype(np.asarray(v).dtype, np.floating):
                    vv = np.asarray(v).reshape(n, -1)
                    ok = (np.isfinite(vv) | (vv == np.inf)) if k in INF_WITHOUT_OBSTACLE \
                        else np.isfinite(vv)
                    bad |= ~np.all(ok, axis=1)
            counts["non_finite"] += int(bad.sum())
            qn = np.linalg.norm(obs[:, OBS_QUATERNION], axis=1)
            counts["quaternion_off"] += int(np.sum(np.abs(qn - 1) > 1e-6))
            inside = info["inside_obstacle"]
            counts["terminated_out_of_bounds"] += int(np.sum(term & info["out_of_bounds"]))
            counts["terminated_collision"] += int(np.sum(term & inside & ~info["out_of_bounds"]))
            counts["truncated"] += int(trunc.sum())
            counts["collision_steps"] += int(inside.sum())
            counts["waypoints_reached"] += int(info["reached_waypoint"].sum())
            counts["last_waypoint_reached"] += int(np.sum(info["reached_waypoint"]
                                                          & info["last_waypoint_reached"]))
        venv.close()
    return counts


def sweep(missions: int, workers: int) -> tuple[list[dict], list[dict]]:
    """The MPC over seeded missions. Returns per (solver, mode) the missions, exceptions and wall
    time, and per (solver, mode, disturbance) the episodes and step counts (a mission that raised
    has no episode, so its disturbance is unknown: exceptions are counted per solver and mode).
    A non-finite action makes the env raise, so it would be counted as an exception."""
    tmp = Path(tempfile.mkdtemp(prefix="wpr"))
    sc = tmp / "sweep.yaml"
    spec = load_yaml_file(CONFIGS / "scenarios/sweep_1000.yaml")  # edited as data, not as text
    spec["base_config"] = str(CONFIGS / "paper.yaml")
    spec["seeds"]["count"] = missions
    sc.write_text(yaml.safe_dump(spec, sort_keys=False))
    out, runs = [], []
    for solver in ("osqp", "daqp"):
        for mode in ("paper", "predictive"):
            t0 = time.perf_counter()
            errors: list[str] = []
            try:
                eps = evaluate(sc, "mpc", solver, progress=False, workers=workers,
                               mpc_overrides={"avoidance": mode})
            except EvaluationError as exc:
                eps, errors = exc.episodes, exc.errors
            runs.append({"solver": solver, "mode": mode, "missions": missions, "episodes": len(eps),
                         "exceptions": len(errors), "wall_s": round(time.perf_counter() - t0, 1),
                         **({"first_error": errors[0]} if errors else {})})
            for disturbed in (False, True):
                sel = [e for e in eps if bool(np.any(e.mission.disturbance != 0)) == disturbed]
                m = [e.metrics for e in sel]
                out.append({
                    "solver": solver, "mode": mode, "disturbance": "yes" if disturbed else "no",
                    "episodes": len(sel),
                    "steps": sum(x["steps"] for x in m),
                    "soft_or_hold_fallback_steps": int(sum(x["qp_fallback_steps"] for x in m)),
                    "inaccurate_steps": int(sum(x["qp_inaccurate_steps"] for x in m)),
                    "alternative_steps": int(sum(x["alternative_steps"] for x in m)),
                    "collided": sum(bool(x["collision"]) for x in m),
                    "left_box": sum(x["position_box_violations"] > 0 for x in m)})
    return runs, out


def faults() -> list[tuple[str, str, bool]]:
    """(fault, what happened, as documented)."""
    rows = []
    env = gym.make("WaypointQuad-v0", config=str(CONFIGS / "paper.yaml"), time_limit_s=10.0)
    for name, factory in (
            ("OSQP limited to 1 iteration", lambda n, P, A, pat, dyn, s: make_backend(
                "osqp", P, A, pat, dyn, {**s, "max_iter": 1})),
            ("a QP solver that raises", RaisingBackend)):
        agent = MPCAgent.from_env(env, solver="osqp", backend_factory=factory)
        run = run_episode(env, agent, seed=0)
        finite = all(np.all(np.isfinite(i["thrust_commanded_n"])) for i in run["infos"])
        c = agent.counters[0]
        what = (f"{c['steps']} steps: {c['optimal']} optimal, {c['inaccurate']} inaccurate, "
                f"{c['soft_fallback']} soft fallback, {c['hold_fallback']} hold fallback, "
                f"{c['solver_errors']} solver exceptions caught; actions finite: {finite}")
        rows.append((name, what, finite and c["steps"] == len(run["infos"])))
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "ppo_model.zip").write_bytes(b"PK\x03\x04 truncated")
        r = subprocess.run([sys.executable, "-m", "experiments.evaluation.evaluate", "--scenarios",
                            str(CONFIGS / "scenarios/ci.yaml"), "--agent", f"ppo:{d}", "--out",
                            str(Path(d) / "out"), "--quiet"], capture_output=True, text=True)
        last = r.stderr.strip().splitlines()[-1] if r.stderr.strip() else ""
        rows.append(("a truncated model given to the evaluation CLI",
                     f"exit status {r.returncode}: `{last[:160]}`",
                     r.returncode == 2 and "Traceback" not in r.stderr))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="the short CI version")
    ap.add_argument("--soak-steps", type=int, default=None, help="env steps of the soak (default 10^7; --quick 2e5)")
    ap.add_argument("--missions", type=int, default=None, help="missions of the MPC sweep (default 1,000; --quick 8)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the sweep")
    add_report_arguments(ap, "results/reliability.md")
    args = parse_report_args(ap, argv)
    soak_steps = args.soak_steps or (200_000 if args.quick else 10_000_000)
    missions = args.missions or (8 if args.quick else 1000)
    cmd = "python -m benchmarks.reliability" + (" --quick" if args.quick else "")
    lines = ["# Reliability", "", f"Produced by `{cmd}` (see its docstring).", ""]
    ok = True
    r0 = rss_mb()
    t0 = time.perf_counter()
    n_envs = 16 if args.quick else 256  # the short soak still runs whole episodes
    soaks = {m: soak(m, soak_steps // 2, n=n_envs, seed=s)
             for s, m in enumerate(("uniform", "hover+noise+pull"))}
    r1 = rss_mb()
    keys = list(next(iter(soaks.values())))
    lines += [f"## Soak: {sum(s['steps'] for s in soaks.values()):,} env steps of the batched env "
              f"({time.perf_counter() - t0:.0f} s), RSS {r0:.0f} MB at start, {r1:.0f} MB at end", "",
              "| action model | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for m, c in soaks.items():
        lines.append(f"| {m} | " + " | ".join(f"{c[k]:,}" for k in keys) + " |")
        ok &= c["non_finite"] == 0 and c["quaternion_off"] == 0
    total = {k: sum(c[k] for c in soaks.values()) for k in keys}
    causes = all(total[k] > 0 for k in ("terminated_out_of_bounds", "terminated_collision", "truncated",
                                         "waypoints_reached", "last_waypoint_reached"))
    ok &= causes
    lines += ["", f"Every termination cause exercised: {'yes' if causes else 'NO'}; non-finite values: "
              f"{total['non_finite']}; quaternions off unit norm: {total['quaternion_off']}.", ""]
    runs, rows = sweep(missions, args.workers)
    keys = [k for k in runs[0] if k != "first_error"]
    lines += [f"## MPC sweep: {missions} seeded missions (seeds 500000+) per solver and mode", "",
              "An exception (a non-finite action included: the env raises on one) leaves its mission "
              "without an episode; they are counted per solver and mode.", "",
              "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in runs:
        lines.append("| " + " | ".join(str(r[k]) for k in keys) + " |")
        ok &= r["exceptions"] == 0
    for r in runs:
        if "first_error" in r:
            lines.append(f"\nfirst exception ({r['solver']}, {r['mode']}): {r['first_error']}\n")
    keys = list(rows[0])
    lines += ["", "Episodes by disturbance:", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[k]) for k in keys) + " |")
    lines += ["", "## Forced faults", "", "| fault | what happened | as documented |", "|---|---|---|"]
    for name, what, good in faults():
        lines.append(f"| {name} | {what} | {'yes' if good else '**no**'} |")
        ok &= good
    lines += ["", f"**All checks passed: {'yes' if ok else 'NO'}**", ""]
    text = "\n".join(lines)
    write_atomic(args.out, text)
    print(text)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
