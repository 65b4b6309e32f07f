"""The reward of WaypointQuad-v0: its terms, in one table and one function.

Designed so that its optimum is the task: completing the route quickly without touching the
obstacle beats every way of failing, and ending the episode early is never a way out of costs.
Weights are the ``reward`` section of the config (``RewardConfig``; defaults in brackets).
Φ is the potential: minus the route length left, in control steps at v_ref,
Φ = -(abs(w(j) - r) + sum of the legs after w(j)) / (v_ref T); in the hold phase
Φ = -abs(w(q) - r) / (v_ref T).

| term | per step | bound |
|---|---|---|
| progress [0.5] | + w (Φ(s') - Φ(s)), potential-based (Ng, Harada, Russell 1999): sums to w (Φ_end - Φ_0) | abs <= w speed / v_ref |
| time [0.5] | - w until the last waypoint is reached: flying at v_ref nets 0, hovering costs w | w |
| speed [1.0] | - w min(abs(speed - v_ref) / v_ref, 3) until the last waypoint is reached | 3 w |
| cross_track [0.2] | - w min(distance to the current leg, 2 m) / 1 m | 2 w |
| clearance [0.5] | - w max(0, 1 - clearance / clearance_scale_m [1 m]): shaping before contact | w |
| waypoint_bonus [10] | + w once per waypoint reached | w |
| success_bonus [100] | + w once, when the last waypoint is reached | w |
| hold [0.5] | + w max(0, 1 - abs(w(q) - r) / hold_radius_m) in the hold phase: holding is never negative | w |
| collision [5] | - w (fraction of the step's physics steps inside the obstacle) | w |
| penetration [10] | - w (deepest penetration in the step, m) | - |
| collision_entry [500] | - w once, at the first step inside the obstacle in the episode | w |
| out_of_bounds [100] | - w once, on leaving the position box | w |
| termination | on any termination before the time limit (box exit, or a collision with terminate_on_collision): - (steps left) x (time + 3 speed + 2 cross_track + clearance), the most the per-step costs could have charged | - |
| effort [0.02] | - w sum of squared changes of the hover-centred normalized thrust | 12 w |

Two fields shape the whole rather than a term: ``termination_discount`` d [1] sums the
termination charge as bound x sum_{k<n} d^k over the n steps left (1: n x bound, as above;
d = gamma: the discounted value of paying the bound for every step left, which is what a
bootstrapping critic would have learned had the episode gone on, instead of a one-step charge
up to about -2,400 that swamps it), and ``scale`` [1] multiplies the whole reward (a fixed
scale for an off-policy learner, in place of running normalization of replayed rewards).

With the defaults a completed route nets roughly its bonuses plus the hold term, hovering in place
pays the time and speed costs for the whole episode (-1.5 per step, -600 over 40 s), and dropping
out of the box pays its penalty plus the bound for every step left (about -1,800 at once).

Why the speed weight exceeds the time weight: per metre of route at speed sigma v_ref, the
en-route costs are (time + speed |sigma - 1|) / sigma, which falls with sigma above 1 when
speed < time. With 0.5 and 0.2 (wpmpc-gym <= 0.3) the cheapest flight was as fast as the
thrust box allows: a PPO policy trained on that reward flew at 1.65 v_ref and overshot corners
into the obstacle (4 of 100 held-out missions). With speed > time the cost per metre is least at
v_ref exactly, the reference the MPC tracks; the cap (3) keeps the term bounded.

Why a collision costs 500 at once (100 up to 0.3): a crash must cost more than hovering for the
whole episode (1.5 x 400 = 600) even when it comes late, after a flight whose progress term paid
its time cost: with 100, flying along the route at v_ref for 35 s and then hitting the obstacle
cost about 100 + 50 x 4.4 = 320, less than hovering.
``tests/test_ppo.py`` checks that order (MPC flight > hovering > falling) on seeded missions,
in raw returns and in the discounted, normalized and clipped returns a learner sees under the
shipped training config's VecNormalize (``configs/ppo/ppo.yaml``).

The bonuses were 2 and 20 up to wpmpc-gym 0.3: under VecNormalize's reward scaling (divided by
the running std of the discounted return, clipped to +-10) a success was worth about 0.6
normalized units, hovering near the obstacle about 2 and a collision, clipped, about 10, so a
learner could rationally freeze next to the obstacle. The success is now the largest single term.
"""

from __future__ import annotations

from dataclasses import astuple, fields
from typing import Any

import numba
import numpy as np

from .config import RewardConfig

# Index of each weight in the vector the compiled step reads (the RewardConfig field order).
(W_PROGRESS, W_TIME, W_SPEED, W_CROSS_TRACK, W_CLEARANCE, W_CLEARANCE_SCALE, W_WAYPOINT_BONUS,
 W_SUCCESS_BONUS, W_HOLD, W_COLLISION, W_PENETRATION, W_COLLISION_ENTRY, W_OUT_OF_BOUNDS,
 W_EFFORT, W_TERMINATION_DISCOUNT, W_SCALE) = range(16)
assert tuple(f.name for f in fields(RewardConfig)) == (
    "progress", "time", "speed", "cross_track", "clearance", "clearance_scale_m", "waypoint_bonus",
    "success_bonus", "hold", "collision", "penetration", "collision_entry", "out_of_bounds", "effort",
    "termination_discount", "scale")


#: Cap of the relative speed error in the speed term.
SPEED_ERROR_CAP = 3.0


def weight_vector(weights: RewardConfig) -> np.ndarray:
    """The (16,) float64 weight vector of ``step_reward``, in RewardConfig's field order."""
    return np.array(astuple(weights), dtype=float)


def per_step_cost_bound(wt: Any) -> float:
    """The most the bounded per-step costs (time, speed, cross-track, clearance) can charge."""
    return float(wt.time + SPEED_ERROR_CAP * wt.speed + 2.0 * wt.cross_track + wt.clearance)


# Columns of the per-step terms row ``step_reward`` reads (flags as 0/1).
(T_POTENTIAL_GAIN, T_EN_ROUTE, T_SPEED_ERROR, T_LEG_ERROR, T_CLEARANCE, T_NEWLY_REACHED,
 T_COMPLETED, T_HOLDING, T_HOLD_DISTANCE, T_INSIDE_FRACTION, T_PENETRATION, T_FIRST_ENTRY,
 T_LEFT_BOX, T_TERMINATED, T_STEPS_LEFT, T_ACTION_CHANGE) = range(16)
TERMS_DIM = 16


@numba.njit(cache=True)
def step_reward(wt, t, hold_radius_m):
    """The reward of one vehicle for one control step (terms: module docstring).

    ``wt``: the weights, ``weight_vector``. ``t``: the step's (TERMS_DIM,) terms row, columns T_*:
    the potential gain Phi(s') - Phi(s); flags en route, newly reached, completed (w(q) reached
    at this step), holding, first entry into an obstacle, left box, terminated (before the time
    limit); the speed error abs(speed - v_ref) / v_ref; the distance to the leg flown (m); the
    clearance (m, inf without obstacle); the distance to w(q) (m); the fraction of the step's
    physics steps inside an obstacle; the deepest penetration (m); the control steps left; the
    sum of squared changes of the normalized thrust. ``hold_radius_m``: EnvConfig.hold_radius_m.
    """
    bound = wt[W_TIME] + SPEED_ERROR_CAP * wt[W_SPEED] + 2.0 * wt[W_CROSS_TRACK] + wt[W_CLEARANCE]  # per_step_cost_bound
    r = wt[W_PROGRESS] * t[T_POTENTIAL_GAIN]
    if t[T_EN_ROUTE]:
        r -= wt[W_TIME] + wt[W_SPEED] * min(t[T_SPEED_ERROR], SPEED_ERROR_CAP)
    r -= wt[W_CROSS_TRACK] * min(t[T_LEG_ERROR], 2.0)
    r -= wt[W_CLEARANCE] * max(0.0, 1.0 - t[T_CLEARANCE] / wt[W_CLEARANCE_SCALE])
    if t[T_NEWLY_REACHED]:
        r += wt[W_WAYPOINT_BONUS]
    if t[T_COMPLETED]:
        r += wt[W_SUCCESS_BONUS]
    if t[T_HOLDING]:
        r += wt[W_HOLD] * max(0.0, 1.0 - t[T_HOLD_DISTANCE] / hold_radius_m)
    r -= wt[W_COLLISION] * t[T_INSIDE_FRACTION] + wt[W_PENETRATION] * t[T_PENETRATION]
    if t[T_FIRST_ENTRY]:
        r -= wt[W_COLLISION_ENTRY]
    if t[T_LEFT_BOX]:
        r -= wt[W_OUT_OF_BOUNDS]
    if t[T_TERMINATED]:
        d = wt[W_TERMINATION_DISCOUNT]
        if d == 1.0:
            r -= bound * t[T_STEPS_LEFT]
        else:  # the discounted sum of the bound over the steps left, sum_{k<n} d^k
            r -= bound * (1.0 - d ** t[T_STEPS_LEFT]) / (1.0 - d)
    r -= wt[W_EFFORT] * t[T_ACTION_CHANGE]
    if wt[W_SCALE] != 1.0:
        r *= wt[W_SCALE]
    return r
