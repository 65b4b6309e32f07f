"""Rendering benchmark: frame time of the 3D view against the alternatives, and a recorded episode.

    python -m benchmarks.render            # about a minute; writes results/benchmarks_render.md
    python -m benchmarks.render --quick    # a few seconds

Measured in one run on the same scene (the paper's trajectory 1, 80 steps into the MPC's flight):
* the 3D view (``wpmpc_gym.render3d``: numpy projection, Pillow's C rasterizer), at the default
  800 x 600, through ``env.render()``;
* the 0.3 renderer (two matplotlib projections, ``benchmarks/legacy_render.py``), 960 x 480;
* the same 3D scene drawn with matplotlib's mplot3d (faces, route, trail, vehicle arms), 800 x 600:
  the library a reader would reach for first;
* a 400-step episode recorded to mp4 with Gymnasium's ``RecordVideo`` (hover thrust, so that the
  time is rendering and encoding), wall time.
Medians of repeated frames; the ratio columns are against the 3D view.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401
from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym.files import write_atomic


def _median_ms(f, n: int) -> float:
    f()
    t = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(t))


def _scene():
    from agents.mpc import MPCAgent

    env = gym.make("WaypointQuad-v0", render_mode="rgb_array", config="paper")
    obs, _ = env.reset(seed=0)
    mpc = MPCAgent.from_env(env, solver="daqp")
    for _ in range(80):
        obs, *_ = env.step(mpc.predict(obs)[0])
    return env


def _mplot3d(env) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from wpmpc_gym.render3d import rotation

    u = env.unwrapped
    fig = Figure(figsize=(8, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    ob = u.mission.obstacle
    faces, _ = ob.face_polygons()
    ax.add_collection3d(Poly3DCollection(faces, facecolor="tab:red", alpha=0.8))
    w = u.mission.waypoints
    ax.plot(w[:, 0], w[:, 1], w[:, 2], "k--")
    path = np.array(u._path)
    ax.plot(path[:, 0], path[:, 1], path[:, 2], "b-")
    p = path[-1]
    R = rotation(u._core.state[0, 6:10])
    for e in (R[:, 0], -R[:, 0], R[:, 1], -R[:, 1]):
        q = p + 0.8 * e
        ax.plot([p[0], q[0]], [p[1], q[1]], [p[2], q[2]], "k-")
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[:, :, :3]


def _record_seconds(steps: int) -> float:
    from gymnasium.wrappers import RecordVideo

    with tempfile.TemporaryDirectory() as d:
        env = RecordVideo(gym.make("WaypointQuad-v0", render_mode="rgb_array", obstacle=None,
                                   time_limit_s=steps * 0.1), d, disable_logger=True)
        t0 = time.perf_counter()
        env.reset(seed=0)
        done = False
        while not done:
            *_, term, trunc, _ = env.step(np.array([0.0, 0.0, 9.81]))
            done = term or trunc
        env.close()
        return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (CI)")
    add_report_arguments(ap, "results/benchmarks_render.md")
    args = parse_report_args(ap, argv)
    n = 5 if args.quick else 40
    from benchmarks.legacy_render import render_scene

    env = _scene()
    u = env.unwrapped
    new = _median_ms(env.render, n)
    legacy = _median_ms(lambda: render_scene(np.array(u._path), u.mission, u.episode_config), max(3, n // 4))
    m3d = _median_ms(lambda: _mplot3d(env), max(3, n // 4))
    steps = 100 if args.quick else 400
    rec = _record_seconds(steps)
    rows = [("3D view, render3d (numpy + Pillow), 800 x 600", new, 1.0),
            ("0.3 renderer: two matplotlib projections, 960 x 480", legacy, legacy / new),
            ("the 3D scene in matplotlib mplot3d, 800 x 600", m3d, m3d / new)]
    lines = ["# Rendering benchmark", "",
             f"`python -m benchmarks.render{' --quick' if args.quick else ''}` on {platform.machine()}, "
             f"{os.cpu_count()} cores, Python {platform.python_version()}; medians of {n} frames "
             "(the paper's trajectory 1, 80 steps into the MPC's flight).", "",
             "| renderer | frame [ms] | x the 3D view |", "|---|---|---|",
             *[f"| {a} | {b:.1f} | {c:.1f} |" for a, b, c in rows], "",
             f"A {steps}-step episode recorded to mp4 with Gymnasium's RecordVideo (hover thrust): "
             f"{rec:.1f} s wall ({1e3 * rec / (steps + 1):.1f} ms a frame, rendering and encoding).", ""]
    text = "\n".join(lines)
    print(text)
    write_atomic(args.out, text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
