"""The robustness grid (issue 33): each agent on ``configs/scenarios/robustness.yaml`` (100 random
missions, seeds 940000-940099, in the nominal world, with one real-world perturbation at a time,
and two combined corners), drawn as robustness curves: ``results/robustness/grid.md`` and
``robustness.png`` (discussed in ``results/robustness/README.md``).

    python -m experiments.studies.robustness [--workers 2]          # fly what is missing, then report
    python -m experiments.studies.robustness --report-only          # the table and curves from the CSVs
    python -m experiments.studies.robustness --trial '{"horizon": 40, "solver": "daqp"}' --cell "push 1.0 N"

Each agent's episodes go to ``results/robustness/<folder>/episodes.csv`` through the ordinary
evaluation (``python -m experiments.evaluate --scenarios robustness ...``, the command is printed);
a folder that exists is read, not flown again (``--overwrite`` flies it again).

Per cell and agent: success, collided and left-the-box rates (%) with 95 % bootstrap intervals
over the missions, and the median cross-track RMS (m). The curves: success against each axis's
level, one line per agent, the nominal cell as every axis's first point.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..evaluation.report import bootstrap_ci, filter_targets, read_episodes_csv, success

SCENARIOS = "configs/scenarios/robustness.yaml"
#: (folder, label, evaluate arguments); the PPO run is the comparison's chosen one
AGENTS: list[tuple[str, str, list[str]]] = [
    ("mpc_predictive", "predictive MPC (its defaults: delay compensation, measurement filter where "
     "the env declares noise)", ["--mpc", "avoidance=predictive"]),
    ("mpc_predictive_uncompensated", "predictive MPC without the real-world parts (as before them)",
     ["--mpc", "avoidance=predictive", "--mpc", "delay_compensation=false", "--mpc", "measurement_filter=false"]),
    ("mpc_predictive_estimate", "predictive MPC with the disturbance estimate (ablation)",
     ["--mpc", "avoidance=predictive", "--mpc", "disturbance_estimate=true"]),
    ("ppo", "PPO (results/ppo, CHOSEN)", ["--agent", "results/ppo/seed{chosen}"]),
    ("ppo_robust", "PPO trained in the randomized family (results/ppo_robust, CHOSEN)",
     ["--agent", "results/ppo_robust/seed{chosen_robust}"]),
    ("ppo_filtered", "PPO (results/ppo, CHOSEN) under the safety filter (agents.SafetyFilter)",
     ["--agent", "filtered:results/ppo/seed{chosen}"]),
]
#: the curves' legend: short names of the agents' labels
SHORT = {label: short for (_, label, _), short in zip(AGENTS, ("predictive MPC", "MPC without its real-world parts",
                                                              "MPC + disturbance estimate", "PPO", "PPO, randomized",
                                                              "PPO under the filter"))}
#: the curves: axis -> [(cell label, level)], the nominal cell first
AXES: dict[str, list[tuple[str, float]]] = {
    "mass factor": [("nominal", 1.0), ("mass x0.75", 0.75), ("mass x1.25", 1.25), ("mass x1.5", 1.5)],
    "motor time constant factor": [("nominal", 1.0), ("motor tau x4", 4.0), ("motor tau x8", 8.0)],
    "push [N]": [("nominal", 0.0), ("push 0.5 N", 0.5), ("push 1.0 N", 1.0)],
    "turbulence (0 none, drag on from 1)": [("nominal", 0.0), ("drag, still air", 1.0),
                                            ("turbulence light", 2.0), ("turbulence moderate", 3.0),
                                            ("turbulence severe", 4.0)],
    "sensor noise (x nominal)": [("nominal", 0.0), ("noise nominal", 1.0), ("noise x2", 2.0)],
    "action delay [steps]": [("nominal", 0.0), ("delay 1 step", 1.0), ("delay 2 steps", 2.0)],
}


def read(folder: Path) -> dict[str, list[dict]]:
    """episodes.csv rows (typed: yes/no as bool) by cell label."""
    out: dict[str, list[dict]] = {}
    for row in read_episodes_csv(folder / "episodes.csv"):
        if not isinstance(row["collision"], bool):  # a text would count as a collision
            raise ValueError(f"{folder / 'episodes.csv'}: collision must be yes or no, got {row['collision']!r}")
        out.setdefault(str(row["cell"]), []).append(row)
    return out


def rates(rows: list[dict]) -> dict[str, tuple[float, float, float]]:
    """Success, collided and left-the-box rates (%) and the median cross-track, with intervals;
    ``rows`` typed as ``read`` returns them (the CSV's collision column is yes/no: read as text,
    every collision counted as none, which this study's first report did)."""
    succ = np.array([100.0 * success(r) for r in rows])
    col = np.array([100.0 * bool(r["collision"]) for r in rows])
    box = np.array([100.0 * (int(r["position_box_violations"]) > 0) for r in rows])
    ct = np.array([float(r["cross_track_rms_m"]) for r in rows])
    return {"success": bootstrap_ci(succ, "mean"), "collided": bootstrap_ci(col, "mean"),
            "left box": bootstrap_ci(box, "mean"), "cross-track": bootstrap_ci(ct, "median")}


def fmt(t: tuple[float, float, float], digits: int = 0) -> str:
    e, lo, hi = t
    return f"{e:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def fly(folder: Path, args: list[str], workers: int, overwrite: bool) -> None:
    from ..evaluation.evaluate import main as evaluate_main

    if (folder / "episodes.csv").exists() and not overwrite:
        return
    argv = ["--scenarios", SCENARIOS, *args, "--out", str(folder), "--workers", str(workers),
            "--quiet", "--no-figures"] + (["--overwrite"] if overwrite else [])
    print("python -m experiments.evaluate " + " ".join(argv), flush=True)
    rc = evaluate_main(argv)
    if rc:
        raise SystemExit(f"the evaluation of {folder} failed ({rc})")


def filter_against_parts(data: dict[str, dict], cells: list[str]) -> list[str]:
    """The safety filter's targets per cell (issue 35): collided <= the lower of its parts (PPO
    and the predictive MPC), success >= the higher minus 1 point; [] unless all three flew."""
    mpc, ppo, filt = (next((lab for folder, lab, _ in AGENTS if folder == f), "") for f in
                      ("mpc_predictive", "ppo", "ppo_filtered"))
    if not all(lab in data for lab in (mpc, ppo, filt)):
        return []
    lines = ["## The safety filter against its parts", "",
             "Per cell, success / collided (%) of the predictive MPC, PPO and PPO under the filter, and "
             "whether the filter meets its targets: collided <= the lower of its parts, success >= the "
             "higher minus 1 point.", "",
             "| cell | predictive MPC | PPO | under the filter | collided <= lower | success >= higher - 1 |",
             "|---|---|---|---|---|---|"]
    met_c = met_s = 0
    for c in cells:
        r = {k: rates(data[lab][c]) for k, lab in (("m", mpc), ("p", ppo), ("f", filt))}
        s_, k_ = {k: v["success"][0] for k, v in r.items()}, {k: v["collided"][0] for k, v in r.items()}
        ok_c, ok_s = filter_targets((s_["f"], k_["f"]), [(s_["m"], k_["m"]), (s_["p"], k_["p"])])
        met_c, met_s = met_c + ok_c, met_s + ok_s
        lines.append(f"| {c} | {s_['m']:.0f} / {k_['m']:.0f} | {s_['p']:.0f} / {k_['p']:.0f} | "
                     f"{s_['f']:.0f} / {k_['f']:.0f} | {'yes' if ok_c else '**no**'} | {'yes' if ok_s else '**no**'} |")
    n_coll = {k: sum(bool(r["collision"]) for c in cells for r in data[lab][c])
              for k, lab in (("m", mpc), ("p", ppo), ("f", filt))}
    lines += ["", f"Collided <= the lower part in **{met_c} of {len(cells)}** cells, success >= the higher "
              f"minus 1 in **{met_s} of {len(cells)}**; collided missions over the grid: the MPC "
              f"{n_coll['m']:.0f}, PPO {n_coll['p']:.0f}, the filter {n_coll['f']:.0f}.", ""]
    return lines


def report(out: Path, agents: list[tuple[str, str]]) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = {label: read(out / folder) for folder, label in agents if (out / folder / "episodes.csv").exists()}
    cells = list(next(iter(data.values())))
    lines = ["# Robustness grid", "",
             "Produced by `python -m experiments.studies.robustness` (its docstring): "
             f"`{SCENARIOS}`, 100 random missions per cell (seeds 940000-940099, the random_heldout "
             "family without its own random push), the same missions and starts in every cell. Cells: "
             "estimate [95 % bootstrap interval over missions]; cross-track: median over missions of "
             "the RMS distance to the route (m). Drag (0.1, 0.1, 0.05 N s/m, configs/realism.yaml) "
             "only in the drag and turbulence cells. The agents' models are the nominal vehicle's in "
             "every cell.", ""]
    for label, by_cell in data.items():
        lines += [f"## {label}", "", "| cell | success [%] | collided [%] | left the box [%] | cross-track [m] |",
                  "|---|---|---|---|---|"]
        for c in cells:
            r = rates(by_cell[c])
            lines.append(f"| {c} | {fmt(r['success'])} | {fmt(r['collided'])} | {fmt(r['left box'])} | "
                         f"{fmt(r['cross-track'], 2)} |")
        lines.append("")
    lines += filter_against_parts(data, cells)
    fig, axs = plt.subplots(2, 3, figsize=(13, 7))
    for ax, (axis, points) in zip(axs.ravel(), AXES.items()):
        for label, by_cell in data.items():
            xs, ys, lo, hi = [], [], [], []
            for cell, level in points:
                if cell in by_cell:
                    e, a, b = rates(by_cell[cell])["success"]
                    xs.append(level)
                    ys.append(e)
                    lo.append(e - a)
                    hi.append(b - e)
            ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=label)
        ax.set_xlabel(axis)
        ax.set_ylabel("success [%]")
        ax.set_ylim(-2, 102)
        ax.grid(alpha=0.3)
    handles, labels = axs[0, 0].get_legend_handles_labels()
    fig.legend(handles, [SHORT.get(lb, lb) for lb in labels], loc="lower center", ncol=len(labels), fontsize=9)
    fig.suptitle("Success against each perturbation (95 % bootstrap intervals, 100 missions per point)")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(out / "robustness.png", dpi=100)
    plt.close(fig)
    lines += ["![success against each perturbation](robustness.png)", ""]
    return "\n".join(lines)


#: The comparison's summary columns: (folder, short name).
SUMMARY = (("mpc_predictive", "predictive MPC"), ("ppo", "PPO (shipped)"), ("ppo_robust", "PPO, randomized"),
           ("ppo_filtered", "PPO under the safety filter"))


def summary_section(grid: Path) -> list[str]:
    """The comparison's section on the grid: success / collided (%) per cell for the predictive
    MPC and the two PPO runs, from the grid's episodes (empty if the grid was not flown)."""
    data = {name: read(grid / f) for f, name in SUMMARY if (grid / f / "episodes.csv").is_file()}
    if not data:
        return []
    cells = list(next(iter(data.values())))
    lines = ["## Off the nominal world: the robustness grid (100 missions per cell)", "",
             f"From `{grid}/<agent>/episodes.csv` (`python -m experiments.studies.robustness`; every agent, "
             f"the intervals and the curves in `{grid}/grid.md`, the discussion in `{grid}/README.md`). "
             "Cells: success / collided, % of the same 100 random missions (seeds 940000-940099).", "",
             "| cell | " + " | ".join(data) + " |", "|---|" + "---|" * len(data)]
    for c in cells:
        vals = []
        for by_cell in data.values():
            r = rates(by_cell[c]) if c in by_cell else None
            vals.append(f"{r['success'][0]:.0f} / {r['collided'][0]:.0f}" if r else "-")
        lines.append(f"| {c} | " + " | ".join(vals) + " |")
    return lines + [""]


def trial(cell: str, missions: int, options: dict, workers: int) -> str:
    """The predictive MPC with ``options`` (MPCConfig keys) on the first ``missions`` missions of
    one cell: a quick variant check (results/robustness/README.md quotes these)."""
    from ..evaluation.report import success
    from ..evaluation.runner import evaluate
    from ..evaluation.scenarios import ScenarioSet, scenario_set

    full = scenario_set(SCENARIOS)
    picked = [sc for sc in full.scenarios if sc.labels.get("cell") == cell][:missions]
    if not picked:
        raise SystemExit(f"no cell {cell!r} in {SCENARIOS}")
    eps = evaluate(ScenarioSet(full.path, full.base, picked, full.raw), "mpc", progress=False,
                   workers=workers, mpc_overrides={"avoidance": "predictive", **options})
    ok = sum(success(e.metrics) for e in eps)
    box = sum(e.metrics["position_box_violations"] > 0 for e in eps)
    return f"{cell}, first {len(eps)} missions, MPC options {options}: success {ok} / {len(eps)}, left the box {box}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="results/robustness")
    ap.add_argument("--overwrite", action="store_true", help="fly every agent again")
    ap.add_argument("--report-only", action="store_true", help="read the CSVs, fly nothing")
    ap.add_argument("--only", action="append", default=[], help="fly only these folders")
    ap.add_argument("--trial", metavar="JSON", help="a variant check: MPC options as JSON (with --cell)")
    ap.add_argument("--cell", default="push 1.0 N")
    ap.add_argument("--missions", type=int, default=30)
    args = ap.parse_args(argv)
    if args.trial is not None:
        import json

        print(trial(args.cell, args.missions, json.loads(args.trial), args.workers))
        return 0
    from .compare import chosen_seed

    out = Path(args.out)
    chosen = chosen_seed(Path("results/ppo"))
    robust = chosen_seed(Path("results/ppo_robust"))
    agents = [(f, label, [a.format(chosen=chosen, chosen_robust=robust) for a in extra]) for f, label, extra in AGENTS]
    if not args.report_only:
        for folder, _, extra in agents:
            if not args.only or folder in args.only:
                fly(out / folder, extra, args.workers, args.overwrite)
    text = report(out, [(f, label) for f, label, _ in agents])
    from wpmpc_gym.files import write_atomic

    write_atomic(out / "grid.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
