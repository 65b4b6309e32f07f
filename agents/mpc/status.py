"""SolveStatus and FaceReason: what a step's solve and face rule came to (the agent's counters)."""

from __future__ import annotations

from enum import StrEnum


class SolveStatus(StrEnum):
    """How the applied input was obtained."""

    OPTIMAL = "optimal"  # the hard QP, solved to tolerance
    INACCURATE = "inaccurate"  # the hard QP, solver stopped early (OSQP max_iter / inaccurate)
    ALTERNATIVE = "alternative"  # predictive mode: the planned rows infeasible, another face used
    SOFT_FALLBACK = "soft_fallback"  # the hard QP failed; the slack-softened QP was used
    HOLD_FALLBACK = "hold_fallback"  # both failed: Delta u = 0 (keep the previous input)
    BACKUP = "backup"  # safety filter: no plan keeps the rows; the last certified plan's next input


class FaceReason(StrEnum):
    """Why the obstacle rows are what they are at a step."""

    OFF = "off"  # avoidance disabled or no obstacle
    BEYOND_BETA = "beyond_beta"  # d*_k > beta (eq. (16)): rows inactive
    QUALIFIED = "qualified"  # a face holds both the vehicle and the waypoint (paper mode)
    NO_FACE = "no_face"  # none does: no_face_rule applies (paper mode)
    INSIDE = "inside"  # the vehicle is inside the obstacle (paper mode: rows inactive)
    PLANES = "planes"  # per-step separating planes active (predictive mode)
