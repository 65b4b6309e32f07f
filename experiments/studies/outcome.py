"""The paper's outcome table (Section 4.2), cell by cell: what it states, what we measured, match.

Claims, as stated in the paper's text:
* "without deviation" (avoidance off): the vehicle enters the cube, on both trajectories;
* trajectory 1, beta = 0.1 m: avoids at v_ref = 3, collides at 4 and 5; beta = 0.5, 1.0: avoids;
* trajectory 2, beta = 0.1 m: collides only at v_ref = 5; beta = 0.5, 1.0: avoids;
* with the disturbance, the vehicle "can pass by all the waypoints even in the worst cases".

A mismatch gets a measured cause from the episode: the kinematics when a face first became active
(gap to its plane against the stopping distance the thrust box allows), the MPC's own counters
(hard QP infeasible -> softened steps; no qualifying face) or, when every plan was feasible,
whether the vehicle was inside at a control instant (the realized path left the plan: inner-loop
lag) or only between instants (the face constraint binds only at the samples).
"""

from __future__ import annotations

import math

import numpy as np

#: The avoidance columns of the paper's Figures 2-3 (the claims above are about these only).
PAPER_COLUMNS = ("without deviation", "beta=0.1", "beta=0.5", "beta=1.0")


def claim(traj: str, avoidance: str, speed: str) -> str:
    """'collides' or 'avoids' for the no-disturbance cells."""
    v = float(speed)
    if avoidance == "without deviation":
        return "collides"
    if avoidance == "beta=0.1":
        if traj == "traj1":
            return "avoids" if v == 3.0 else "collides"
        return "collides" if v == 5.0 else "avoids"
    return "avoids"


def _cause(e, m: dict, measured: str, expected: str) -> str:
    """A measured cause for a collision the paper does not report (or the reverse), read from
    the MPC's decision for the step in which the vehicle entered."""
    if measured == expected:
        return ""
    if measured != "collides":
        return f"never entered: min clearance {m['min_clearance_m']:.2f} m"
    reason, status = m.get("entry_reason", ""), m.get("entry_status", "")
    T = e.config.control_period_s
    if reason == "beyond_beta":
        return (f"entered during a step that began {m['entry_clearance_m']:.2f} m away, beyond β, "
                f"at {m['entry_speed_m_s']:.2f} m/s (speed·T = {m['entry_speed_m_s'] * T:.2f} m): "
                "the obstacle was never seen before entry")
    sight = ""
    if m.get("sight_stopping_m", math.nan) == m.get("sight_stopping_m"):
        can = m["sight_stopping_m"] <= m["sight_gap_m"]
        sight = (f"face first active {m['sight_gap_m']:.2f} m from its plane at "
                 f"{m['sight_approach_m_s']:.2f} m/s towards it, stopping needs "
                 f"{m['sight_stopping_m']:.2f} m at the thrust box's best acceleration "
                 f"({'possible' if can else 'impossible'}); ")
    if reason == "no_face":
        return (sight + "at entry no face held both the vehicle and the current waypoint "
                f"({m['no_face_steps']} no-face and {m['qp_fallback_steps']} softened steps in all)")
    if status in ("soft_fallback", "hold_fallback"):
        return (sight + f"hard QP infeasible at entry ({m['qp_fallback_steps']} softened steps "
                "in all)")
    if m["samples_inside"] == 0:
        return (sight + "every control instant outside: the path dips through the face plane "
                "between samples (eq. (23) binds only at the sampling instants)")
    return (sight + f"plan feasible at entry, yet {m['samples_inside']} control instants inside: "
            "the realized path left the plan (inner-loop lag: Assumption 2 fails)")


def _disturbance_cause(e, m: dict) -> str:
    """Net force authority per axis under the disturbance: can the vehicle brake at all?"""
    fd = e.mission.disturbance
    lo = np.array(e.config.thrust_min_n) + fd
    hi = np.array(e.config.thrust_max_n) + fd
    stuck = [f"{'xyz'[i]}: net force in [{lo[i]:+.1f}, {hi[i]:+.1f}] N"
             for i in range(2) if lo[i] >= 0 or hi[i] <= 0]
    text = ("cannot brake along " + ", ".join(stuck)) if stuck else "net authority remains"
    return (f"{text}; {m['qp_fallback_steps']} softened steps; left the box on "
            f"{m['position_box_violations']} step(s)")


def outcome_markdown(episodes: list) -> str:
    """The Markdown outcome table, or '' when the episodes are not the paper's grid."""
    need = {"trajectory", "speed", "avoidance", "disturbance"}
    if not episodes or not need <= set(episodes[0].scenario.labels):
        return ""
    rows = ["| inner loop | trajectory | column | v̄ [m/s] | disturbance | paper states | measured | match | "
            "measured cause of a mismatch |",
            "|---|---|---|---|---|---|---|---|---|"]
    n_match = n_all = 0
    extra = [e for e in episodes if e.scenario.labels["avoidance"] not in PAPER_COLUMNS]
    for e in episodes:
        lab, m = e.scenario.labels, e.metrics
        if lab["avoidance"] not in PAPER_COLUMNS:
            continue
        inner = lab.get("inner_loop", "paper gains")
        if lab["disturbance"] == "none":
            expected = claim(lab["trajectory"], lab["avoidance"], lab["speed"])
            measured = "collides" if m["collision"] else "avoids"
            depth = f" ({1e3 * m['max_penetration_m']:.1f} mm deep, {m['time_inside_s']:.2f} s)" \
                if m["collision"] else ""
        else:
            depth = ""
            expected = "passes all waypoints"
            ok = m["waypoints_reached"] == m["n_waypoints"]
            measured = expected if ok else f"reaches {m['waypoints_reached']}/{m['n_waypoints']}"
            if not ok:
                measured += f" (box violations: {m['position_box_violations']})" \
                    if m["position_box_violations"] else ""
        match = measured == expected
        n_match += match
        n_all += 1
        cause = _cause(e, m, measured, expected) if lab["disturbance"] == "none" else (
            "" if match else _disturbance_cause(e, m))
        rows.append(f"| {inner} | {lab['trajectory']} | {lab['avoidance']} | {lab['speed']} | "
                    f"{lab['disturbance']} | {expected} | {measured}{depth} | "
                    f"{'yes' if match else '**no**'} | {cause} |")
    head = (f"# Outcome table: the paper's statements against this project's measurements\n\n"
            f"{n_match} of {n_all} cells match. Produced by `python -m experiments.evaluate` "
            "(see the README); claims coded in `experiments/studies/outcome.py`.\n\n")
    return head + "\n".join(rows) + "\n" + _beyond_markdown(extra)


def _beyond_markdown(episodes: list) -> str:
    """Cells of columns the paper does not have (this project's avoidance mode): measured only."""
    if not episodes:
        return ""
    rows = ["", "## Beyond the paper: columns the paper has no statement for", "",
            "| inner loop | trajectory | column | v̄ [m/s] | disturbance | measured | waypoints | "
            "min clearance [m] |", "|---|---|---|---|---|---|---|---|"]
    for e in episodes:
        lab, m = e.scenario.labels, e.metrics
        measured = (f"collides ({1e3 * m['max_penetration_m']:.1f} mm deep, {m['time_inside_s']:.2f} s)"
                    if m["collision"] else "avoids")
        rows.append(f"| {lab.get('inner_loop', 'paper gains')} | {lab['trajectory']} | "
                    f"{lab['avoidance']} | {lab['speed']} | {lab['disturbance']} | {measured} | "
                    f"{m['waypoints_reached']}/{m['n_waypoints']} | {m['min_clearance_m']:.3f} |")
    return "\n".join(rows) + "\n"
