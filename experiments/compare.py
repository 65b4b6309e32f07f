"""Learned vs MPC: every agent on the same held-out missions and paper trajectories, one table.

    python -m experiments.compare --workers 2            # writes results/comparison.md and results/comparison/

Agents: the MPC with the paper's rule at beta = 0.5 and 1.0 m and with the predictive avoidance
mode (OSQP, the design card's solver), PPO (the seed chosen on validation missions, from
``results/ppo/CHOSEN``; every trained seed for the spread), and the obstacle-blind velocity
tracker. Missions: the held-out random sets ``random_heldout`` (seeds 100000-100099) and
``random_untouched`` (100100-100299), 300 missions, never used for training or selection; the
paper's trajectories (``paper_trajectories``); and the adversarial overshoot family's untuned
range (``adversarial_test``, 200 missions, ``experiments.adversarial``). Each figure has a 95 % bootstrap interval over
missions; the PPO spread across training seeds uses rliable's stratified bootstrap (missions as
tasks, seeds as runs).
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

import numpy as np

from .evaluate import write_outputs
from .report import bootstrap_ci, success
from .runner import Episode, evaluate

HELDOUT = ("configs/scenarios/random_heldout.yaml", "configs/scenarios/random_untouched.yaml")
PAPER = "configs/scenarios/paper_trajectories.yaml"
ADVERSARIAL = "configs/scenarios/adversarial_test.yaml"  # the untuned range (experiments.adversarial)

#: (label, agent spec, MPC overrides)
MPC_AGENTS: list[tuple[str, str, dict]] = [
    ("MPC, paper rule, beta = 0.5 m", "mpc", {"perception_radius_m": 0.5}),
    ("MPC, paper rule, beta = 1.0 m", "mpc", {"perception_radius_m": 1.0}),
    ("MPC, predictive avoidance", "mpc", {"avoidance": "predictive"}),
]
VELOCITY: tuple[str, str, dict] = ("velocity tracking (obstacle-blind)",
                                   "agents.baselines:make_velocity_agent", {})

COLUMNS = [
    ("success", lambda m: 100.0 * success(m), "mean", "%"),
    ("collided", lambda m: 100.0 * bool(m["collision"]), "mean", "%"),
    ("left the box", lambda m: 100.0 * (m["position_box_violations"] > 0), "mean", "%"),
    ("cross-track RMS", lambda m: m["cross_track_rms_m"], "median", "m"),
    ("speed / v_ref", lambda m: m["speed_ratio"], "median", ""),
    ("time to last wp", lambda m: m["time_to_last_waypoint_s"], "median", "s"),
    ("overshoot", lambda m: m["overshoot_max_m"], "median", "m"),
    ("compute / step", lambda m: m["compute_median_ms"], "median", "ms"),
]


#: Progress bars of the runs (off with --quiet).
PROGRESS = {"on": True}


def slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label.lower()).strip("_")


def run_agent(label: str, spec: str, mpc: dict, scenario_file: str, out: Path,
              workers: int, reuse: bool = False) -> list[Episode]:
    """Fly one agent over a scenario set (or, with ``reuse``, load the episodes a previous run of
    this script pickled in ``out``), and write its outputs."""
    cache = out / "episodes.pkl"  # full-precision episodes, so that a rerun can reuse them
    if reuse and cache.is_file():
        with open(cache, "rb") as fh:
            eps = pickle.load(fh)
        print(f"  {label} on {Path(scenario_file).stem}: {len(eps)} episodes (reused)", flush=True)
        return eps
    eps = evaluate(scenario_file, spec, progress=PROGRESS["on"], workers=workers, mpc_overrides=mpc)
    header = f"# `{Path(scenario_file).stem}`, {label}\n\nProduced by `python -m experiments.compare`.\n\n"
    write_outputs(eps, out, header, figures=False)
    with open(cache, "wb") as fh:
        pickle.dump(eps, fh)
    print(f"  {label} on {Path(scenario_file).stem}: {len(eps)} episodes", flush=True)
    return eps


def row(label: str, episodes: list[Episode]) -> str:
    cells = []
    for _, fn, stat, unit in COLUMNS:
        est, lo, hi = bootstrap_ci(np.array([fn(e.metrics) for e in episodes]), stat)
        f = ".1f" if unit in ("%", "s") else ".3f"
        cells.append(f"{est:{f}} [{lo:{f}}, {hi:{f}}]")
    return f"| {label} | {len(episodes)} | " + " | ".join(cells) + " |"


def table(rows: list[str]) -> list[str]:
    head = "| agent | missions | " + " | ".join(
        f"{n}{' [' + u + ']' if u else ''}" for n, _, _, u in COLUMNS) + " |"
    return [head, "|---|---|" + "---|" * len(COLUMNS), *rows]


def seed_spread(per_seed: dict[int, list[Episode]]) -> list[str]:
    """Success across PPO training seeds: per seed, and rliable's aggregate interval."""
    lines = ["| seed | success on the 300 held-out missions |", "|---|---|"]
    scores = []
    for s, eps in sorted(per_seed.items()):
        v = np.array([success(e.metrics) for e in eps], dtype=float)
        scores.append(v)
        lines.append(f"| {s} | {100 * v.mean():.1f} % |")
    try:
        from rliable import library as rly
        from rliable import metrics as rmetrics

        mat = np.vstack(scores)  # (runs, tasks)
        pt, ci = rly.get_interval_estimates(
            {"ppo": mat}, lambda x: np.array([rmetrics.aggregate_mean(x)]), reps=2000)
        lines.append(f"| all seeds (rliable stratified bootstrap, 95 %) | {100 * pt['ppo'][0]:.1f} % "
                     f"[{100 * ci['ppo'][0, 0]:.1f}, {100 * ci['ppo'][1, 0]:.1f}] |")
    except ImportError as exc:
        lines.append(f'| all seeds | rliable unavailable ({exc}; pip install -e ".[rl]") |')
    return lines


def paper_figure(runs: dict[str, list[Episode]], path: Path) -> None:
    """Paths of the agents on the paper's trajectories, no disturbance (X-Y for trajectory 1,
    X-Z for trajectory 2), one row per speed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from wpmpc_gym.render import obstacle_outline

    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    fig = Figure(figsize=(11, 9), dpi=100)
    FigureCanvasAgg(fig)
    axs = fig.subplots(3, 2, squeeze=False)
    for c, (traj, plane) in enumerate((("traj1", (0, 1)), ("traj2", (0, 2)))):
        for r, v in enumerate(("3.0", "4.0", "5.0")):
            ax = axs[r, c]
            drawn = False
            for k, (label, eps) in enumerate(runs.items()):
                for e in eps:
                    lab = e.scenario.labels
                    if lab["trajectory"] != traj or lab["speed"] != v or lab["disturbance"] != "none":
                        continue
                    if not drawn:
                        w = e.mission.waypoints
                        hull = obstacle_outline(e.mission.obstacle.vertices, plane)
                        ax.fill(hull[:, 0], hull[:, 1], color="red", alpha=0.4)
                        ax.plot(w[:, plane[0]], w[:, plane[1]], "k--", lw=0.8)
                        ax.plot(w[:, plane[0]], w[:, plane[1]], "k*", ms=8)
                        drawn = True
                    hit = " (collides)" if e.metrics["collision"] else ""
                    ax.plot(e.path[:, plane[0]], e.path[:, plane[1]], color=colors[k % 5], lw=1.2,
                            label=label + hit)
            ax.set_title(f"{traj}, v̄ = {v} m/s", fontsize=9)
            ax.set_xlabel("X_G [m]")
            ax.set_ylabel(("Y_G" if c == 0 else "Z_G") + " [m]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path)


def chosen_seed(ppo_dir: Path) -> int | None:
    f = ppo_dir / "CHOSEN"
    return int(f.read_text().split()[0]) if f.is_file() else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=1, help="local worker processes")
    ap.add_argument("--ppo", default="results/ppo", help="folder of the PPO runs (seed*/)")
    ap.add_argument("--out", default="results/comparison",
                    help="folder of the per-agent results; the table goes beside it (<out>.md)")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace earlier results in --out (the shipped results/comparison included)")
    ap.add_argument("--reuse", action="store_true",
                    help="load the episodes a previous run pickled (episodes.pkl) instead of flying them")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    PROGRESS["on"] = not args.quiet
    out = Path(args.out)
    from wpmpc_gym.files import FileFormatError, check_writable_folder

    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    table_file = out.parent / "comparison.md"
    if (any(out.rglob("episodes.csv")) or table_file.exists()) and not (args.overwrite or args.reuse):
        ap.error(f"{str(out)!r} already holds results: pass --overwrite to replace them (or "
                 "--reuse to rebuild the table from their episodes), or --out elsewhere")
    try:
        check_writable_folder(out)
    except FileFormatError as exc:
        ap.error(str(exc))
    ppo_dir = Path(args.ppo)
    seeds = sorted(int(p.name[4:]) for p in ppo_dir.glob("seed*") if (p / "ppo_model.zip").is_file())
    chosen = chosen_seed(ppo_dir)
    agents = [*MPC_AGENTS]
    if chosen is not None:
        agents.append((f"PPO (seed {chosen}, chosen on validation)", f"ppo:{ppo_dir / f'seed{chosen}'}", {}))
    agents.append(VELOCITY)
    held: dict[str, list[Episode]] = {}
    paper: dict[str, list[Episode]] = {}
    adversarial: dict[str, list[Episode]] = {}
    for label, spec, mpc in agents:
        held[label] = []
        for sf in HELDOUT:
            held[label] += run_agent(label, spec, mpc, sf, out / slug(label) / Path(sf).stem,
                                     args.workers, args.reuse)
        paper[label] = run_agent(label, spec, mpc, PAPER, out / slug(label) / "paper_trajectories",
                                 args.workers, args.reuse)
        adversarial[label] = run_agent(label, spec, mpc, ADVERSARIAL,
                                       out / slug(label) / "adversarial_test", args.workers,
                                       args.reuse)
    per_seed = {}
    for s in seeds:
        if s == chosen:
            per_seed[s] = held[next(k for k in held if k.startswith("PPO"))]
            continue
        per_seed[s] = []
        for sf in HELDOUT:
            per_seed[s] += run_agent(f"PPO seed {s}", f"ppo:{ppo_dir / f'seed{s}'}", {}, sf,
                                     out / f"ppo_seed{s}" / Path(sf).stem, args.workers, args.reuse)
    paper_figure({k: v for k, v in paper.items() if not k.startswith("velocity")},
                 out / "paper_trajectories.png")
    lines = ["# Learned vs MPC: the comparison", "",
             "Produced by `python -m experiments.compare` (see its docstring). Each cell: estimate "
             "[95 % bootstrap interval over missions]; rates are means, the rest medians. Success: "
             "every waypoint reached and no collision. Compute per step is wall time on the machine "
             "that ran it (2-core x86_64 here; +-30 % between runs), the only machine-dependent column.",
             "", "## Held-out random missions (seeds 100000-100299, 300 missions)", "",
             *table([row(k, v) for k, v in held.items()]), "",
             "## The paper's trajectories (v̄ = 3, 4, 5 m/s; no disturbance and f_d = (0.5, 0, 0) N; "
             "paper gains; 12 cells)", "",
             *table([row(k, v) for k, v in paper.items()]), "",
             "Per-cell results: `results/comparison/<agent>/paper_trajectories/summary.md`; paths "
             "without disturbance: `results/comparison/paper_trajectories.png`.", "",
             f"## The adversarial overshoot family, untuned range ({len(next(iter(adversarial.values())))} "
             "missions)", "",
             "Cubes on the overshoot bulge of a corner or past the final waypoint, where the "
             "obstacle-blind flight enters them, every straight leg clear by >= 0.3 m "
             "(`python -m experiments.adversarial`, `configs/scenarios/adversarial_test.yaml`; never "
             "tuned on). Overshoot: the largest distance flown past a waypoint along its leg.", "",
             *table([row(k, v) for k, v in adversarial.items()]), ""]
    if per_seed:
        lines += ["## PPO across training seeds", "", *seed_spread(per_seed), ""]
    from wpmpc_gym.files import write_atomic

    write_atomic(table_file, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
