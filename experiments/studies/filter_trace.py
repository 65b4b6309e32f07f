"""One mission under the safety filter, step by step: why its certified set emptied.

    python -m experiments.studies.filter_trace --scenarios robustness --label nominal --seed 940010 \
        --agent filtered:results/ppo/seed3 [--from 10] [--to 25]
    python -m experiments.studies.filter_trace --scenarios course_hard_heldout \
        --collisions results/courses/ppo_rl4_seed0_filtered/hard/episodes.csv \
        --agent filtered:results/courses/ppo_rl4/seed0

The second form traces every collided mission of an evaluation's ``episodes.csv`` (flown again
with the agent given) and prints one row each: the step at which the filter's last run of steps
without a certified plan before the entry began (its onset), the clearance and speed there, and
which rows the plan of the step before broke at the onset: from the measured state only (the
model's one-step error emptied the set), or from the predicted state too (the rows changed).

Flies the mission of the scenario file whose labels include ``--label`` and whose seed is
``--seed`` with the filtered agent, and prints per step: the clearance to the nearest obstacle
(m), the speed and the closing speed towards it (m/s), the tilt of the body axis (degrees), the
proposal and the applied thrust (N, frame G), whether the filter changed it and the QP's status
(``soft_fallback``: no plan kept the rows), and the design model's one-step error: the realized
acceleration at the next step (``agents.mpc.model.realized_acceleration``, from the observation)
less the design model's prediction of it from this step's state and applied input (m/s^2, G).
Infeasible steps are checked twice more: the same step's QP with its obstacle rows dropped, and
with the state the design model predicted from the previous step in place of the measured one
(``feasible without obstacle rows`` / ``from the predicted state``): which rows and which error
emptied the set. They also name the rows the last step's plan, shifted by a step (its last input
held), breaks at this step's QP, from the measured state and from the predicted one (``last plan
breaks``): rows broken only from the measured state were lost to the model's one-step error; rows
broken from the predicted state too are rows that changed between the steps (an obstacle newly
observed or activated, planes re-derived, the position box the plan runs into).
``results/safety_filter/README.md`` quotes the missions it traced.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.mpc import condensed
from agents.mpc.model import lag_decay, magnitude_coupling, realized_acceleration
from wpmpc_gym import observation as ob

from ..evaluation.agent_spec import make_agent_factory
from ..evaluation.scenarios import scenario_set


class _Checks:
    """Wraps ``CondensedMPC.certify`` to test an infeasible step's QP without its obstacle rows
    and from the state predicted at the previous step (the filter's own result is unchanged)."""

    def __init__(self, agent: Any):
        self.mpc = agent.mpc
        self.prev: dict | None = None
        self.last: dict[str, bool | str] = {}
        self._orig = condensed.CondensedMPC.certify
        checks = self

        def certify(qp: Any, z: np.ndarray, u_prev: np.ndarray, *args: Any, **kw: Any) -> Any:
            sol, ok = checks._orig(qp, z, u_prev, *args, **kw)
            checks.last = {}
            if sol.status.value in ("soft_fallback", "hold_fallback"):
                ybar, planes, terminal, v_now = args[1], args[2], args[4], args[5]
                q, _, lb, ub, rows, _ = qp._step_qp(z, u_prev, ybar, planes, terminal, v_now)
                w = qp.tracking_weight
                lb_free = lb.copy()
                lb_free[qp._obs0:qp._inp0] = -np.inf
                free = qp._guarded(qp.hard, w * q, lb_free, ub, rows)
                checks.last["feasible without obstacle rows"] = free.x is not None
                if checks.prev is not None:
                    shifted = np.concatenate([checks.prev["dU"][3:], np.zeros(3)])
                    broken = _broken_rows(qp, rows, lb, ub, shifted)
                    zp = checks.mpc._At @ checks.prev["z"] + checks.mpc._Bt @ checks.prev["du"]
                    qp_, _, lb_p, ub_p, rows_p, _ = qp._step_qp(zp, u_prev, ybar, planes, terminal,
                                                                 checks.prev["v"] + zp[3:6])
                    pred = qp._guarded(qp.hard, w * qp_, lb_p, ub_p, rows_p)
                    checks.last["from the predicted state"] = pred.x is not None
                    checks.last["last plan breaks"] = (
                        f"{broken or 'none'} (from the predicted state: "
                        f"{_broken_rows(qp, rows_p, lb_p, ub_p, shifted) or 'none'})")
            checks.prev = {"z": z.copy(), "du": sol.dU[:3].copy(), "dU": sol.dU.copy(), "v": args[5].copy()}
            return sol, ok

        condensed.CondensedMPC.certify = certify  # type: ignore[method-assign,assignment]

    def close(self) -> None:
        condensed.CondensedMPC.certify = self._orig  # type: ignore[method-assign]


def _broken_rows(qp: Any, rows: np.ndarray, lb: np.ndarray, ub: np.ndarray, dU: np.ndarray,
                 tol: float = 1e-6) -> str:
    """The rows of the QP (its dynamic rows' values ``rows``, bounds ``lb``, ``ub``) that the plan
    ``dU`` (3N,) breaks by more than ``tol``, grouped: "obstacle 1 steps 5-7 (0.15 m), box z
    steps 17-19 (1.1 m), terminal 0 (0.3)", with the largest violation of each group."""
    A = qp.A_hard.copy()
    A[qp.obs_rows] = rows
    r = A @ dU
    viol = np.maximum(lb - r, r - ub)
    N = qp.N
    groups: dict[str, list] = {}
    for j in np.nonzero(viol > tol)[0].tolist():
        if j < qp._obs0:
            key, step = f"box {'xyz'[j % 3]}", j // 3
        elif j < qp._inp0:
            p, step = divmod(j - qp._obs0, N)
            key = f"obstacle {p}"
        elif j < qp._term0:
            key, step = f"thrust {'xyz'[(j - qp._inp0) % 3]}", (j - qp._inp0) // 3
        else:
            key, step = f"terminal {(j - qp._term0) // qp.n_term}", -1
        g = groups.setdefault(key, [[], 0.0])
        if step >= 0:
            g[0].append(step)
        g[1] = max(g[1], float(viol[j]))
    return ", ".join(f"{k}" + (f" steps {min(s)}-{max(s)}" if s else "") + f" ({v:.2f})"
                     for k, (s, v) in groups.items())


def trace(scenarios: str, label: str, seed: int, spec: str, first: int = 0, last: int = 10**9) -> list[str]:
    """The table's lines (module docstring)."""
    full = scenario_set(scenarios)
    picked = [s for s in full.scenarios if s.seed == seed and label in s.labels.values()]
    if not picked:
        raise SystemExit(f"no scenario with label {label!r} and seed {seed} in {scenarios}")
    sc = picked[0]
    fac = make_agent_factory(spec)
    env = gym.make("WaypointQuad-v0", config=str(full.base) if full.base else None,
                   **{**sc.env, **fac.env_overrides}, vehicle=sc.vehicle)
    agent = fac(env, sc)
    limit_s = float(env.unwrapped.config.time_limit_s)  # type: ignore[attr-defined]
    if not hasattr(agent, "mpc") or not hasattr(agent, "paper_dim"):
        raise SystemExit(f"{spec!r} is not a filtered agent (write filtered:<agent>)")
    mpc = agent.mpc
    checks = _Checks(agent)
    g = np.array([0.0, 0.0, -mpc.env_cfg.vehicle.gravity_m_s2])
    e = lag_decay(mpc.T, mpc.lag_s) if mpc.lag_s is not None else np.zeros(3)
    lines = [f"# {sc.name}, seed {seed}, {spec}", "",
             "| step | clearance [m] | speed [m/s] | closing [m/s] | tilt [deg] | proposal [N] | applied [N] "
             "| changed | status | model error of a at the next step [m/s^2] | with the magnitude coupling "
             "[m/s^2] | checks |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    obs, _ = env.reset(seed=sc.seed)
    agent.reset()
    pending: list[Any] = []
    try:
        for k in range(int(limit_s / mpc.T) + 1):
            p = obs[-agent.paper_dim:]
            a_now = realized_acceleration(p, mpc.mass, g)
            if pending:  # the previous step's row, completed with the error of its prediction
                row, a_pred, a_pred_c = pending.pop()
                row[9] = np.array2string(a_now - a_pred, precision=2, suppress_small=True)
                row[10] = np.array2string(a_now - a_pred_c, precision=2, suppress_small=True)
                if first <= row[0] <= last:
                    lines.append("| " + " | ".join(str(c) for c in row) + " |")
            act, _ = agent.predict(obs)
            plan = mpc.last_plans[0]
            proposed = agent.proposal_thrust(agent.last_proposals[0])
            f = plan.thrust_n if agent.last_intervened[0] else proposed
            u = f / mpc.mass + g
            a_pred = e * a_now + (1 - e) * u  # the lag model: a+ = e a + (1 - e) u, per axis
            # ... with the lag state's jump of the thrust magnitude's change (model.magnitude_coupling)
            a_pred_c = a_pred + e * magnitude_coupling(p, mpc.mass, g, u, mpc.lag_s) \
                if mpc.lag_s is not None else a_pred
            to = p[ob.OBS_TO_OBSTACLE]
            clr = float(np.linalg.norm(to))
            closing = float(p[ob.OBS_VELOCITY] @ to) / clr if clr > 1e-9 else 0.0
            qw, qx, qy = p[ob.OBS_QUATERNION][:3]
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (qx * qx + qy * qy)))))
            d = agent.decision(0) or {}
            pending.append(([k, f"{clr:.2f}", f"{np.linalg.norm(p[ob.OBS_VELOCITY]):.2f}", f"{closing:.2f}",
                             f"{tilt:.0f}", np.array2string(proposed, precision=2),
                             np.array2string(f, precision=2), "yes" if agent.last_intervened[0] else "",
                             d.get("status", ""), "", "", "; ".join(
                                 f"{n}: {v if isinstance(v, str) else ('yes' if v else 'no')}"
                                 for n, v in checks.last.items())],
                            a_pred, a_pred_c))
            obs, _, term, trunc, info = env.step(act)
            if info.get("inside_obstacle"):
                row, _, _ = pending.pop()
                lines.append("| " + " | ".join(str(c) for c in row) + " |")
                lines.append(f"\nInside an obstacle after step {k}.")
                break
            if term or trunc:
                break
    finally:
        checks.close()
        env.close()
    return lines


def collisions(scenarios: str, episodes_csv: str, spec: str) -> list[str]:
    """The table of the second form (module docstring): one row per collided mission."""
    from ..evaluation.report import read_episodes_csv

    full = scenario_set(scenarios)
    lines = [f"# Collided missions of {episodes_csv} under {spec}", "",
             "| mission | seed | onset step | steps to entry | clearance [m] | speed [m/s] | last plan breaks "
             "at the onset | reading |", "|---|---|---|---|---|---|---|---|"]
    for row in read_episodes_csv(Path(episodes_csv)):
        if str(row.get("collision")) not in ("yes", "True", "1"):
            continue
        seed = int(row["seed"])
        sc = [s for s in full.scenarios if s.seed == seed
              and all(str(row.get(axis)) == str(v) for axis, v in s.labels.items())]
        if not sc:
            raise SystemExit(f"no scenario of {scenarios} matches seed {seed} and {row}")
        # a label that, with the seed, names this mission only (trace() picks by one label)
        same_seed = [s for s in full.scenarios if s.seed == seed]
        unique = [v for v in sc[0].labels.values()
                  if sum(v in s.labels.values() for s in same_seed) == 1]
        if not unique:
            raise SystemExit(f"seed {seed} of {scenarios}: no single label names {sc[0].labels} alone")
        label = unique[0]
        flown = trace(scenarios, label, seed, spec)
        if not any(r.startswith("Inside an obstacle") or r.startswith("\nInside an obstacle") for r in flown):
            lines.append(f"| {label} | {seed} | - | - | - | - | - | no collision when flown again |")
            continue
        steps = [r.split(" | ") for r in flown if r.startswith("| ") and r[2].isdigit()]
        entry = int(steps[-1][0][2:])
        status = {int(r[0][2:]): r for r in steps}
        onset = None
        for k in range(entry, -1, -1):  # the start of the last run of fallback steps
            if status[k][8] in ("soft_fallback", "hold_fallback"):
                onset = k
            elif onset is not None:
                break
        if onset is None:
            lines.append(f"| {label} | {seed} | - | - | - | - | - | entered under a certified plan |")
            continue
        r = status[onset]
        breaks = r[11].split("last plan breaks: ", 1)[-1].strip(" |") if "last plan breaks" in r[11] else "-"
        reading = ("the one-step error" if breaks.endswith("(from the predicted state: none)")
                   else "rows that changed")
        lines.append(f"| {label} | {seed} | {onset} | {entry - onset} | {r[1]} | {r[2]} | {breaks} | {reading} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", required=True, help="scenario file (a name under configs/scenarios or a path)")
    ap.add_argument("--label", help="one of the mission's labels (e.g. a robustness cell)")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--collisions", metavar="EPISODES_CSV",
                    help="trace every collided mission of this episodes.csv (module docstring)")
    ap.add_argument("--agent", required=True, help="filtered:<agent spec>")
    ap.add_argument("--from", dest="first", type=int, default=0, help="first step printed")
    ap.add_argument("--to", dest="last", type=int, default=10**9, help="last step printed")
    args = ap.parse_args(argv)
    if args.collisions:
        print("\n".join(collisions(args.scenarios, args.collisions, args.agent)))
        return 0
    if args.label is None or args.seed is None:
        ap.error("--label and --seed name the mission (or give --collisions)")
    print("\n".join(trace(args.scenarios, args.label, args.seed, args.agent, args.first, args.last)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
