"""Per-episode metrics, defined once and used for every agent (MPC, PPO, anything with predict()).

Inputs are only public data: the env's per-step ``info`` dicts, the mission, the env config,
the agent's per-step compute times and, when the agent reports them, its named diagnostics
(``agents.protocol.diagnostics``; the MPC's QP and face counts), merged as they are.

| metric | definition |
|---|---|
| cross_track_rms_m, cross_track_max_m | RMS / max over control steps of the distance to the polyline w(1)..w(q) |
| mean_speed_m_s, speed_ratio | mean speed from the start until the last waypoint is reached (whole episode if never), and its ratio to v_ref |
| time_to_last_waypoint_s | time at which the ball of w(q) is first entered (NaN if never) |
| waypoints_reached | waypoints whose ball was entered (of n_waypoints) |
| held_last_waypoint | last reached and within hold_radius_m of it over the final 5 s |
| collision, time_inside_s, max_penetration_m | any physics step inside the obstacle; time inside; deepest penetration |
| min_clearance_m | min over control steps of the exact distance to the nearest obstacle (0 if inside) |
| obstacle_hit, obstacle_hit_kind | the first obstacle entered: its index in the mission's obstacles and its kind ("box", "turned_box", "hull", ...); -1 and "" when none was |
| position_box_violations | control steps in which a physics step left the position box |
| thrust_box_violations | actions outside the thrust box (clipped by the env) |
| qp_fallback_steps, qp_inaccurate_steps, no_face_steps | MPC only: softened/held steps, inaccurate solves, steps with no qualifying face |
| alternative_steps | MPC predictive mode only: steps whose planned rows were infeasible and another face was used |
| filter_intervention_steps, filter_infeasible_steps | safety filter only (``agents.SafetyFilter``): steps whose applied action differs from the policy's; steps on the softened fallback |
| filter_takeover_steps | safety filter only: changed steps the stall rule gave to the MPC (``FilterConfig.stall_refusals``; 0 with it off) |
| filter_deviation_mean_n, filter_deviation_max_n | safety filter only: mean (zeros included) and max over the steps of the thrust change, N |
| compute_median_ms, compute_p95_ms, compute_max_ms | wall time of the agent's predict() per step |
| samples_inside | control instants (the MPC's sampling points) at which the vehicle was inside |
| overshoot_max_m, final_overshoot_m | the largest distance past a waypoint along its incoming leg's direction, over the steps after it was reached (for a corner w(j): until w(j+1) is reached; for w(q): the hold); the max over the waypoints w(2..q), and w(q)'s alone (0 when never past) |
| route_crosses_obstacle | a straight leg w(i) -> w(i+1) of the route passes through the obstacle (no single face can hold both of its ends) |
| sight_gap_m, sight_approach_m_s, sight_stopping_m | MPC only: when a face first became active, the distance to its plane, the speed towards it and the distance needed to stop at the thrust box's best acceleration away from it |
| entry_reason, entry_status, entry_clearance_m, entry_speed_m_s | MPC only: for the step in which the vehicle first entered, the face decision ("beyond_beta", "no_face", "qualified", "off") and solve status, and the clearance and speed at its start |
"""

from __future__ import annotations

import math

import numpy as np

from wpmpc_gym.mission import Mission


def first_sight(path: np.ndarray, velocity: np.ndarray, faces: list[int], mission: Mission,
                thrust_min: np.ndarray, thrust_max: np.ndarray, mass_kg: float,
                gravity_m_s2: float, observed: np.ndarray | None = None) -> dict:
    """Kinematics at the first instant an obstacle face was active in the agent's plan.

    ``observed``: per decision, the index of the obstacle whose faces the agent saw (the paper
    observation's slot 0, the nearest at the decision's instant); None: the mission's first.

    Stopping distance = approach^2 / (2 a), a = max over the thrust box of n.f / m + n.g_G: the
    best acceleration away from the face (1 m/s^2 for a horizontal normal with Table 1's box).
    """
    nan = {"sight_gap_m": math.nan, "sight_approach_m_s": math.nan, "sight_stopping_m": math.nan}
    k = next((i for i, f in enumerate(faces) if f >= 0), None)
    if k is None or mission.obstacle is None:
        return nan
    seen = mission.obstacles[int(observed[k])] if observed is not None else mission.obstacle
    n, th = seen.normals[faces[k]], seen.offsets[faces[k]]
    a = float(np.sum(np.maximum(n * thrust_min, n * thrust_max)) / mass_kg - n[2] * gravity_m_s2)
    approach = float(-n @ velocity[k])
    return {"sight_gap_m": float(n @ path[k] - th), "sight_approach_m_s": approach,
            "sight_stopping_m": approach ** 2 / (2 * a) if approach > 0 and a > 0 else 0.0}


Infos = list[dict] | dict[str, np.ndarray]


def columns(infos: Infos) -> dict[str, np.ndarray]:
    """The per-step infos of an episode as columns: {key: (k, ...) array}. ``infos`` is the
    list of per-step info dicts (the single env's) or already columns (the batched runner's)."""
    if isinstance(infos, dict):
        return infos
    return {key: np.array([i[key] for i in infos]) for key in infos[0]}


def entry_decision(infos: Infos, decisions: list[dict | None], velocity: np.ndarray) -> dict:
    """What the agent had decided for the step in which the vehicle first entered the obstacle:
    the face reason and solve status of that step (MPC only), the clearance and speed at its start.
    """
    cols = columns(infos)
    hits = np.nonzero(cols["inside_obstacle_steps"] > 0)[0]
    k = int(hits[0]) if len(hits) else None
    if k is None:
        return {"entry_reason": "", "entry_status": "", "entry_clearance_m": math.nan,
                "entry_speed_m_s": math.nan}
    d = decisions[k] or {}
    clr = cols["clearance_m"][k - 1] if k > 0 else math.nan
    return {"entry_reason": d.get("reason", ""), "entry_status": d.get("status", ""),
            "entry_clearance_m": float(clr), "entry_speed_m_s": float(np.linalg.norm(velocity[k]))}


def route_crosses(mission: Mission) -> bool:
    """Whether a straight leg of the route passes through an obstacle's interior."""
    if not mission.obstacles or len(mission.waypoints) < 2:
        return False
    w = mission.waypoints
    return any(bool(np.any(np.isfinite(o.segment_entry(w[:-1], w[1:], -1e-9)))) for o in mission.obstacles)


def overshoot(pos: np.ndarray, index: np.ndarray, last: np.ndarray, waypoints: np.ndarray
              ) -> tuple[float, float]:
    """(max over w(2..q), w(q) alone) of the distance flown past each waypoint along its incoming
    leg (m, >= 0): positions (k, 3), the current waypoint index (k,) and the hold flag (k,) after
    each step."""
    q = len(waypoints)
    worst, final = 0.0, 0.0
    for j in range(1, q):
        leg = waypoints[j] - waypoints[j - 1]
        n = float(np.linalg.norm(leg))
        if n < 1e-9:
            continue
        after = last if j == q - 1 else index == j + 1
        if not np.any(after):
            continue
        past = float(np.max((pos[after] - waypoints[j]) @ (leg / n)))
        worst = max(worst, past)
        if j == q - 1:
            final = max(0.0, past)
    return max(0.0, worst), final


#: Diagnostics columns every episode has (NaN for agents that do not report them), so that the
#: CSV columns of an evaluation do not depend on its agent: the MPC's (MPCAgent.diagnostics).
DIAGNOSTIC_COLUMNS = ("qp_fallback_steps", "qp_inaccurate_steps", "no_face_steps", "alternative_steps",
                      "filter_intervention_steps", "filter_infeasible_steps", "filter_deviation_mean_n",
                      "filter_deviation_max_n", "filter_takeover_steps")


def episode_metrics(infos: Infos, mission: Mission, physics_rate_hz: float, hold_radius_m: float,
                    compute_times_s: list[float] | np.ndarray, counters: dict | None = None,
                    sight: dict | None = None, path: np.ndarray | None = None) -> dict:
    cols = columns(infos)
    pos = cols["position"]
    t = cols["time_s"]
    speed = cols["speed"]
    xt = cols["cross_track_error_m"]
    last = cols["last_waypoint_reached"].astype(bool)
    k_last = int(np.argmax(last)) if last.any() else None
    over, over_final = overshoot(pos, cols["waypoint_index"], last, mission.waypoints)
    en_route = speed[: k_last + 1] if k_last is not None else speed
    wq = mission.waypoints[-1]
    tail = t >= t[-1] - 5.0
    held = bool(last.any() and np.all(np.linalg.norm(pos[tail] - wq, axis=1) <= hold_radius_m))
    inside = cols["inside_obstacle_steps"]
    clear = cols["clearance_m"]
    hits = cols["obstacle_hit"][cols["obstacle_hit"] >= 0] if "obstacle_hit" in cols else np.zeros(0)
    first_hit = int(hits[0]) if len(hits) else -1
    ms = 1e3 * np.asarray(compute_times_s, dtype=float) if len(compute_times_s) else np.array([math.nan])
    return {
        "steps": len(t),
        "cross_track_rms_m": float(np.sqrt(np.mean(xt ** 2))),
        "cross_track_max_m": float(xt.max()),
        "mean_speed_m_s": float(en_route.mean()),
        "speed_ratio": float(en_route.mean() / mission.reference_speed),
        "time_to_last_waypoint_s": float(t[k_last]) if k_last is not None else math.nan,
        "waypoints_reached": int(cols["waypoints_reached"][-1]),
        "n_waypoints": len(mission.waypoints),
        "held_last_waypoint": held,
        "collision": bool(inside.sum() > 0),
        "time_inside_s": float(inside.sum() / physics_rate_hz),
        "max_penetration_m": float(np.max(cols["penetration_m"])),
        "min_clearance_m": float(clear.min()) if mission.obstacle is not None else math.nan,
        "obstacle_hit": first_hit,
        "obstacle_hit_kind": mission.obstacles[first_hit].kind if first_hit >= 0 else "",
        "position_box_violations": int(np.count_nonzero(cols["out_of_bounds"])),
        "thrust_box_violations": int(np.count_nonzero(cols["action_clipped"])),
        # the MPC's diagnostics (agents.protocol): NaN for agents that keep none
        **{k: math.nan for k in DIAGNOSTIC_COLUMNS},
        "compute_median_ms": float(np.median(ms)),
        "compute_p95_ms": float(np.percentile(ms, 95)),
        "compute_max_ms": float(ms.max()),
        "samples_inside": int(np.sum(np.any([o.contains(path) for o in mission.obstacles], axis=0)))
        if (mission.obstacles and path is not None) else 0,
        "overshoot_max_m": over,
        "final_overshoot_m": over_final,
        "route_crosses_obstacle": route_crosses(mission),
        **(sight or {}),
        **(counters or {}),  # the agent's named diagnostics, merged as they are
    }
