"""Run any agent over a named scenario set and write results/: CSV, Markdown summary, figures.

    python -m agents.evaluate --scenarios configs/scenarios/paper.yaml --out results/paper
    python -m agents.evaluate --scenarios configs/scenarios/paper.yaml --agent ppo:model.zip
    python -m agents.evaluate --scenarios ... --agent mypkg.mymodule:make_agent   # make_agent(env)

A scenario set (configs/scenarios/*.yaml) is a grid: ``axes`` maps an axis name to a list of items
``{label, env: {...}, vehicle: {...}, mpc: {...}}``; every combination of one item per axis is a
scenario, built on ``base_config``. The MPC reads ``mpc`` overrides; other agents ignore them.
Only public APIs are used: ``gym.make``, ``reset``/``step``/``info``, ``predict()``.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import itertools
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np
import yaml

import wpmpc_gym  # noqa: F401  (registers the env)
from wpmpc_gym.config import ConfigError

from .metrics import entry_decision, episode_metrics, first_sight


@dataclass
class Scenario:
    labels: dict[str, str]  # axis -> item label
    seed: int = 0  # reset(seed=...) of the episode
    env: dict = field(default_factory=dict)
    vehicle: dict = field(default_factory=dict)
    mpc: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return " | ".join(f"{v}" for v in self.labels.values())


@dataclass
class Episode:
    scenario: Scenario
    metrics: dict
    path: np.ndarray  # (k+1, 3) positions at the control instants, m
    inside: np.ndarray  # (k,) bool, step k -> k+1 had a physics step inside the obstacle
    mission: Any  # its waypoints are the reference polyline
    config: Any = None  # the episode's EnvConfig


def load_scenarios(path: str | Path) -> tuple[Path, list[Scenario], dict]:
    """Expand a scenario file's grid. Returns (base config path, scenarios, raw file)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"scenario file {str(path)!r} does not exist")
    data = yaml.safe_load(path.read_text()) or {}
    unknown = sorted(set(data) - {"base_config", "axes", "agent", "seeds"})
    if unknown:
        raise ConfigError(f"scenario file {str(path)!r}: unknown key(s) {unknown}")
    if not isinstance(data.get("axes"), dict) or not data["axes"]:
        raise ConfigError(f"scenario file {str(path)!r} needs a non-empty 'axes' mapping")
    base = (path.parent / data["base_config"]).resolve() if "base_config" in data else None
    seeds = _seeds(data.get("seeds", [0]), path)
    names = list(data["axes"])
    out = []
    for combo, seed in itertools.product(itertools.product(*(data["axes"][a] for a in names)), seeds):
        sc = Scenario({}, seed)
        for axis, item in zip(names, combo):
            bad = sorted(set(item) - {"label", "env", "vehicle", "mpc"})
            if bad or "label" not in item:
                raise ConfigError(f"scenario file {str(path)!r}, axis {axis!r}: items need a "
                                  f"'label' and only env/vehicle/mpc, got {sorted(item)}")
            sc.labels[axis] = str(item["label"])
            sc.env.update(item.get("env", {}))
            sc.vehicle.update(item.get("vehicle", {}))
            sc.mpc.update(item.get("mpc", {}))
        if len(seeds) > 1:
            sc.labels["seed"] = str(seed)
        out.append(sc)
    return base, out, data


def _seeds(spec: Any, path: Path) -> list[int]:
    """``seeds``: a list of ints or {start, count} (a held-out set is a seed range)."""
    if isinstance(spec, dict) and set(spec) == {"start", "count"}:
        return list(range(int(spec["start"]), int(spec["start"]) + int(spec["count"])))
    if isinstance(spec, list) and spec and all(isinstance(x, int) for x in spec):
        return spec
    raise ConfigError(f"scenario file {str(path)!r}: 'seeds' must be a list of ints or "
                      f"{{start, count}}, got {spec!r}")


def make_agent_factory(spec: str, solver: str | None = None) -> Callable[[gym.Env, Scenario], Any]:
    """'mpc', 'ppo:<model.zip>' or 'module:callable' (called with the env) -> factory(env, sc)."""
    if spec == "mpc":
        from .mpc import MPCAgent

        extra = {"solver": solver} if solver else {}
        return lambda env, sc: MPCAgent.from_env(env, **{**sc.mpc, **extra})
    if spec.startswith("ppo:"):
        from stable_baselines3 import PPO

        model = PPO.load(spec[4:], device="cpu")
        return lambda env, sc: model
    if ":" in spec:
        mod, fn = spec.split(":", 1)
        f = getattr(importlib.import_module(mod), fn)
        return lambda env, sc: f(env)
    raise ValueError(f"unknown agent {spec!r}: use 'mpc', 'ppo:<path>' or 'module:callable'")


def run_episode(env: gym.Env, agent: Any, seed: int = 0) -> dict:
    """One episode: infos, predict() times, positions and velocities at the control instants and,
    for agents that expose a plan (the MPC's ``last_plans``), its face decision per step."""
    obs, _ = env.reset(seed=seed)
    if hasattr(agent, "reset"):
        agent.reset()
    infos, times, path, vel, decisions = [], [], [obs[0:3].copy()], [obs[3:6].copy()], []
    start = True
    while True:
        t0 = time.perf_counter()
        action, _ = agent.predict(obs, episode_start=np.array([start]), deterministic=True)
        times.append(time.perf_counter() - t0)
        plans = getattr(agent, "last_plans", None)
        decisions.append({"face": plans[0].face, "reason": plans[0].face_reason,
                          "status": plans[0].status} if plans else None)
        start = False
        obs, _, term, trunc, info = env.step(action)
        infos.append(info)
        path.append(obs[0:3].copy())
        vel.append(obs[3:6].copy())
        if term or trunc:
            return {"infos": infos, "times": times, "path": np.array(path),
                    "velocity": np.array(vel), "decisions": decisions}


def evaluate(scenario_file: str | Path, agent_spec: str = "mpc", solver: str | None = None,
             progress: bool = True) -> list[Episode]:
    base, scenarios, _ = load_scenarios(scenario_file)
    factory = make_agent_factory(agent_spec, solver)
    episodes = []
    it = scenarios
    if progress:
        from tqdm import tqdm

        it = tqdm(scenarios, desc="scenarios", unit="ep")
    for sc in it:
        env = gym.make("WaypointQuad-v0", config=str(base) if base else None, **sc.env,
                       vehicle=sc.vehicle)
        agent = factory(env, sc)
        run = run_episode(env, agent, seed=sc.seed)
        u = env.unwrapped
        cfg = u.config
        counters = agent.counters[0] if hasattr(agent, "counters") else None
        faces = [d["face"] if d else -1 for d in run["decisions"]]
        sight = first_sight(run["path"], run["velocity"], faces, u.mission,
                            np.array(cfg.thrust_min_n), np.array(cfg.thrust_max_n),
                            cfg.vehicle.mass_kg, cfg.vehicle.gravity_m_s2)
        sight.update(entry_decision(run["infos"], run["decisions"], run["velocity"]))
        m = episode_metrics(run["infos"], u.mission, cfg.physics_rate_hz, cfg.hold_radius_m,
                            run["times"], counters, sight, run["path"])
        inside = np.array([i["inside_obstacle_steps"] > 0 for i in run["infos"]])
        episodes.append(Episode(sc, m, run["path"], inside, u.mission, cfg))
        env.close()
    return episodes


def write_csv(episodes: list[Episode], path: Path) -> None:
    axes = list(episodes[0].scenario.labels)
    keys = list(episodes[0].metrics)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(axes + keys)
        for e in episodes:
            w.writerow([e.scenario.labels[a] for a in axes] + [_fmt(e.metrics[k]) for k in keys])


def summary_markdown(episodes: list[Episode]) -> str:
    axes = list(episodes[0].scenario.labels)
    cols = [("waypoints_reached", "wp"), ("held_last_waypoint", "held"), ("collision", "collision"),
            ("time_inside_s", "inside [s]"), ("max_penetration_m", "pen. [m]"),
            ("min_clearance_m", "clear. [m]"), ("cross_track_rms_m", "xt RMS [m]"),
            ("speed_ratio", "speed/v"), ("time_to_last_waypoint_s", "t_last [s]"),
            ("qp_fallback_steps", "fallback"), ("no_face_steps", "no face"),
            ("compute_median_ms", "med [ms]"), ("compute_p95_ms", "p95 [ms]")]
    lines = ["| " + " | ".join(axes + [c for _, c in cols]) + " |",
             "|" + "---|" * (len(axes) + len(cols))]
    for e in episodes:
        vals = [e.scenario.labels[a] for a in axes]
        for k, _ in cols:
            v = e.metrics[k]
            if k == "waypoints_reached":
                v = f"{v}/{e.metrics['n_waypoints']}"
            vals.append(_fmt(v))
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def aggregate_markdown(episodes: list[Episode]) -> str:
    """Rates and medians over all episodes (the figures to compare agents on a held-out set)."""
    m = [e.metrics for e in episodes]

    def rate(k):
        return 100.0 * np.mean([bool(x[k]) for x in m])

    done = [x["waypoints_reached"] == x["n_waypoints"] for x in m]
    rows = [("episodes", f"{len(m)}"),
            ("all waypoints reached", f"{100 * np.mean(done):.1f} %"),
            ("held the last waypoint", f"{rate('held_last_waypoint'):.1f} %"),
            ("collided", f"{rate('collision'):.1f} %"),
            ("left the position box", f"{100 * np.mean([x['position_box_violations'] > 0 for x in m]):.1f} %"),
            ("cross-track RMS, median [m]", f"{np.median([x['cross_track_rms_m'] for x in m]):.3f}"),
            ("speed / v_ref, median", f"{np.median([x['speed_ratio'] for x in m]):.3f}"),
            ("compute per step, median of medians [ms]",
             f"{np.median([x['compute_median_ms'] for x in m]):.3f}")]
    return ("\n## Aggregate\n\n| metric | value |\n|---|---|\n"
            + "\n".join(f"| {k} | {v} |" for k, v in rows) + "\n")


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "nan" if np.isnan(v) else f"{v:.3g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="configs/scenarios/paper.yaml")
    ap.add_argument("--agent", default="mpc", help="mpc | ppo:<model.zip> | module:callable")
    ap.add_argument("--solver", default=None, help="MPC QP backend override: osqp | daqp")
    ap.add_argument("--out", default=None, help="output folder (default results/<scenario set>)")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    name = Path(args.scenarios).stem
    out = Path(args.out or f"results/{name}")
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    episodes = evaluate(args.scenarios, args.agent, args.solver)
    write_csv(episodes, out / "episodes.csv")
    header = (f"# Scenario set `{name}`, agent `{args.agent}`"
              f"{' (' + args.solver + ')' if args.solver else ''}\n\n"
              f"Produced by `python -m agents.evaluate --scenarios {args.scenarios} --agent "
              f"{args.agent}{' --solver ' + args.solver if args.solver else ''}`; metric "
              "definitions in `agents/metrics.py` and the README.\n\n")
    (out / "summary.md").write_text(header + summary_markdown(episodes) + aggregate_markdown(episodes))
    from .outcome import outcome_markdown

    table = outcome_markdown(episodes)
    if table:
        (out / "outcome.md").write_text(table)
    if not args.no_figures:
        from .plots import paper_figures

        paper_figures(episodes, out)
    print(summary_markdown(episodes) if len(episodes) <= 200 else "")
    print(aggregate_markdown(episodes))
    if table:
        print(table)
    print(f"{len(episodes)} episodes in {time.perf_counter() - t0:.1f} s -> {out}/")


if __name__ == "__main__":
    main()
