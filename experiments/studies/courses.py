"""The agents on the held-out course sets (``WaypointQuadCourse-v0``'s tiers) and on single
boxes turned about z: where each one breaks, and why.

    python -m experiments.studies.courses --overwrite [--workers 2]   # every agent (long; --only re-flies one)

Flies every agent below (the course-trained PPO runs once trained: ``python -m experiments.train
--config configs/ppo/ppo_courses.yaml --seeds 0 --out results/courses/ppo``, and
``configs/ppo/ppo_courses_curriculum.yaml`` into ``results/courses/ppo_curriculum``) over
``configs/scenarios/course_<tier>_heldout.yaml`` (100 missions per tier; the paper observation
holds the 8 nearest obstacles there, a learned policy its own slots), ``rotated_heldout.yaml``
(100 random missions, each with a box turned 20-60 degrees about z) and ``random_heldout.yaml``
(the single-obstacle held-out set of the comparison) through ``experiments.evaluation``'s public
``evaluate`` into ``results/courses/<agent>/<set>/`` (the files ``experiments.evaluate`` writes),
then writes

* ``results/courses/table.md``: success, collided and left-the-box rates with their 95 %
  bootstrap intervals (the evaluation's own aggregates, ``experiments.evaluation.report``), the
  median nearest clearance, and the kinds of the obstacles hit;
* ``results/courses/failures.md``: per tier and agent, the failed missions by cause (which kind
  of obstacle was hit, the position box left, stalled short of a waypoint);
* ``results/courses/gallery_<set>.png``: per set, up to four failed missions per agent, seen
  from above (obstacles red, the path blue, its parts inside an obstacle green).

``--galleries`` draws the galleries alone from the folders as they are: each agent's first four
failed missions per set (from its ``episodes.csv``) are flown again, one small batch, and each
must fail as the file says (the same cause), or the command stops; the tables are not touched.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import Counter
from pathlib import Path

import numpy as np

from ..evaluation.evaluate import write_outputs
from ..evaluation.report import AGGREGATES, bootstrap_ci, filter_targets, read_episodes_csv, success
from ..evaluation.runner import evaluate
from ..evaluation.scenarios import scenario_set

TIERS = ("easy", "medium", "hard")
#: (folder, scenario file, label) of every set
SETS = tuple((t, f"course_{t}_heldout", f"{t} course") for t in TIERS) + \
    (("rotated", "rotated_heldout", "one turned box"), ("random_heldout", "random_heldout", "one box (random_heldout)"))
#: (folder, label, agent spec, MPC overrides)
AGENTS: tuple[tuple[str, str, str, dict], ...] = (
    ("mpc_paper_rule", "MPC, paper rule per obstacle, beta = 1.0 m", "mpc",
     {"perception_radius_m": 1.0}),
    ("mpc_paper_rule_nearest", "MPC, paper rule, beta = 1.0 m, nearest obstacle only", "mpc",
     {"perception_radius_m": 1.0, "obstacles_used": 1}),
    ("mpc_predictive", "MPC, predictive avoidance per obstacle", "mpc",
     {"avoidance": "predictive", "solver": "daqp"}),
    ("mpc_predictive_nearest", "MPC, predictive avoidance, nearest obstacle only", "mpc",
     {"avoidance": "predictive", "solver": "daqp", "obstacles_used": 1}),
    ("ppo_seed3", "PPO seed 3 (results/ppo, trained on one obstacle)", "results/ppo/seed3", {}),
    ("ppo_courses_seed0", "PPO seed 0, 15 min on medium courses, rl@3 (results/courses/ppo)",
     "results/courses/ppo/seed0", {}),
    ("ppo_courses_seed1", "PPO seed 1, 15 min on medium courses, rl@3 (results/courses/ppo)",
     "results/courses/ppo/seed1", {}),
    ("ppo_curriculum_seed0", "PPO seed 0, 30 min, tier curriculum, rl@3 (results/courses/ppo_curriculum)",
     "results/courses/ppo_curriculum/seed0", {}),
    ("ppo_courses_seed0_filtered", "PPO seed 0 (courses) under the safety filter (agents.SafetyFilter)",
     "filtered:results/courses/ppo/seed0", {}),
    ("ppo_rl4_seed0", "PPO seed 0, rl@4 (4 nearest), medium then hard, no obs. normalization (results/courses/ppo_rl4)",
     "results/courses/ppo_rl4/seed0", {}),
    ("ppo_rl4_seed0_filtered", "PPO seed 0 (rl@4) under the safety filter (agents.SafetyFilter)",
     "filtered:results/courses/ppo_rl4/seed0", {}),
    ("velocity", "velocity tracking (obstacle-blind)", "velocity", {}),
)
ROWS = ("success", "collided", "left the box")
#: (filtered agent's folder, the policy's folder it wraps): checked against the policy and the
#: predictive MPC (issue 35's targets) in table.md
FILTER_PARTS = (("ppo_courses_seed0_filtered", "ppo_courses_seed0"), ("ppo_rl4_seed0_filtered", "ppo_rl4_seed0"))
GALLERY_PER_AGENT = 4


def cause(m: dict, detail: bool = False) -> str:
    """Why a mission failed (``""`` for a success): the kind of the first obstacle hit, the
    position box left, or the waypoints short of the last (``detail``: how many were reached,
    as the gallery's titles say)."""
    if success(m):
        return ""
    if m["collision"]:
        return f"hit a {m.get('obstacle_hit_kind') or 'obstacle'}"
    if m["position_box_violations"] > 0:
        return "left the box"
    if detail:
        return f"stalled at {m['waypoints_reached']}/{m['n_waypoints']} waypoints"
    return "stalled short of a waypoint"


def _rates(rows: list[dict]) -> dict[str, tuple[float, float, float]]:
    out = {}
    for a in AGGREGATES:
        if a.short in ROWS:
            out[a.short] = bootstrap_ci(np.array([a.fn(r) for r in rows]), a.stat)
    return out


def _solver_and_overrides(mpc: dict) -> tuple[str | None, dict]:
    """An agent's MPC items of ``AGENTS``: the QP solver, and the rest (MPC overrides)."""
    return mpc.get("solver"), {k: v for k, v in mpc.items() if k != "solver"}


def _fly(out: Path, folder: str, label: str, spec: str, mpc: dict, scenarios: str, sub: str,
         workers: int = 1) -> list:
    """One agent on one set: its folder's files, and the failed episodes (with their paths)."""
    solver, overrides = _solver_and_overrides(mpc)
    episodes = evaluate(scenarios, spec, solver, progress=False, workers=workers,
                        mpc_overrides=overrides or None)
    flags = "".join(f" --mpc {k}={v}" for k, v in overrides.items()) + (f" --solver {solver}" if solver else "")
    header = (f"# Scenario set `{scenarios}`, agent `{spec}` ({label})\n\n"
              f"Produced by `python -m experiments.studies.courses --overwrite` (the same as "
              f"`python -m experiments.evaluate --scenarios configs/scenarios/{scenarios}.yaml "
              f"--agent {spec}{flags}`); metric definitions in `experiments/evaluation/metrics.py`.\n\n")
    write_outputs(episodes, out / folder / sub, header, figures=False, agent=spec)
    return [e for e in episodes if not success(e.metrics)]


def _replay_failures(out: Path, folder: str, spec: str, mpc: dict, scenarios: str, sub: str) -> list:
    """The first GALLERY_PER_AGENT failed missions of ``out/folder/sub/episodes.csv`` flown
    again (the episodes, with their paths), each checked to fail for the file's cause."""
    rows = read_episodes_csv(out / folder / sub / "episodes.csv")
    sset = scenario_set(scenarios)
    if len(rows) != len(sset.scenarios) or any(int(r["seed"]) != sc.seed for r, sc in zip(rows, sset.scenarios)):
        raise SystemExit(f"{out / folder / sub / 'episodes.csv'} is not a run of {scenarios} (its missions "
                         "differ): fly the study again")
    picked = [i for i, r in enumerate(rows) if not success(r)][:GALLERY_PER_AGENT]
    if not picked:
        return []
    solver, overrides = _solver_and_overrides(mpc)
    eps = evaluate(dataclasses.replace(sset, scenarios=[sset.scenarios[i] for i in picked]), spec, solver,
                   progress=False, mpc_overrides=overrides or None)
    for i, e in zip(picked, eps):
        if cause(e.metrics, detail=True) != cause(rows[i], detail=True):
            raise SystemExit(f"{folder} on {sub}, seed {rows[i]['seed']}: flown again it "
                             f"{cause(e.metrics, detail=True) or 'succeeded'}, the file says "
                             f"{cause(rows[i], detail=True)}: fly the study again")
    return eps


def gallery(failed: dict[str, list], set_label: str, path: Path) -> Path | None:
    """Up to GALLERY_PER_AGENT failed missions per agent (rows, named by their folder in
    ``table.md``'s order), seen from above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import draw_episode

    rows = [(label, eps[:GALLERY_PER_AGENT]) for label, eps in failed.items() if eps]
    if not rows:
        return None
    fig, axes = plt.subplots(len(rows), GALLERY_PER_AGENT, figsize=(3.2 * GALLERY_PER_AGENT, 3.0 * len(rows)),
                             squeeze=False)
    for r, (label, eps) in enumerate(rows):
        for c in range(GALLERY_PER_AGENT):
            ax = axes[r, c]
            if c >= len(eps):
                ax.axis("off")
                continue
            e = eps[c]
            draw_episode(ax, e, (0, 1))
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(f"seed {e.scenario.seed}: {cause(e.metrics, detail=True)}", fontsize=8)
            if c == 0:
                ax.set_ylabel(label, fontsize=9, fontweight="bold")
    fig.suptitle(f"Failed missions, {set_label} (top view, x-y; obstacles red, path blue, inside green; "
                 "rows: the agents' folders)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/courses", help="output folder")
    ap.add_argument("--reuse", action="store_true",
                    help="only rebuild the tables from the folders (no gallery)")
    ap.add_argument("--overwrite", action="store_true", help="replace the results in --out")
    ap.add_argument("--only", action="append", default=None,
                    help="fly only this agent folder (repeatable); the tables cover every folder present")
    ap.add_argument("--galleries", action="store_true",
                    help="only draw the galleries from the folders' episodes (module docstring)")
    ap.add_argument("--workers", type=int, default=1,
                    help="local worker processes per set (the episodes do not depend on it)")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    out = Path(args.out)
    if args.galleries:
        present = [a for a in AGENTS if (out / a[0]).is_dir()]
        for sub, scenarios, set_label in SETS:
            replayed = {folder: _replay_failures(out, folder, spec, mpc, scenarios, sub)
                        for folder, _, spec, mpc in present if (out / folder / sub / "episodes.csv").is_file()}
            gallery(replayed, set_label, out / f"gallery_{sub}.png")
        return 0
    if not args.reuse and (out / "table.md").exists() and not args.overwrite:
        ap.error(f"--out {str(out)!r} already holds results (table.md): pass --overwrite")
    if not args.reuse:
        failed: dict[str, dict[str, list]] = {sub: {} for sub, _, _ in SETS}
        for folder, label, spec, mpc in AGENTS:
            if args.only and folder not in args.only:
                continue
            run = spec.split(":", 1)[1] if spec.startswith("filtered") else spec
            if run.startswith("results/") and not Path(run).is_dir():
                print(f"skipping {folder}: no run at {spec}")
                continue
            for sub, scenarios, _ in SETS:
                failed[sub][folder] = _fly(out, folder, label, spec, mpc, scenarios, sub, args.workers)
        for sub, _, set_label in SETS:
            if not args.only:
                gallery(failed[sub], set_label, out / f"gallery_{sub}.png")
    _tables(out, [a for a in AGENTS if (out / a[0]).is_dir()])
    return 0


#: (folder, short name) of the agents in the comparison's course section
SUMMARY = (("mpc_predictive", "predictive MPC"), ("mpc_paper_rule", "paper rule per obstacle"),
           ("ppo_rl4_seed0", "PPO rl@4 (courses)"), ("ppo_courses_seed0", "PPO rl@3 (courses)"),
           ("ppo_seed3", "PPO (one box)"), ("ppo_rl4_seed0_filtered", "PPO rl@4 + filter"),
           ("velocity", "velocity tracker"))


def summary_section(out: Path) -> list[str]:
    """The comparison's section on the course sets: success / collided (%) per set for the
    agents of ``SUMMARY``, from ``out``'s episodes (empty if the study was not flown)."""
    have = [(f, name) for f, name in SUMMARY if (out / f).is_dir()]
    if not have:
        return []
    lines = ["## Courses: several obstacles per mission (100 held-out missions per set)", "",
             f"From `{out}/<agent>/<set>/episodes.csv` (`python -m experiments.studies.courses`; every agent "
             f"and the intervals in `{out}/table.md`, the causes in `{out}/failures.md`, the discussion in "
             f"`{out}/README.md`). Cells: success / collided, %.", "",
             "| set | " + " | ".join(name for _, name in have) + " |", "|---|" + "---|" * len(have)]
    for sub, _, set_label in SETS:
        vals = []
        for f, _ in have:
            csv = out / f / sub / "episodes.csv"
            if not csv.is_file():
                vals.append("-")
                continue
            r = _rates(read_episodes_csv(csv))
            vals.append(f"{r['success'][0]:.0f} / {r['collided'][0]:.0f}")
        lines.append(f"| {set_label} | " + " | ".join(vals) + " |")
    return lines + [""]


def _filter_against_parts(out: Path, labels: dict[str, str]) -> list[str]:
    """Each filtered agent of FILTER_PARTS against its parts per set: collided <= the lower of the
    policy's and the predictive MPC's, success >= the higher minus 1 point (table.md's last part)."""
    def rates(folder: str, sub: str) -> tuple[float, float] | None:
        f = out / folder / sub / "episodes.csv"
        if not f.is_file():
            return None
        r = _rates(read_episodes_csv(f))
        return r["success"][0], r["collided"][0]

    lines = ["", "## The safety filter against its parts", "",
             "Success / collided (%) of each filtered agent, the policy it wraps and the predictive MPC "
             "(per obstacle), and whether the filter meets its targets: collided <= the lower of its parts, "
             "success >= the higher minus 1 point.", "",
             "| filtered agent | set | under the filter | policy alone | predictive MPC | collided <= lower "
             "| success >= higher - 1 |", "|---|---|---|---|---|---|---|"]
    found = False
    for filt, policy in FILTER_PARTS:
        met_c = met_s = n = 0
        for sub, _, set_label in SETS:
            f, p, m = rates(filt, sub), rates(policy, sub), rates("mpc_predictive", sub)
            if f is None or p is None or m is None:
                continue
            ok_c, ok_s = filter_targets(f, [p, m])
            met_c, met_s, n = met_c + ok_c, met_s + ok_s, n + 1
            lines.append(f"| {labels.get(filt, filt)} | {set_label} | {f[0]:.0f} / {f[1]:.0f} | {p[0]:.0f} / "
                         f"{p[1]:.0f} | {m[0]:.0f} / {m[1]:.0f} | {'yes' if ok_c else '**no**'} | "
                         f"{'yes' if ok_s else '**no**'} |")
        if n:
            found = True
            lines.append(f"| {labels.get(filt, filt)} | **met on** | | | | {met_c} of {n} | {met_s} of {n} |")
    return lines if found else []


def _tables(out: Path, agents: list) -> None:
    """table.md and failures.md from the folders' episodes.csv."""
    lines = ["# The agents on the held-out courses", "",
             "Produced by `python -m experiments.studies.courses --overwrite`: 100 held-out courses per tier "
             "(seeds 900000-900299, `configs/scenarios/course_<tier>_heldout.yaml`; the paper observation "
             "holds the 8 nearest obstacles, a learned policy gets the slots it was trained with), 100 random "
             "missions each with one box turned 20-60 degrees about z (seeds 920000-920099, "
             "`rotated_heldout.yaml`) and the comparison's single-obstacle `random_heldout` set, "
             "collisions recorded and flight going on. The MPC rows avoid each observed obstacle in its own "
             "row block (the paper's face rule per obstacle within beta; the predictive planes and terminal "
             "rows per obstacle in range), or, in the rows marked so, the nearest only (`--mpc "
             "obstacles_used=1`, the ablation); the velocity tracker is obstacle-blind. Rates in %, 95 % "
             "bootstrap intervals in brackets; clearance: the median over missions of the nearest approach "
             "to any obstacle (m); hits: the kinds of the first obstacle entered in the collided missions. "
             "Failures by cause in `failures.md`, drawn in `gallery_<set>.png`; per-mission rows in each "
             "folder's `summary.md`.", "",
             "| agent | set | success | collided | left the box | clearance [m] | hits |",
             "|---|---|---|---|---|---|---|"]
    fail_lines = ["# Why the failed missions failed", "",
                  "Produced by `python -m experiments.studies.courses --overwrite` from each folder's "
                  "`episodes.csv` (`experiments.studies.courses.cause`): the first obstacle hit and its "
                  "kind, else the position box left, else the waypoints short of the last.", ""]
    for sub, _, set_label in SETS:
        fail_lines += [f"## {set_label}", "", "| agent | failed | causes |", "|---|---|---|"]
        for folder, label, _, _ in agents:
            f = out / folder / sub / "episodes.csv"
            if not f.is_file():
                continue
            rows = read_episodes_csv(f)
            causes = Counter(cause(m) for m in rows if not success(m))
            fail_lines.append(f"| {label} | {sum(causes.values())} / {len(rows)} | "
                              + ", ".join(f"{c} {n}" for c, n in causes.most_common()) + " |")
        fail_lines.append("")
    for folder, label, _, _ in agents:
        for sub, _, set_label in SETS:
            f = out / folder / sub / "episodes.csv"
            if not f.is_file():
                continue
            rows = read_episodes_csv(f)
            r = _rates(rows)
            cells = [f"{r[k][0]:.0f} [{r[k][1]:.0f}, {r[k][2]:.0f}]" for k in ROWS]
            clear = np.nanmedian([float(m["min_clearance_m"]) for m in rows])
            kinds = Counter(m.get("obstacle_hit_kind") or "?" for m in rows if m["collision"])
            hits = ", ".join(f"{k} {n}" for k, n in kinds.most_common()) or "-"
            lines.append(f"| {label} | {set_label} | " + " | ".join(cells) + f" | {clear:.2f} | {hits} |")
    lines += _filter_against_parts(out, {folder: label for folder, label, _, _ in agents})
    (out / "table.md").write_text("\n".join(lines) + "\n")
    (out / "failures.md").write_text("\n".join(fail_lines))
    print("\n".join(lines))


if __name__ == "__main__":
    raise SystemExit(main())
