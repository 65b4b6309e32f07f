"""Check (and document) the placement of the paper-set cubes against the rule of configs/README.md.

For each trajectory of ``configs/scenarios/paper.yaml``, flies the MPC without the obstacle
(paper gains, no disturbance) at v_ref = 3, 4, 5 m/s and reports: the overshoot (the largest
excursion beyond the corner the cube guards), whether the flight passes through the cube, the
time at which the x (traj1) / z (traj2) thrust first saturates against the overshoot versus
the time the corner's waypoint is reached, and, statically, which face plane separates the cube
from each straight leg. Prints and writes results/cube_placement.md.

    python -m experiments.cube_placement [--out results/cube_placement.md]
"""

from __future__ import annotations

import argparse
from typing import Any

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent
from wpmpc_gym.files import write_atomic
from wpmpc_gym.obstacle import Polytope

from ..evaluation.cli import add_report_arguments, parse_report_args
from ..evaluation.scenarios import load_scenarios

#: per trajectory: the corner waypoint index, the overshoot axis and its sign
CORNERS = {"traj1": (1, 0, +1.0), "traj2": (2, 2, -1.0)}


def separating_faces(poly: Polytope, waypoints: np.ndarray) -> list[int | None]:
    """For each leg, a face whose exterior half-space holds both of its ends (None if none)."""
    out = []
    normals, offsets = poly.planes
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        ok = np.nonzero((normals @ a >= offsets) & (normals @ b >= offsets))[0]
        out.append(int(ok[0]) if len(ok) else None)
    return out


def fly_without_obstacle(waypoints, v: float, cube_spec, corner: int, axis: int, sign: float,
                         config: str | None) -> dict:
    env = gym.make("WaypointQuad-v0", config=config, waypoints=waypoints, reference_speed=v,
                   obstacle=None)
    agent = MPCAgent.from_env(env, solver="daqp", obstacle_avoidance=False)
    cube = Polytope.from_spec(cube_spec)
    assert cube is not None, "the placement check needs a cube"
    u: Any = env.unwrapped
    cfg = u.config
    obs, info = env.reset(seed=0)
    f_lim = cfg.thrust_min_n[axis] if sign > 0 else cfg.thrust_max_n[axis]
    points, t_sat, t_corner, leg = [info["position"]], None, None, [0]
    for k in range(400):
        a, _ = agent.predict(obs)
        if t_sat is None and abs(a[axis] - f_lim) < 1e-6:
            t_sat = k * cfg.control_period_s
        obs, _, term, trunc, info = env.step(a)
        points.append(info["position"])
        leg.append(info["waypoint_index"])
        if t_corner is None and info["waypoint_index"] > corner:
            t_corner = info["time_s"]
        if term or trunc:
            break
    path = np.array(points)
    w = np.asarray(waypoints, dtype=float)[corner]
    # the overshoot: while the corner or the waypoint after it is the current one
    near = np.isin(np.array(leg), (corner, corner + 1))
    excursion = np.where(near, sign * (path[:, axis] - w[axis]), -np.inf)
    k = int(np.argmax(excursion))
    return {"apex": path[k], "excursion_m": float(excursion[k]),
            "enters_cube": bool(np.any(cube.contains(path))), "t_saturated_s": t_sat,
            "t_corner_s": t_corner}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_report_arguments(ap, "results/cube_placement.md")
    args = parse_report_args(ap, argv)
    base, scenarios, raw = load_scenarios("configs/scenarios/paper.yaml")
    lines = ["# Cube placement check", "",
             "Produced by `python -m experiments.cube_placement`: the MPC flown without the obstacle "
             "(paper gains, no disturbance), and the face planes that separate each cube from "
             "each straight leg.", ""]
    for item in raw["axes"]["trajectory"]:
        name, env = item["label"], item["env"]
        corner, axis, sign = CORNERS[name]
        poly = Polytope.from_spec(env["obstacle"])
        assert poly is not None, f"{name}: the scenario file gives no cube"
        w = np.array(env["waypoints_m"], dtype=float)
        seps = separating_faces(poly, w)
        lines += [f"## {name}: cube {env['obstacle']}", "",
                  "Separating face per leg (index into [+x, +y, +z, -x, -y, -z]): "
                  + ", ".join(f"leg {i + 1}: {s}" for i, s in enumerate(seps)), "",
                  f"| v_ref [m/s] | apex beyond w({corner + 1}) along {'xyz'[axis]} [m] | apex (x, y, z) [m] | "
                  "no-avoidance flight enters the cube | thrust saturated against it from [s] | "
                  f"w({corner + 1}) reached at [s] |", "|---|---|---|---|---|---|"]
        for v in (3.0, 4.0, 5.0):
            r = fly_without_obstacle(env["waypoints_m"], v, env["obstacle"], corner, axis, sign,
                                     str(base))
            lines.append(f"| {v} | {r['excursion_m']:.2f} | {np.round(r['apex'], 2).tolist()} | "
                         f"{'yes' if r['enters_cube'] else 'no'} | "
                         f"{'never' if r['t_saturated_s'] is None else round(r['t_saturated_s'], 2)} | "
                         f"{round(r['t_corner_s'], 2)} |")
        lines.append("")
    text = "\n".join(lines)
    print(text)

    write_atomic(args.out, text)


if __name__ == "__main__":
    main()
