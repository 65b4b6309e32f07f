"""The adversarial overshoot family: missions whose cube sits where the vehicle overshoots.

    python -m experiments.adversarial            # writes configs/scenarios/adversarial_{tune,test}.yaml
    python -m experiments.adversarial --help

Each mission is built from one seed, deterministically:

1. A random four-waypoint route, v_ref in [3, 5] m/s, no obstacle and no disturbance
   (``wpmpc_gym.mission.sample_mission``).
2. The paper's MPC flies it without avoidance (DAQP, the paper's gains); the flown path is
   recorded at the control rate.
3. One waypoint is chosen at random among the two corners and the final one; its overshoot
   bulge is the flown path's excursion past it along the incoming leg's direction d (after the
   vehicle first enters its ball; for a corner within the following 4 s).
4. An axis-aligned cube (side 0.6-1.4 m) is put on that bulge: its centre on the flown path,
   its near face 0.5-1.5 m past the waypoint along d (redrawn up to 30 times, else the seed is
   skipped), and kept only if the flown path enters it (the vehicle's natural flight hits it),
   every straight leg clears it by at least 0.3 m, each leg is separable from it by one face
   plane (the paper's face rule can in principle hold both ends of every leg), and it lies
   inside the position box.

Two seed ranges, both fixed before any tuning: ``tune`` (seeds from 300000) to tune on, and
``test`` (seeds from 310000, at least 200 missions) never tuned on. The files hold the missions
only; fly them with any agent, e.g. ``python -m experiments.evaluate --scenarios
configs/scenarios/adversarial_test.yaml --mpc avoidance=predictive --solver daqp``. The files list the missions
explicitly, so the family is data: rerunning this script rewrites them byte for byte.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

import wpmpc_gym  # noqa: F401
from wpmpc_gym.config import env_config
from wpmpc_gym.mission import sample_mission
from wpmpc_gym.obstacle import Polytope

from .. import resolve_path

PAPER = resolve_path("configs/paper.yaml")
RANGES = {"tune": (300000, 100), "test": (310000, 200)}  # first seed, missions wanted
LEG_CLEARANCE_M = 0.3
GAP_M = (0.5, 1.5)
SIDE_M = (0.6, 1.4)


def blind_flight(env_overrides: dict) -> np.ndarray:
    """(k, 3) positions of the paper's MPC without avoidance on the mission, at the control rate."""
    from agents.mpc import MPCAgent

    env = gym.make("WaypointQuad-v0", config=str(PAPER), dtype="float64", **env_overrides)
    agent = MPCAgent.from_env(env, obstacle_avoidance=False, solver="daqp")
    obs, info = env.reset(seed=0)
    path = [info["position"]]
    cfg = env.unwrapped.config  # type: ignore[attr-defined]
    for _ in range(int(round(cfg.time_limit_s / cfg.control_period_s))):
        a, _ = agent.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        path.append(info["position"])
        if term or trunc:
            break
    env.close()
    return np.array(path)


def _bulge(path: np.ndarray, w: np.ndarray, j: int, radius: float, is_last: bool,
           d: np.ndarray) -> np.ndarray | None:
    """Path points past waypoint j along d: after first entering its ball (4 s for a corner)."""
    near = np.nonzero(np.linalg.norm(path - w[j], axis=1) <= radius)[0]
    if len(near) == 0:
        return None
    seg = path[near[0]:] if is_last else path[near[0]:near[0] + 40]
    return seg[(seg - w[j]) @ d > 0]


def place_cube(rng: np.random.Generator, path: np.ndarray, w: np.ndarray, radius: float,
               box_lo: np.ndarray, box_hi: np.ndarray) -> tuple[dict, str] | None:
    """An admissible cube on the overshoot bulge of one waypoint, or None (steps 3-4)."""
    q = len(w)
    j = int(rng.integers(1, q))  # a corner (1..q-2) or the final waypoint (q-1)
    is_last = j == q - 1
    d = (w[j] - w[j - 1]) / np.linalg.norm(w[j] - w[j - 1])
    past = _bulge(path, w, j, radius, is_last, d)
    if past is None or len(past) == 0:
        return None
    for _ in range(30):
        side = float(rng.uniform(*SIDE_M))
        gap = float(rng.uniform(*GAP_M))
        depth = (past - w[j]) @ d
        k = np.nonzero(depth >= gap + 0.5 * side)[0]
        if len(k) == 0:
            continue  # the overshoot does not reach that deep
        centre = past[k[0]]
        lo, hi = centre - 0.5 * side, centre + 0.5 * side
        # near face gap m past w along d: shift the cube along d so that its support is there
        support = float(np.abs(d) @ np.full(3, 0.5 * side))
        shift = gap - ((centre - w[j]) @ d - support)
        lo, hi = lo + shift * d, hi + shift * d
        if np.any(lo < box_lo) or np.any(hi > box_hi):
            continue
        cube = Polytope.box(lo, hi)
        if not np.any(cube.contains(path)):
            continue  # the natural flight must hit it
        if np.any(np.isfinite(cube.segment_entry(w[:-1], w[1:], LEG_CLEARANCE_M))):
            continue  # a straight leg passes within 0.3 m
        sa = w[:-1] @ cube.normals.T - cube.offsets
        sb = w[1:] @ cube.normals.T - cube.offsets
        if not np.all(np.any((sa >= 0) & (sb >= 0), axis=1)):
            continue  # some leg has no face plane holding both its ends
        kind = "final" if is_last else f"corner w({j + 1})"
        return {"box_min_m": [round(float(x), 4) for x in lo],
                "box_max_m": [round(float(x), 4) for x in hi]}, kind
    return None


def family(first_seed: int, count: int, max_tries: int = 20) -> list[dict]:
    """Scenario items (label, env) of ``count`` admissible missions from seeds >= first_seed."""
    cfg = env_config(PAPER)
    items: list[dict] = []
    seed = first_seed
    while len(items) < count and seed < first_seed + max_tries * count:
        rng = np.random.default_rng(seed)
        m = sample_mission(rng, cfg, n_waypoints=(4, 4), speed_m_s=(3.0, 5.0), p_obstacle=0.0,
                           p_disturbance=0.0)
        w = np.array(m["waypoints_m"], dtype=float)
        env = {"waypoints_m": [[round(float(x), 4) for x in p] for p in w],
               "reference_speed_m_s": round(float(m["reference_speed_m_s"]), 4),
               "obstacle": None, "disturbance_force_n": [0.0, 0.0, 0.0]}
        path = blind_flight(env)
        w = np.array(env["waypoints_m"])
        placed = place_cube(rng, path, w, cfg.detection_radius_m, np.array(cfg.position_min_m),
                            np.array(cfg.position_max_m))
        if placed is not None:
            env["obstacle"], kind = placed
            items.append({"label": f"s{seed} {kind}", "env": env})
        seed += 1
    return items


def write(name: str, items: list[dict], out_dir: Path) -> Path:
    first, _ = RANGES[name]
    header = (f"# The adversarial overshoot family, {name} range (seeds from {first}): "
              f"{len(items)} missions.\n"
              "# Written by `python -m experiments.adversarial` (its docstring says how each\n"
              "# mission is built); do not edit by hand. "
              + ("Tune on these." if name == "tune" else "Never tuned on.") + "\n")
    # missions only: the agent and its settings come from the command line (``--agent``,
    # ``--mpc``) or from a file that takes this axis (``mission: {from: adversarial_test.yaml}``)
    data = {"base_config": "../paper.yaml", "agent": "mpc", "axes": {"mission": items}}
    from wpmpc_gym.files import write_atomic

    return write_atomic(out_dir / f"adversarial_{name}.yaml",
                        header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out-dir", default="configs/scenarios", help="where the two files go")
    ap.add_argument("--ranges", nargs="+", choices=sorted(RANGES), default=sorted(RANGES),
                    help="which ranges to build (default both)")
    ap.add_argument("--overwrite", action="store_true", help="replace existing family files")
    args = ap.parse_args(argv)
    out = resolve_path(args.out_dir)
    from wpmpc_gym.files import FileFormatError, check_new_file

    try:
        for name in args.ranges:
            check_new_file(out / f"adversarial_{name}.yaml", args.overwrite)
    except FileFormatError as exc:
        ap.error(str(exc))
    for name in args.ranges:
        first, count = RANGES[name]
        items = family(first, count)
        print(f"{name}: {len(items)} missions from seeds {first}..; wrote {write(name, items, out)}")


if __name__ == "__main__":
    main()
