"""Which per-episode results changed between a git commit and the working tree, and by how much.

    python -m experiments.diff_results --ref e188fcf            # every results/**/episodes.csv
    python -m experiments.diff_results --ref e188fcf results/paper results/comparison

For each ``episodes.csv`` present in both: the episodes compared, those whose outcome changed
(collision, waypoints reached, held), and the largest absolute change of each numeric metric
that changed (timing columns left out: they differ on every run). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUTCOME = ("collision", "waypoints_reached", "held_last_waypoint")
SKIP = ("compute_median_ms", "compute_p95_ms", "compute_max_ms")


def _read(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def _num(x: str) -> float | None:
    try:
        return float(x)
    except ValueError:
        return None


def compare(old: list[dict[str, str]], new: list[dict[str, str]]) -> tuple[int, int, dict[str, float]]:
    """(episodes compared, outcome changes, {column: max abs change}) row by row."""
    changed = 0
    worst: dict[str, float] = {}
    for a, b in zip(old, new):
        if any(a.get(k) != b.get(k) for k in OUTCOME):
            changed += 1
        for k in a:
            if k in SKIP or k not in b or a[k] == b[k]:
                continue
            x, y = _num(a[k]), _num(b[k])
            if x is None or y is None or math.isnan(x) or math.isnan(y):
                continue
            worst[k] = max(worst.get(k, 0.0), abs(x - y))
    return min(len(old), len(new)), changed, worst


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ref", required=True, help="git commit holding the earlier results")
    ap.add_argument("paths", nargs="*", default=["results"], help="folders to compare (default results)")
    args = ap.parse_args(argv)
    files = sorted(p for d in args.paths for p in (ROOT / d).rglob("episodes.csv"))
    print(f"| file | episodes | outcome changed | largest changes (vs `{args.ref}`) |")
    print("|---|---|---|---|")
    for f in files:
        rel = f.relative_to(ROOT).as_posix()
        old = subprocess.run(["git", "-C", str(ROOT), "show", f"{args.ref}:{rel}"],
                             capture_output=True, text=True)
        if old.returncode != 0:
            continue  # new file
        n, changed, worst = compare(_read(old.stdout), _read(f.read_text()))
        top = sorted(worst.items(), key=lambda kv: -kv[1])[:3]
        desc = ", ".join(f"{k} {v:.3g}" for k, v in top) or "none"
        print(f"| `{rel}` | {n} | {changed} | {desc} |")


if __name__ == "__main__":
    main()
