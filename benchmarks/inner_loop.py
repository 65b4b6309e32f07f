"""How fast the inner loop realizes a commanded thrust vector (Assumption 2: f = f_bar).

From hover, the command steps to f_bar = (1, 0, m g) N (the full lateral authority of Table 1's
box) and is held; the realized thrust R(q) [0, 0, T] is sampled at every 1 ms physics step.
Prints and writes results/inner_loop.md: the times to 63 %, 90 % and 99 % of the 1 N step,
the overshoot, the realized lateral force after one control period T = 0.1 s, and the first-order
lag identified from the response (the MPC's lag model, ``agents.mpc.lag_time_constants``): its
mean delay (the integral of 1 - f_x, the time constant of the first-order lag with the same
first moment) and the least-squares fit of 1 - exp(-t / tau), beside K_d / K_p.

    python -m benchmarks.inner_loop [--out results/inner_loop.md]
"""

from __future__ import annotations

import argparse

import numpy as np

from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym import dynamics as D
from wpmpc_gym.config import VehicleConfig
from wpmpc_gym.files import write_atomic
from wpmpc_gym.records import World, empty_obstacles
from wpmpc_gym.vehicle import hover_rotor_speed, param_vector


def step_response(v: VehicleConfig, seconds: float = 4.0, dt: float = 1e-3) -> np.ndarray:
    p = param_vector(v)
    s = D.hover_state(1, np.zeros(3), hover_rotor_speed(v))
    cmd = np.array([[1.0, 0.0, v.mass_kg * v.gravity_m_s2]])
    veh, none = D.vehicles(s, p), empty_obstacles(1, 1, 8)
    world = World(dt, 1, np.full(3, -1e9), np.full(3, 1e9))
    out, rec, fx = np.zeros((1, 3)), np.zeros((1, D.REC_DIM)), []
    for _ in range(int(seconds / dt)):
        D.advance(veh, cmd, np.zeros((1, 3)), none, world, rec)
        D.realized_thrust(veh, out)
        fx.append(out[0, 0])
    return np.array(fx)


def _t(fx: np.ndarray, frac: float, dt: float = 1e-3) -> float:
    k = np.nonzero(fx >= frac)[0]
    return (k[0] + 1) * dt if len(k) else float("nan")


def first_order_fit(fx: np.ndarray, dt: float = 1e-3) -> tuple[float, float]:
    """(mean delay, least-squares tau) of a unit step response sampled every dt from t = dt."""
    t = dt * np.arange(1, len(fx) + 1)
    mean_delay = float(np.sum(1.0 - fx) * dt)
    taus = np.linspace(0.01, 2.0, 1991)
    sse = [float(np.sum((fx - (1 - np.exp(-t / tau))) ** 2)) for tau in taus]
    return mean_delay, float(taus[int(np.argmin(sse))])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_report_arguments(ap, "results/inner_loop.md")
    args = parse_report_args(ap, argv)
    rows = ["# Inner loop: realized thrust after a commanded step of 1 N in x", "",
            "Produced by `python -m benchmarks.inner_loop`. From hover, f_bar steps to (1, 0, m g) N. "
            "Identified first-order lag: the mean delay (integral of 1 - f_x) and the least-squares "
            "tau of 1 - exp(-t / tau); the MPC's lag model uses K_d / K_p.", "",
            "| attitude gains | t 63 % [s] | t 90 % [s] | t 99 % [s] | overshoot [%] | f_x after T = 0.1 s [N] "
            "| mean delay [s] | least-squares tau [s] | K_d / K_p [s] |",
            "|---|---|---|---|---|---|---|---|---|"]
    for name, veh in [("paper: Kp = 20, Kd = 8 (J-scaled)", VehicleConfig()),
                      ("fast variant: Kp = 400, Kd = 40", VehicleConfig(attitude_kp_1_s2=400.0,
                                                                      attitude_kd_1_s=40.0))]:
        fx = step_response(veh)
        delay, tau = first_order_fit(fx)
        rows.append(f"| {name} | {_t(fx, 0.63):.3f} | {_t(fx, 0.90):.3f} | {_t(fx, 0.99):.3f} | "
                    f"{100 * max(fx.max() - 1.0, 0.0):.1f} | {fx[99]:.3f} | {delay:.3f} | {tau:.3f} | "
                    f"{veh.attitude_kd_1_s / veh.attitude_kp_1_s2:.3f} |")
    text = "\n".join(rows) + "\n"
    print(text)
    write_atomic(args.out, text)


if __name__ == "__main__":
    main()
