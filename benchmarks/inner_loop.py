"""How fast the inner loop realizes a commanded thrust vector (Assumption 2: f = f_bar).

From hover, the command steps to f_bar = (1, 0, m g) N (the full lateral authority of Table 1's
box) and is held; the realized thrust R(q) [0, 0, T] is sampled at every 1 ms physics step.
Prints and writes results/inner_loop.md: the times to 63 %, 90 % and 99 % of the 1 N step,
the overshoot, and the realized lateral force after one control period T = 0.1 s.

    python -m benchmarks.inner_loop
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wpmpc_gym import dynamics as D
from wpmpc_gym.config import VehicleConfig
from wpmpc_gym.vehicle import hover_rotor_speed, param_vector


def step_response(v: VehicleConfig, seconds: float = 4.0, dt: float = 1e-3) -> np.ndarray:
    p = param_vector(v)
    s = D.hover_state(1, np.zeros(3), hover_rotor_speed(v))
    cmd = np.array([[1.0, 0.0, v.mass_kg * v.gravity_m_s2]])
    none = (np.zeros((1, 8, 3)), np.ones((1, 8)), np.zeros(1, np.int64))
    out, rec, fx = np.zeros((1, 3)), np.zeros((1, 4)), []
    for _ in range(int(seconds / dt)):
        D.advance(s, cmd, np.zeros((1, 3)), p, 1, dt, *none, np.full(3, -1e9), np.full(3, 1e9), rec)
        D.realized_thrust(s, p, out)
        fx.append(out[0, 0])
    return np.array(fx)


def _t(fx: np.ndarray, frac: float, dt: float = 1e-3) -> float:
    k = np.nonzero(fx >= frac)[0]
    return (k[0] + 1) * dt if len(k) else float("nan")


def main() -> None:
    rows = ["# Inner loop: realized thrust after a commanded step of 1 N in x", "",
            "Produced by `python -m benchmarks.inner_loop`. From hover, f_bar steps to (1, 0, m g) N.", "",
            "| attitude gains | t 63 % [s] | t 90 % [s] | t 99 % [s] | overshoot [%] | f_x after T = 0.1 s [N] |",
            "|---|---|---|---|---|---|"]
    for name, veh in [("paper: Kp = 20, Kd = 8 (J-scaled)", VehicleConfig()),
                      ("fast variant: Kp = 400, Kd = 40", VehicleConfig(attitude_kp_1_s2=400.0,
                                                                      attitude_kd_1_s=40.0))]:
        fx = step_response(veh)
        rows.append(f"| {name} | {_t(fx, 0.63):.3f} | {_t(fx, 0.90):.3f} | {_t(fx, 0.99):.3f} | "
                    f"{100 * max(fx.max() - 1.0, 0.0):.1f} | {fx[99]:.3f} |")
    text = "\n".join(rows) + "\n"
    print(text)
    Path("results").mkdir(exist_ok=True)
    Path("results/inner_loop.md").write_text(text)


if __name__ == "__main__":
    main()
