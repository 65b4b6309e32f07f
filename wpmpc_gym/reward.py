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
| speed [0.2] | - w min(abs(speed - v_ref) / v_ref, 1) until the last waypoint is reached | w |
| cross_track [0.2] | - w min(distance to the current leg, 2 m) / 1 m | 2 w |
| clearance [0.5] | - w max(0, 1 - clearance / clearance_scale_m [1 m]): shaping before contact | w |
| waypoint_bonus [2] | + w once per waypoint reached | w |
| success_bonus [20] | + w once, when the last waypoint is reached | w |
| hold [0.5] | + w max(0, 1 - abs(w(q) - r) / hold_radius_m) in the hold phase: holding is never negative | w |
| collision [5] | - w (fraction of the step's physics steps inside the obstacle) | w |
| penetration [10] | - w (deepest penetration in the step, m) | - |
| collision_entry [100] | - w once, at the first step inside the obstacle in the episode | w |
| out_of_bounds [100] | - w once, on leaving the position box | w |
| termination | on any termination before the time limit (box exit, or a collision with terminate_on_collision): - (steps left) x (time + speed + 2 cross_track + clearance), the most the per-step costs could have charged | - |
| effort [0.02] | - w sum of squared changes of the hover-centred normalized thrust | 12 w |

With the defaults a completed route nets roughly its bonuses plus the hold term, hovering in place
pays the time and speed costs for the whole episode (-0.7 per step, -280 over 40 s), and dropping
out of the box pays its penalty plus the bound for every step left (about -740 at once).
``tests/test_ppo.py`` checks that order (MPC flight > hovering > falling) on seeded missions.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Reward weight names, in the order of the table above.
TERMS = ("progress", "time", "speed", "cross_track", "clearance", "waypoint_bonus",
         "success_bonus", "hold", "collision", "penetration", "collision_entry", "out_of_bounds",
         "effort")


def per_step_cost_bound(w: Any) -> float:
    """The most the bounded per-step costs (time, speed, cross-track, clearance) can charge."""
    return float(w.time + w.speed + 2.0 * w.cross_track + w.clearance)


def reward(w: Any, *, potential_gain: np.ndarray, en_route: np.ndarray, speed_error: np.ndarray,
           leg_error_m: np.ndarray, clearance_m: np.ndarray, newly_reached: np.ndarray,
           completed: np.ndarray, holding: np.ndarray, hold_distance_m: np.ndarray,
           hold_radius_m: float, inside_fraction: np.ndarray, penetration_m: np.ndarray,
           first_entry: np.ndarray, left_box: np.ndarray, terminated: np.ndarray,
           steps_left: np.ndarray, action_change: np.ndarray) -> np.ndarray:
    """(n,) rewards of one control step (terms: module docstring). All inputs are (n,) arrays,
    ``action_change`` (n, 3); ``speed_error`` = abs(speed - v_ref) / v_ref; ``clearance_m`` inf
    without obstacle; ``terminated`` ends the episode before the time limit."""
    r = (w.progress * potential_gain
         - w.time * en_route
         - w.speed * np.minimum(speed_error, 1.0) * en_route
         - w.cross_track * np.minimum(leg_error_m, 2.0)
         - w.clearance * np.maximum(0.0, 1.0 - clearance_m / w.clearance_scale_m)
         + w.waypoint_bonus * newly_reached
         + w.success_bonus * completed
         + w.hold * np.maximum(0.0, 1.0 - hold_distance_m / hold_radius_m) * holding
         - w.collision * inside_fraction
         - w.penetration * penetration_m
         - w.collision_entry * first_entry
         - w.out_of_bounds * left_box
         - per_step_cost_bound(w) * steps_left * terminated
         - w.effort * np.sum(action_change * action_change, axis=1))
    return r
