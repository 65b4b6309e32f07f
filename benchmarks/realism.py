"""Realism benchmark: batched env throughput with every real-world feature on, against the same
env with them off, in the same run (``wpmpc_gym.realism``). Prints and writes
results/benchmarks_realism.md.

    python -m benchmarks.realism              # about a minute
    python -m benchmarks.realism --quick      # a few seconds

Both envs fly the same random missions under the same policy, a saturated PD law towards the
current waypoint on the rl observation (normalized units); it keeps the vehicles inside the box
in both envs, so that episodes end at the time limit and the reset rate, which a random policy
would make depend on the drawn masses and the wind, is the same (the resets are counted and
printed); "on" draws a
randomized vehicle, moderate turbulence about a 0-2 m/s mean wind through the body drag,
nominal sensor noise and one step of action and observation delay per episode. The two are
timed in alternation (ABAB...), so drift of the machine's speed hits both; the ratio is of the
medians. Target (issue 33): on >= 0.7x off at 256 vehicles.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

from wpmpc_gym.files import write_atomic

ROOT = Path(__file__).resolve().parents[1]
ON = dict(vehicle_randomization={"mass_kg": [0.75, 1.25], "inertia_kg_m2": [0.8, 1.2],
                                 "motor_time_constant_s": [1.0, 4.0]},
          wind={"mean_speed_m_s": [0.0, 2.0], "turbulence": "moderate"},
          vehicle={"drag_coefficients_n_s_m": [0.1, 0.1, 0.05]},
          sensor_noise="nominal", action_delay_steps=1, observation_delay_steps=1)


def make(n: int, on: bool):
    from wpmpc_gym.vector_env import WaypointQuadVectorEnv

    kw = dict(random_mission=True, observation="rl", normalize_actions=True, time_limit_s=10.0)
    env = WaypointQuadVectorEnv(n, **kw, **(ON if on else {}))
    env.reset(seed=0)
    return env


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--vehicles", type=int, default=256)
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks_realism.md"))
    args = ap.parse_args(argv)
    n = args.vehicles
    steps, rounds = (20, 3) if args.quick else (100, 9)
    envs = {"off": make(n, False), "on": make(n, True)}
    obs = {k: e.reset(seed=0)[0] for k, e in envs.items()}
    resets = {k: 0 for k in envs}
    # PD gains per normalized unit: 1 horizontal unit is 1 m/s^2, 1 vertical unit about 10 m/s^2
    kp, kd = np.array([0.3, 0.3, 0.03]), np.array([0.8, 0.8, 0.08])

    def run(name: str, k_steps: int) -> None:
        e, o = envs[name], obs[name]
        for _ in range(k_steps):
            to_wp, v = 10.0 * o[:, 0:3], 5.0 * o[:, 16:19]  # RL_TO_WAYPOINT (1/10 m), RL_VELOCITY (1/5 m/s)
            o, _, term, trunc, _ = e.step(np.clip(kp * to_wp - kd * v, -1.0, 1.0))
            resets[name] += int(np.sum(term | trunc))
        obs[name] = o

    for name in envs:  # compile and warm
        run(name, 5)
    times: dict[str, list[float]] = {"off": [], "on": []}
    for _ in range(rounds):
        for name in envs:
            t0 = time.perf_counter()
            run(name, steps)
            times[name].append(time.perf_counter() - t0)
    rate = {k: n * steps / float(np.median(v)) for k, v in times.items()}
    ratio = rate["on"] / rate["off"]
    lines = [
        "# Realism benchmark (`python -m benchmarks.realism" + (" --quick" if args.quick else "") + "`)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {n} vehicles, {steps} control steps "
        f"per timing, {rounds} alternating rounds, medians. Features on: {ON}.",
        "",
        "| env | control steps / s (all vehicles) |",
        "|---|---|",
        f"| features off | {rate['off']:,.0f} |",
        f"| features on | {rate['on']:,.0f} |",
        "",
        f"Episodes ended during the run (all timed and warm-up steps): off {resets['off']}, on {resets['on']}.",
        "",
        f"Ratio on / off: **{ratio:.2f}x** (target >= 0.7x).",
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if not args.quick:
        write_atomic(Path(args.out), text)


if __name__ == "__main__":
    main()
