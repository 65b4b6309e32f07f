"""The rgb_array renderer of wpmpc-gym 0.3 (two matplotlib projections), kept unchanged as the
baseline ``benchmarks.render`` measures the 3D view against."""

from __future__ import annotations

import numpy as np

from wpmpc_gym.render import obstacle_outline


def render_scene(path: np.ndarray, mission, cfg, size_px: tuple[int, int] = (960, 480)) -> np.ndarray:
    """(H, W, 3) uint8 image of the scene: flown path so far, waypoints, obstacle, vehicle."""
    # A bare Figure on an Agg canvas: no pyplot, so the caller's backend and figures are untouched.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dpi = 96
    fig = Figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    axs = fig.subplots(1, 2)
    w = mission.waypoints
    for ax, (i, j), name in zip(axs, [(0, 1), (0, 2)], ["Y", "Z"]):
        if mission.obstacle is not None:
            hull = obstacle_outline(mission.obstacle.vertices, (i, j))
            ax.fill(hull[:, 0], hull[:, 1], color="red", alpha=0.5)
        ax.plot(w[:, i], w[:, j], "k--", lw=1)
        ax.plot(w[:-1, i], w[:-1, j], "b*", ms=10)
        ax.plot(w[-1, i], w[-1, j], "r*", ms=12)
        if len(path):
            ax.plot(path[:, i], path[:, j], "b-", lw=1.5)
            ax.plot(path[-1, i], path[-1, j], "ko", ms=5)
        ax.set_xlabel("X_G [m]")
        ax.set_ylabel(f"{name}_G [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.canvas.draw()
    canvas = FigureCanvasAgg(fig) if not isinstance(fig.canvas, FigureCanvasAgg) else fig.canvas
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
