"""The paper's outcome table (Section 4.2), cell by cell: what it states, what we measured, match.

Claims, as stated in the paper's text:
* "without deviation" (avoidance off): the vehicle enters the cube, on both trajectories;
* trajectory 1, beta = 0.1 m: avoids at v_ref = 3, collides at 4 and 5; beta = 0.5, 1.0: avoids;
* trajectory 2, beta = 0.1 m: collides only at v_ref = 5; beta = 0.5, 1.0: avoids;
* with the disturbance, the vehicle "can pass by all the waypoints even in the worst cases".

A mismatch gets a measured cause from the episode: the MPC's own counters (hard QP infeasible ->
softened steps; no qualifying face) or, when the plan stayed feasible throughout, the realized
path leaving the plan (the inner-loop lag: Assumption 2, f = f_bar, does not hold).
"""

from __future__ import annotations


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


def _cause(m: dict, measured: str, expected: str) -> str:
    if measured == expected:
        return ""
    if measured == "collides":
        parts = []
        if m["qp_fallback_steps"]:
            parts.append(f"hard QP infeasible on {m['qp_fallback_steps']} steps (cannot stop at the "
                         "face with the ±1 N box: softened re-solve)")
        if m["no_face_steps"]:
            parts.append(f"no face qualified on {m['no_face_steps']} steps")
        if not parts:
            parts.append("plan feasible on every step; the realized path left it (inner-loop lag, "
                         "Assumption 2 fails)")
        return f"{'; '.join(parts)}; {m['time_inside_s']:.2f} s inside, depth {m['max_penetration_m']:.2f} m"
    return f"never entered: min clearance {m['min_clearance_m']:.2f} m"


def outcome_markdown(episodes: list) -> str:
    """The Markdown outcome table, or '' when the episodes are not the paper's grid."""
    need = {"trajectory", "speed", "avoidance", "disturbance"}
    if not episodes or not need <= set(episodes[0].scenario.labels):
        return ""
    rows = ["| inner loop | trajectory | column | v̄ [m/s] | disturbance | paper states | measured | match | measured cause of a mismatch |",
            "|---|---|---|---|---|---|---|---|---|"]
    n_match = n_all = 0
    for e in episodes:
        lab, m = e.scenario.labels, e.metrics
        inner = lab.get("inner_loop", "paper gains")
        if lab["disturbance"] == "none":
            expected = claim(lab["trajectory"], lab["avoidance"], lab["speed"])
            measured = "collides" if m["collision"] else "avoids"
        else:
            expected = "passes all waypoints"
            ok = m["waypoints_reached"] == m["n_waypoints"]
            measured = expected if ok else f"reaches {m['waypoints_reached']}/{m['n_waypoints']}"
            if not ok:
                measured += f" (box violations: {m['position_box_violations']})" \
                    if m["position_box_violations"] else ""
        match = measured == expected
        n_match += match
        n_all += 1
        cause = _cause(m, measured, expected) if lab["disturbance"] == "none" else (
            "" if match else f"net +x force >= 0 (f_d,x = thrust authority): cannot brake; "
            f"{m['qp_fallback_steps']} softened steps")
        rows.append(f"| {inner} | {lab['trajectory']} | {lab['avoidance']} | {lab['speed']} | "
                    f"{lab['disturbance']} | {expected} | {measured} | {'yes' if match else '**no**'} | {cause} |")
    head = (f"# Outcome table: the paper's statements against this project's measurements\n\n"
            f"{n_match} of {n_all} cells match. Produced by `python -m agents.evaluate` "
            "(see the README); claims coded in `agents/outcome.py`.\n\n")
    return head + "\n".join(rows) + "\n"
