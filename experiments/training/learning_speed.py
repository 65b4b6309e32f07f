"""How fast training runs learn, from their ``progress.csv``: a Markdown table to compare runs.

    python -m experiments.learning_speed results/ppo/seed0 results/ppo/seed1 ... [--minutes 5] [--target 0.97]

One row per run folder (any folder with a ``progress.csv`` written by ``experiments.training.train``,
finished or stopped early): env steps and wall minutes at its last validation, env steps per
wall second, the best validation success and when, the success of the last validation within
``--minutes`` and the best up to then, the wall minute of the first validation at ``--target``
or above, and PPO's action std (normalized action units, the box is [-1, 1]) at the last
validation: from the ``policy_std`` column, else from the newest policy file in the folder
(``last_model.zip``, else the latest checkpoint, else ``model.zip``), named in the table.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
import zipfile
from pathlib import Path

import numpy as np

from wpmpc_gym.config import ConfigError


def _std_from_policy_file(path: Path) -> float | None:
    """exp(log_std) averaged over action dims, read from an SB3 zip without building the model."""
    import torch

    with zipfile.ZipFile(path) as z:
        state = torch.load(io.BytesIO(z.read("policy.pth")), map_location="cpu", weights_only=True)
    log_std = state.get("log_std")
    return None if log_std is None else float(torch.exp(log_std).mean())


def _newest_policy(run: Path) -> Path | None:
    if (run / "last_model.zip").is_file():
        return run / "last_model.zip"
    ckpts = sorted((run / "checkpoints").glob("*_steps_model.zip"),
                   key=lambda p: int(p.name.split("_")[0])) if (run / "checkpoints").is_dir() else []
    if ckpts:
        return ckpts[-1]
    return run / "model.zip" if (run / "model.zip").is_file() else None


def summarize(run: Path, minutes: float, target: float) -> dict:
    """One run's learning-speed figures (see the module docstring); names the folder on bad input."""
    path = run / "progress.csv"
    if not path.is_file():
        raise ConfigError(f"{str(run)!r} has no progress.csv (not a training run folder)")
    rows = list(csv.DictReader(open(path)))
    if not rows or any(k not in rows[0] for k in ("env_steps", "wall_min", "success")):
        raise ConfigError(f"{str(path)!r} has no validation rows with env_steps, wall_min, success")
    steps = np.array([float(r["env_steps"]) for r in rows])
    wall = np.array([float(r["wall_min"]) for r in rows])
    succ = np.array([float(r["success"]) for r in rows])
    within = wall <= minutes
    first = np.nonzero(succ >= target)[0]
    std_col = rows[-1].get("policy_std") or ""
    std: float | None
    if std_col:
        std, std_source = float(std_col), "progress.csv"
    else:
        pol = _newest_policy(run)
        std = _std_from_policy_file(pol) if pol is not None else None
        std_source = pol.name if pol is not None else "-"
    return {
        "run": str(run), "env_steps": int(steps[-1]), "wall_min": float(wall[-1]),
        "steps_per_s": float(steps[-1] / (wall[-1] * 60.0)) if wall[-1] > 0 else float("nan"),
        "best": float(succ.max()), "best_at_min": float(wall[int(np.argmax(succ))]),
        "at_minutes": float(succ[within][-1]) if within.any() else float("nan"),
        "best_within": float(succ[within].max()) if within.any() else float("nan"),
        "first_target_min": float(wall[first[0]]) if first.size else None,
        "std": std, "std_source": std_source,
    }


def table(runs: list[Path], minutes: float, target: float) -> str:
    head = (f"| run | env steps | wall [min] | env steps/s | best validation | at [min] | "
            f"last within {minutes:g} min | best within {minutes:g} min | first >= {target:.0%} [min] | "
            "action std (source) |")
    lines = [head, "|" + "---|" * 10]
    for run in runs:
        s = summarize(run, minutes, target)
        first = f"{s['first_target_min']:.2f}" if s["first_target_min"] is not None else "never"
        std = f"{s['std']:.2f} ({s['std_source']})" if s["std"] is not None else "-"
        lines.append(f"| {s['run']} | {s['env_steps'] / 1e6:.1f} M | {s['wall_min']:.2f} | "
                     f"{s['steps_per_s']:,.0f} | {s['best']:.1%} | {s['best_at_min']:.2f} | "
                     f"{s['at_minutes']:.1%} | {s['best_within']:.1%} | {first} | {std} |")
    return "\n".join(lines).replace("%", " %")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wpmpc-learning-speed", description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", help="run folders (each with a progress.csv)")
    ap.add_argument("--minutes", type=float, default=5.0, help="the wall-time mark (> 0 min)")
    ap.add_argument("--target", type=float, default=0.97, help="the validation success to reach (0-1]")
    args = ap.parse_args(argv)
    if not args.minutes > 0:
        ap.error(f"--minutes must be > 0, got {args.minutes}")
    if not 0 < args.target <= 1:
        ap.error(f"--target must be in (0, 1], got {args.target}")
    try:
        print(table([Path(r) for r in args.runs], args.minutes, args.target))
    except ConfigError as exc:
        ap.error(str(exc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
