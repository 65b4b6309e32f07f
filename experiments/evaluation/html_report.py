"""``report.html``: one self-contained page per evaluation, to explore it in a browser.

    write_report(out / "report.html", {"MPC": episodes, "PPO": other_episodes}, title)

The page needs no network: plotly.js's 3D bundle (``experiments/evaluation/vendor/plotly-gl3d.min.js``,
1.75 MB) is inlined, the data is one JSON block. It holds:

* the summary table (``report.AGGREGATES`` per agent);
* the per-mission table, one row per mission (scenario and seed), with each agent's outcome and
  metrics: sortable by clicking a column, filterable by outcome (every mission, where the agents
  differ, where one failed);
* for the mission clicked, a 3D view (plotly ``scatter3d`` and ``mesh3d``) of every agent's path
  with the obstacle and the numbered waypoints, which the reader can rotate and zoom.

Paths are stored at the control instants, thinned to at most ``MAX_POINTS`` points and rounded to
1 cm, so that the 300-mission comparison of six agents stays near 10 MB.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from wpmpc_gym.files import write_atomic

from .report import AGGREGATES, success

#: Points per path in the page (thinned evenly; the first and last are kept).
MAX_POINTS = 160
#: Per-mission columns: (title, metric key, digits).
MISSION_COLUMNS = [("cross-track RMS [m]", "cross_track_rms_m", 3), ("speed / v_ref", "speed_ratio", 3),
                   ("time to last wp [s]", "time_to_last_waypoint_s", 1), ("min clearance [m]", "min_clearance_m", 2)]


def outcome(m: dict) -> str:
    if m["collision"]:
        return "collided"
    if m.get("position_box_violations", 0) > 0:
        return "left the box"
    return "success" if success(m) else "incomplete"


def _number(x: Any, digits: int) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return round(v, digits) if math.isfinite(v) else None


def _thin(path: np.ndarray) -> list[list[float]]:
    p = np.asarray(path, dtype=float)
    if len(p) > MAX_POINTS:
        idx = np.unique(np.linspace(0, len(p) - 1, MAX_POINTS).round().astype(int))
        p = p[idx]
    return np.round(p, 2).tolist()


def _obstacle_mesh(obstacle: Any) -> dict | None:
    """Triangles (plotly mesh3d's x, y, z, i, j, k) of the obstacle's faces, fanned from each face's first vertex."""
    if obstacle is None:
        return None
    faces, _ = obstacle.face_polygons()
    pts: list[list[float]] = []
    tri: list[tuple[int, int, int]] = []
    for f in faces:
        base = len(pts)
        pts += np.round(f, 3).tolist()
        tri += [(base, base + a, base + a + 1) for a in range(1, len(f) - 1)]
    x, y, z = (list(c) for c in zip(*pts))
    i, j, k = (list(c) for c in zip(*tri))
    return {"x": x, "y": y, "z": z, "i": i, "j": j, "k": k}


def _key(ep: Any) -> str:
    return f"{ep.scenario.name} | seed {ep.scenario.seed}"


def report_data(agents: dict[str, list]) -> dict:
    """The page's JSON: agents, summary rows, and one record per mission."""
    from .report import bootstrap_ci

    names = list(agents)
    summary = []
    for title, fn, stat, *_ in AGGREGATES:
        rate = stat == "mean" and "per 1,000" not in title
        row: dict[str, Any] = {"name": title if stat == "mean" else f"{title}, median", "values": [],
               "digits": 1 if stat == "mean" else 3, "unit": " %" if rate else ""}
        for a in names:
            vals = np.array([fn(e.metrics) for e in agents[a]], dtype=float)
            est, lo, hi = bootstrap_ci(vals, stat) if len(vals) else (math.nan,) * 3
            row["values"].append([_number(est, 3), _number(lo, 3), _number(hi, 3)])
        summary.append(row)
    missions: dict[str, dict] = {}
    for a, eps in agents.items():
        for e in eps:
            k = _key(e)
            rec = missions.get(k)
            if rec is None:
                w = np.asarray(e.mission.waypoints, dtype=float)
                rec = missions[k] = {"key": k, "labels": dict(e.scenario.labels), "seed": e.scenario.seed,
                                     "waypoints": np.round(w, 3).tolist(),
                                     "obstacles": [_obstacle_mesh(o) for o in e.mission.obstacles],
                                     "speed": _number(e.mission.reference_speed, 2), "agents": {}}
            rec["agents"][a] = {"outcome": outcome(e.metrics), "path": _thin(e.path),
                                **{key: _number(e.metrics.get(key), d) for _, key, d in MISSION_COLUMNS}}
            if e.marked is not None and e.marked.any():  # a safety filter's changed actions
                at = np.nonzero(e.marked)[0]  # step k's action moved the vehicle from path[k]
                rec["agents"][a]["marked"] = np.round(np.asarray(e.path)[at], 3).tolist()
    return {"agents": names, "summary": summary, "columns": [[t, k] for t, k, _ in MISSION_COLUMNS],
            "missions": list(missions.values())}


#: plotly.js, its 3D partial bundle (vendored: experiments/evaluation/vendor/README.md).
PLOTLY_JS = Path(__file__).with_name("vendor") / "plotly-gl3d.min.js"
#: The page template (HTML, CSS and the script): __TITLE__, __PLOTLY__ and __DATA__ are filled in.
PAGE = Path(__file__).with_name("report_page.html")



def write_report(path: str | Path, agents: dict[str, list], title: str) -> Path:
    """Write the page for ``agents`` ({label: episodes}) to ``path`` (atomically)."""
    data = json.dumps(report_data(agents), separators=(",", ":"), allow_nan=False)
    data = data.replace("</", "<\\/")  # no "</script>" inside the JSON block
    page = (PAGE.read_text().replace("__TITLE__", html.escape(title)).replace("__DATA__", data)
            .replace("__PLOTLY__", PLOTLY_JS.read_text()))
    return write_atomic(path, page)
