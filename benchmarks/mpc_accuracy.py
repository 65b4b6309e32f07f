"""Accuracy of the MPC's QP solves against a high-accuracy reference, over paper scenarios.

At every step of every scenario the hard QP the agent solves (same P, q, A, l, u) is solved again
by DAQP with primal_tol 1e-12 (cold start); the applied-input difference is
m * |Delta u*_OSQP - Delta u*_ref|_inf in newtons. Prints the fraction of steps within 1e-3 N
and the worst case, and writes results/mpc_accuracy.md.

    python -m benchmarks.mpc_accuracy [--solver osqp|daqp] [--quick]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import daqp
import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent
from agents.qp import INF, make_backend
from experiments.evaluation.cli import add_report_arguments, parse_report_args
from experiments.evaluation.scenarios import paper_trajectories
from wpmpc_gym.files import write_atomic


class Recorder:
    """Wraps a backend: forwards solve(), and re-solves the same QP with a tight DAQP."""

    def __init__(self, inner, H, dynamic_rows, errors: list[float]):
        self.inner, self.H = inner, H
        self.A = None
        self.inner_dyn_rows = dynamic_rows
        self.errors = errors
        self.name = inner.name

    def solve(self, q, l, u, dynamic_values=None):
        res = self.inner.solve(q, l, u, dynamic_values)
        if self.A is None:
            self.A = np.array(self.inner.A if hasattr(self.inner, "A") else
                              self.inner.A_csc.toarray())
        if dynamic_values is not None:
            self.A[self.inner_dyn_rows] = dynamic_values
        x, _, flag, _ = daqp.solve(self.H, q, self.A, np.minimum(u, INF), np.maximum(l, -INF),
                                   primal_tol=1e-12)
        if res.x is not None and flag == 1:
            self.errors.append(float(np.abs(res.x[:3] - x[:3]).max()))
        return res

    def reset(self):
        self.inner.reset()


def run(solver: str, quick: bool) -> tuple[np.ndarray, list[str]]:
    scen = []
    for traj in (1, 2):
        for v in ((4.0,) if quick else (3.0, 4.0, 5.0)):
            for beta in ((1.0,) if quick else (0.1, 0.5, 1.0)):
                scen.append((traj, v, beta))
    errs, names = [], []
    trajs = paper_trajectories()
    for traj, v, beta in scen:
        env = gym.make("WaypointQuad-v0", reference_speed=v, **trajs[f"traj{traj}"],
                       time_limit_s=10.0 if quick else 40.0, dtype="float64")
        errors: list[float] = []
        nv = 3 * 20

        def factory(name, P, A, pattern, dyn, settings, errors=errors, nv=nv):
            backend = make_backend(name, P, A, pattern, dyn, settings)
            return Recorder(backend, P, dyn, errors) if P.shape[0] == nv else backend  # hard QP only

        agent = MPCAgent.from_env(env, solver=solver, perception_radius_m=beta,
                                  backend_factory=factory)
        obs, _ = env.reset(seed=0)
        while True:
            a, _ = agent.predict(obs)
            obs, _, term, trunc, _ = env.step(a)
            if term or trunc:
                break
        errs += errors
        names.append(f"traj{traj} v={v} beta={beta}: {len(errors)} steps, worst "
                      f"{max(errors):.2e} N")
    return np.array(errs) * env.unwrapped.config.vehicle.mass_kg, names


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--solver", default="osqp", choices=["osqp", "daqp"], help="QP backend to check")
    ap.add_argument("--quick", action="store_true", help="fewer steps, for CI")
    add_report_arguments(ap, None, "the Markdown report (default results/mpc_accuracy_<solver>.md)")
    args = parse_report_args(ap, argv, lambda a: f"results/mpc_accuracy_{a.solver}.md")
    e, names = run(args.solver, args.quick)
    within = float(np.mean(e <= 1e-3))
    text = "\n".join([
        f"# MPC solve accuracy ({args.solver})", "",
        f"Produced by `python -m benchmarks.mpc_accuracy --solver {args.solver}"
        f"{' --quick' if args.quick else ''}`. Applied input vs a DAQP solve at primal_tol 1e-12 of"
        " the same QP, over the paper's trajectories and beta values (no disturbance).", "",
        f"- steps compared (hard QP feasible): {len(e)}",
        f"- within 1e-3 N: **{100 * within:.2f} %** (requirement: >= 99 %)",
        f"- median {np.median(e):.2e} N, p99 {np.percentile(e, 99):.2e} N, worst **{e.max():.2e} N**",
        "", *[f"- {n}" for n in names], ""])
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, text)


if __name__ == "__main__":
    main()
