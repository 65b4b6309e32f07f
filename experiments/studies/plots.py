"""Figures 2 and 3 of the paper: rows v_ref = 3, 4, 5 m/s, columns "without deviation" and
beta = 0.1, 0.5, 1.0 m; flown path solid blue, parts inside the obstacle green, reference
dashed, waypoints as stars (the last one red), the obstacle red. Trajectory 1 in the X-Y plane
(Figure 2), trajectory 2 in the X-Z plane (Figure 3); one figure per disturbance and inner loop.
"""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from wpmpc_gym.render import obstacle_outline  # noqa: E402

PLANES = {"traj1": ((0, 1), "Figure 2", "Y"), "traj2": ((0, 2), "Figure 3", "Z")}


def draw_episode(ax, ep, axes: tuple[int, int]) -> None:
    i, j = axes
    for obstacle in ep.mission.obstacles:  # every obstacle of the mission
        hull = obstacle_outline(obstacle.vertices, axes)
        ax.fill(hull[:, 0], hull[:, 1], color="red", alpha=0.6, lw=0)
    w = ep.mission.waypoints
    ax.plot(w[:, i], w[:, j], "k--", lw=0.8)
    p = ep.path
    ax.plot(p[:, i], p[:, j], "-", color="tab:blue", lw=1.2)
    for k in np.nonzero(ep.inside)[0]:
        ax.plot(p[k:k + 2, i], p[k:k + 2, j], "-", color="limegreen", lw=2.0)
    ax.plot(w[:-1, i], w[:-1, j], "*", color="tab:blue", ms=8)
    ax.plot(w[-1, i], w[-1, j], "*", color="red", ms=10)
    ax.grid(True, alpha=0.3)


def paper_figures(episodes: list, out: Path) -> list[Path]:
    """Write one PNG per (trajectory, disturbance, inner loop); returns their paths."""
    need = {"trajectory", "speed", "avoidance"}
    if not episodes or not need <= set(episodes[0].scenario.labels):
        return []
    groups: dict[tuple, list] = {}
    for e in episodes:
        lab = e.scenario.labels
        key = tuple((k, v) for k, v in lab.items() if k not in ("speed", "avoidance"))
        groups.setdefault(key, []).append(e)
    written = []
    for key, eps in groups.items():
        d = dict(key)
        traj = d.get("trajectory", "traj1")
        axes, fig_name, vname = PLANES.get(traj, ((0, 1), "Figure", "Y"))
        speeds = sorted({e.scenario.labels["speed"] for e in eps}, key=float)
        cols = list(dict.fromkeys(e.scenario.labels["avoidance"] for e in eps))
        fig, axs = plt.subplots(len(speeds), len(cols), figsize=(3.2 * len(cols), 2.6 * len(speeds)),
                                squeeze=False, sharex=True, sharey=True)
        for e in eps:
            r = speeds.index(e.scenario.labels["speed"])
            c = cols.index(e.scenario.labels["avoidance"])
            draw_episode(axs[r, c], e, axes)
        for c, name in enumerate(cols):
            axs[0, c].set_title(name.replace("beta", "β") + (" [m]" if "beta" in name else ""))
            axs[-1, c].set_xlabel("X_G [m]")
        for r, v in enumerate(speeds):
            axs[r, 0].set_ylabel(f"v̄ = {v} m/s\n{vname}_G [m]")
        rest = ", ".join(f"{k}: {v}" for k, v in key if k != "trajectory")
        fig.suptitle(f"{fig_name} ({traj}, {rest})", fontsize=10)
        fig.tight_layout()
        slug = re.sub(r"[^A-Za-z0-9]+", "_", "_".join(v for _, v in key)).strip("_")
        path = out / f"{fig_name.lower().replace(' ', '')}_{slug}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
