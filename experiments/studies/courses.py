"""The agents on the held-out course sets (``WaypointQuadCourse-v0``'s tiers) and on single
boxes turned about z: where each one breaks.

    python -m experiments.studies.courses --overwrite    # about 3 minutes on 2 cores

Flies every agent below (the course-trained PPO once trained: ``python -m experiments.train
--config configs/ppo/ppo_courses.yaml --seeds 0 --out results/courses/ppo``) over
``configs/scenarios/course_<tier>_heldout.yaml`` (100 missions per tier) and
``rotated_heldout.yaml`` (100 random missions, each with a box turned 20-60 degrees about z) and
``random_heldout.yaml`` (the single-obstacle held-out set of the comparison) with
``experiments.evaluate`` into ``results/courses/<agent>/<set>/`` and writes
``results/courses/table.md``: success, collided and left-the-box rates with their 95 %
bootstrap intervals (the evaluation's own aggregates, ``experiments.evaluation.report``).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from ..evaluation.evaluate import main as evaluate_main
from ..evaluation.report import AGGREGATES, bootstrap_ci

TIERS = ("easy", "medium", "hard")
#: (folder, scenario file, label) of every set
SETS = tuple((t, f"course_{t}_heldout", f"{t} course") for t in TIERS) + \
    (("rotated", "rotated_heldout", "one turned box"), ("random_heldout", "random_heldout", "one box (random_heldout)"))
#: (folder, label, evaluate arguments)
AGENTS: tuple[tuple[str, str, list[str]], ...] = (
    ("mpc_paper_rule", "MPC, paper rule, beta = 1.0 m (nearest obstacle observed)",
     ["--mpc", "perception_radius_m=1.0"]),
    ("mpc_predictive", "MPC, predictive avoidance (nearest obstacle observed)",
     ["--mpc", "avoidance=predictive", "--mpc", "solver=daqp"]),
    ("ppo_seed3", "PPO seed 3 (results/ppo, trained on one obstacle)", ["--agent", "results/ppo/seed3"]),
    ("ppo_courses_seed0", "PPO seed 0 trained on medium courses (results/courses/ppo)",
     ["--agent", "results/courses/ppo/seed0"]),
    ("velocity", "velocity tracking (obstacle-blind)", ["--agent", "velocity"]),
)
ROWS = ("success", "collided", "left the box")


def _rates(episodes_csv: Path) -> dict[str, tuple[float, float, float]]:
    with open(episodes_csv, newline="") as fh:
        rows = [{k: _value(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    out = {}
    for a in AGGREGATES:
        if a.short in ROWS:
            out[a.short] = bootstrap_ci(np.array([a.fn(r) for r in rows]), a.stat)
    return out


def _value(v: str):
    """A value of episodes.csv (booleans are written yes/no)."""
    if v in ("yes", "no"):
        return v == "yes"
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="results/courses", help="output folder")
    ap.add_argument("--reuse", action="store_true", help="only rebuild the table from the folders")
    ap.add_argument("--overwrite", action="store_true", help="replace the results in --out")
    args = ap.parse_args(argv)
    out = Path(args.out)
    if not args.reuse and (out / "table.md").exists() and not args.overwrite:
        ap.error(f"--out {str(out)!r} already holds results (table.md): pass --overwrite")
    if not args.reuse:
        for folder, _, extra in AGENTS:
            for sub, scenarios, _ in SETS:
                code = evaluate_main(["--scenarios", scenarios, *extra, "--quiet",
                                      "--no-figures", "--overwrite", "--out", str(out / folder / sub)])
                if code != 0:
                    return code
    lines = ["# Today's agents on the held-out courses", "",
             "Produced by `python -m experiments.studies.courses --overwrite`: 100 held-out courses per tier "
             "(seeds 900000-900299, `configs/scenarios/course_<tier>_heldout.yaml`) and 100 random "
             "missions each with one box turned 20-60 degrees about z (seeds 920000-920099, "
             "`rotated_heldout.yaml`) and the comparison's single-obstacle `random_heldout` set, "
             "collisions recorded and flight going on. No agent was "
             "built for several obstacles: the MPC and PPO observe the nearest one only (the paper "
             "layout's slot 0, rl@3's obstacle features), the velocity tracker none; the shipped "
             "PPO was trained on one axis-aligned box, the course-trained PPO for 15 minutes on "
             "medium courses (`configs/ppo/ppo_courses.yaml`). Rates in %, 95 % bootstrap "
             "intervals in brackets; per-mission rows in each folder's `summary.md`.", "",
             "| agent | set | success | collided | left the box |", "|---|---|---|---|---|"]
    for folder, label, _ in AGENTS:
        for sub, _, set_label in SETS:
            r = _rates(out / folder / sub / "episodes.csv")
            cells = [f"{r[k][0]:.0f} [{r[k][1]:.0f}, {r[k][2]:.0f}]" for k in ROWS]
            lines.append(f"| {label} | {set_label} | " + " | ".join(cells) + " |")
    (out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
