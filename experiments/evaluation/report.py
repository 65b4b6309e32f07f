"""Reports of a set of episodes: the per-episode CSV, the Markdown summary with aggregate rates
and 95 % bootstrap confidence intervals over missions, and the machine-dependent timings kept
apart (so that the deterministic files are byte-identical on every rerun)."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

#: Metrics that depend on the machine (wall time): written to timings.csv only.
TIMING_KEYS = ("compute_median_ms", "compute_p95_ms", "compute_max_ms")


def write_csv(episodes: list, path: Path, timings: bool = False,
              failed: list[tuple[dict, str]] | None = None) -> None:
    """The per-episode metrics (``timings=False``) or the compute times (``timings=True``),
    written atomically. ``failed`` (labels, error): rows of failed episodes, in an ``error``
    column that appears only then (a partial result)."""
    import io

    from wpmpc_gym.files import write_atomic

    axes = list(episodes[0].scenario.labels)
    keys = [k for k in episodes[0].metrics if (k in TIMING_KEYS) == timings]
    fh = io.StringIO(newline="")
    w = csv.writer(fh)
    extra = ["error"] if failed and not timings else []
    w.writerow(axes + keys + extra)
    for e in episodes:
        w.writerow([e.scenario.labels[a] for a in axes] + [_fmt(e.metrics[k]) for k in keys]
                   + ([""] if extra else []))
    for labels, err in (failed or []) if extra else []:
        w.writerow([labels.get(a, "") for a in axes] + [""] * len(keys) + [err])
    write_atomic(path, fh.getvalue())


def summary_markdown(episodes: list) -> str:
    axes = list(episodes[0].scenario.labels)
    cols = [("waypoints_reached", "wp"), ("held_last_waypoint", "held"), ("collision", "collision"),
            ("time_inside_s", "inside [s]"), ("max_penetration_m", "pen. [m]"),
            ("min_clearance_m", "clear. [m]"), ("cross_track_rms_m", "xt RMS [m]"),
            ("speed_ratio", "speed/v"), ("time_to_last_waypoint_s", "t_last [s]"),
            ("qp_fallback_steps", "fallback"), ("no_face_steps", "no face")]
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


def success(m: dict) -> bool:
    """Every waypoint reached and no collision."""
    return m["waypoints_reached"] == m["n_waypoints"] and not m["collision"]


def filter_targets(filtered: tuple[float, float], parts: list[tuple[float, float]]) -> tuple[bool, bool]:
    """The safety filter's targets on one set (issue 35), from (success %, collided %) of the
    filtered agent and of the agents it combines: collided <= the lowest of theirs, success >=
    the highest minus 1 point."""
    return (filtered[1] <= min(c for _, c in parts) + 1e-9,
            filtered[0] >= max(s for s, _ in parts) - 1.0 - 1e-9)


class Aggregate(NamedTuple):
    """One row of the aggregate table: its name, the per-episode value, the statistic over
    episodes ("mean" for rates in %, "median" otherwise), and the short name and unit the
    comparison's columns use."""

    name: str
    fn: Callable[[dict], float]
    stat: str
    short: str
    unit: str


#: The aggregate table (summary.md, report.html; the comparison's columns are a subset).
AGGREGATES: list[Aggregate] = [
    Aggregate("success (every waypoint, no collision)", lambda m: 100.0 * success(m), "mean", "success", "%"),
    Aggregate("all waypoints reached", lambda m: 100.0 * (m["waypoints_reached"] == m["n_waypoints"]), "mean",
              "all waypoints", "%"),
    Aggregate("collided", lambda m: 100.0 * bool(m["collision"]), "mean", "collided", "%"),
    Aggregate("left the position box", lambda m: 100.0 * (m["position_box_violations"] > 0), "mean",
              "left the box", "%"),
    Aggregate("held the last waypoint", lambda m: 100.0 * bool(m["held_last_waypoint"]), "mean",
              "held last wp", "%"),
    Aggregate("cross-track RMS [m]", lambda m: m["cross_track_rms_m"], "median", "cross-track RMS", "m"),
    Aggregate("speed / v_ref", lambda m: m["speed_ratio"], "median", "speed / v_ref", ""),
    Aggregate("time to the last waypoint [s] (of the missions reaching it)",
              lambda m: m["time_to_last_waypoint_s"], "median", "time to last wp", "s"),
    Aggregate("overshoot past a waypoint [m]", lambda m: m["overshoot_max_m"], "median", "overshoot", "m"),
    Aggregate("QP fallback steps per 1,000 missions (MPC)", lambda m: 1000.0 * m["qp_fallback_steps"], "mean",
              "QP fallbacks / 1,000", ""),
    Aggregate("steps the safety filter changed (filter)",
              lambda m: 100.0 * m.get("filter_intervention_steps", math.nan) / max(m["steps"], 1), "mean",
              "intervened", "%"),
]


def bootstrap_ci(values: np.ndarray, statistic: str, seed: int = 0) -> tuple[float, float, float]:
    """(estimate, low, high): the statistic and its 95 % percentile-bootstrap interval over
    episodes (scipy.stats.bootstrap, 2,000 resamples, fixed seed: reproducible)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return math.nan, math.nan, math.nan
    fn = np.mean if statistic == "mean" else np.median
    est = float(fn(v))
    if len(v) < 2 or np.all(v == v[0]):
        return est, est, est
    from scipy import stats  # here: importing scipy.stats costs most of a second at start-up

    res = stats.bootstrap((v,), fn, n_resamples=2000, confidence_level=0.95, method="percentile",
                          rng=np.random.default_rng(seed))
    return est, float(res.confidence_interval.low), float(res.confidence_interval.high)


def aggregate_rows(episodes: list) -> list[tuple[str, str]]:
    m = [e.metrics for e in episodes]
    rows = [("episodes", f"{len(m)}")]
    for name, fn, stat, *_ in AGGREGATES:
        est, lo, hi = bootstrap_ci(np.array([fn(x) for x in m]), stat)
        rate = stat == "mean" and "per 1,000" not in name
        unit = " %" if rate else ""
        label = name if stat == "mean" else f"{name}, median"
        if math.isnan(est):  # a diagnostic this agent does not keep
            rows.append((label, "n/a"))
        elif "per 1,000" in name:
            rows.append((label, f"{est:.0f} [{lo:.0f}, {hi:.0f}]"))
        else:
            rows.append((label, f"{est:.1f}{unit} [{lo:.1f}, {hi:.1f}]" if rate
                         else f"{est:.3f} [{lo:.3f}, {hi:.3f}]"))
    return rows


#: An axis with more labels than this, each on one episode per combination of the other axes,
#: enumerates instances (explicit missions, like seeds) rather than settings: not a group.
MAX_GROUP_LABELS = 12


def groups(episodes: list) -> dict[str, list]:
    """Episodes grouped by the labels of the axes that vary (the seed axis and instance axes,
    ``MAX_GROUP_LABELS``, excluded)."""
    varying = [a for a in episodes[0].scenario.labels if a != "seed"
               and len({e.scenario.labels[a] for e in episodes}) > 1]

    def instances(a: str) -> bool:
        n = len({e.scenario.labels[a] for e in episodes})
        others = {tuple(e.scenario.labels[b] for b in varying if b != a) for e in episodes}
        return n > MAX_GROUP_LABELS and n * len(others) == len(episodes)

    axes = [a for a in varying if not instances(a)]
    out: dict[str, list] = {}
    for e in episodes:
        out.setdefault(" | ".join(e.scenario.labels[a] for a in axes) or "all", []).append(e)
    return out


def aggregate_markdown(episodes: list) -> str:
    """Rates and medians with 95 % bootstrap intervals over episodes, one column per group of
    the varying axes (the figures to compare agents or variants on a held-out set)."""
    g = groups(episodes)
    tables = {name: aggregate_rows(eps) for name, eps in g.items()}
    names = list(tables)
    lines = ["", "## Aggregate (95 % bootstrap interval over episodes)", "",
             "| metric | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for k in range(len(tables[names[0]])):
        lines.append(f"| {tables[names[0]][k][0]} | "
                     + " | ".join(tables[n][k][1] for n in names) + " |")
    return "\n".join(lines) + "\n"


def timing_markdown(episodes: list) -> str:
    ms = np.array([e.metrics["compute_median_ms"] for e in episodes])
    p95 = np.array([e.metrics["compute_p95_ms"] for e in episodes])
    return (f"agent compute per step over {len(episodes)} episodes: median of medians "
            f"{np.nanmedian(ms):.3f} ms, median p95 {np.nanmedian(p95):.3f} ms, worst max "
            f"{np.nanmax([e.metrics['compute_max_ms'] for e in episodes]):.3f} ms\n")


def parse_value(v: str) -> Any:
    """A value of episodes.csv as ``_fmt`` wrote it: yes/no as bool, then int, float or the text."""
    if v in ("yes", "no"):
        return v == "yes"
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def read_episodes_csv(path: Any) -> list[dict]:
    """The rows of an ``episodes.csv``, typed (``parse_value``): the metrics of each episode, as
    the report functions (``success``, ``AGGREGATES``) read them."""
    import csv

    with open(path, newline="") as fh:
        return [{k: parse_value(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "nan" if np.isnan(v) else f"{v:.3g}" if abs(v) < 1e4 else f"{v:.0f}"
    return str(v)
