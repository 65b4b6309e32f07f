"""The compiled core's data: a batch of n vehicles as a few named records of arrays.

Each record is a ``NamedTuple`` of numpy arrays, vehicle index first; the compiled kernels take
the records whole and read fields by name (``vehicles.params[v, P_MASS]``), so a new per-vehicle
quantity is one field or one column plus its use, never one more positional argument threaded
through four signatures. ``QuadBatch`` (``core.py``) builds them once per batch and updates them
in place; nothing outside the core writes them.

| record | field | shape | content | unit |
|---|---|---|---|---|
| Vehicles | state | (n, 17) | r_G, v_G, q (B -> G), w_B, rotor speeds: columns S_* | SI |
| | params | (n, P) | the vehicle model of each vehicle: columns P_* (``vehicle.py``) | SI |
| | hover_thrust | (n, 3) | (0, 0, m g) in G: the centre of the normalized action map | N |
| ObstacleSet | normals | (n, K, F, 3) | unit outward face normals Theta_i of obstacle k | 1 |
| | offsets | (n, K, F) | face offsets theta_i: obstacle k is {r : Theta r <= theta} | m |
| | n_faces | (n, K) | real faces of obstacle k; 0 = empty slot. Padding rows [0, 0, 0 \\| 1] | 1 |
| World | dt, n_sub | scalars | physics step, physics steps per control period | s, 1 |
| | box_lo, box_hi | (3,) | position box | m |
| Routes | waypoints | (n, Q, 3) | w(1..q), padded with w(q) | m |
| | n_waypoints | (n,) | q | 1 |
| | route_after | (n, Q) | route length from w(j) to w(q) | m |
| | ref_speed, radius | (n,) | v_ref, lambda | m/s, m |
| | disturbance | (n, 3) | constant force f_d in G | N |
| Progress | wp_index, reached_count, steps, reached_last_at | (n,) int | episode counters | 1 |
| | last_reached, collided | (n,) bool | hold phase; entered an obstacle earlier | 1 |
| | potential | (n,) | the reward's potential Phi | control steps |
| | prev_thrust, prev_action, prev_velocity | (n, 3) | last command (N; normalized), v_G a step ago | N, 1, m/s |
| | to_obstacle | (n, 3) | r_G -> nearest point of the nearest obstacle | m |
| StepRules | scalars and (3,), (14,) | | control period, limits, thrust box, reward weights | SI |
| StepOutputs | record | (n, REC_DIM) | per-control-period collision record: columns REC_* | m, 1 |
| | nearest | (n,) int | slot of the nearest obstacle (-1: none) | 1 |
| | reward ... left_box | (n,) / (n, 3) | the step's outputs (``QuadBatch.step``'s info) | SI |

K = ``ObstacleSet`` slots per vehicle (1 in ``WaypointQuad-v0``), F = ``max_obstacle_faces``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# Columns of Vehicles.state (first index of each group).
S_POSITION, S_VELOCITY, S_QUATERNION, S_BODY_RATES, S_ROTORS = 0, 3, 6, 10, 13
STATE_DIM = 17

# Columns of StepOutputs.record, the per-control-period collision record of dynamics.advance:
# min over the physics steps of the signed distance to the nearest obstacle (m), physics steps
# inside any obstacle, deepest penetration (m), 1 if the box was left, the slot of the obstacle
# of the deepest penetration (-1: none entered).
REC_MIN_SIGNED_DIST, REC_INSIDE_STEPS, REC_MAX_PENETRATION, REC_LEFT_BOX, REC_HIT_OBSTACLE = range(5)
REC_DIM = 5


class Vehicles(NamedTuple):
    """Physical state and model of each vehicle (table above)."""

    state: np.ndarray
    params: np.ndarray
    hover_thrust: np.ndarray


class ObstacleSet(NamedTuple):
    """K padded convex obstacles per vehicle (table above)."""

    normals: np.ndarray
    offsets: np.ndarray
    n_faces: np.ndarray


class World(NamedTuple):
    """What every vehicle of a batch shares in the physics: integration step and position box."""

    dt: float
    n_sub: int
    box_lo: np.ndarray
    box_hi: np.ndarray


class Routes(NamedTuple):
    """Each vehicle's mission data, fixed over an episode."""

    waypoints: np.ndarray
    n_waypoints: np.ndarray
    route_after: np.ndarray
    ref_speed: np.ndarray
    radius: np.ndarray
    disturbance: np.ndarray


class Progress(NamedTuple):
    """Each vehicle's episode state, updated every control step."""

    wp_index: np.ndarray
    last_reached: np.ndarray
    reached_count: np.ndarray
    steps: np.ndarray
    reached_last_at: np.ndarray
    collided: np.ndarray
    potential: np.ndarray
    prev_thrust: np.ndarray
    prev_action: np.ndarray
    prev_velocity: np.ndarray
    to_obstacle: np.ndarray


class StepRules(NamedTuple):
    """The episode rules every vehicle of a batch shares (``EnvConfig``)."""

    control_period_s: float
    max_steps: int
    hold_steps: int
    hold_radius_m: float
    terminate_on_collision: bool
    observed_obstacles: int
    thrust_min: np.ndarray
    thrust_max: np.ndarray
    weights: np.ndarray


class StepOutputs(NamedTuple):
    """What one control step writes per vehicle (copied into the info dict by ``QuadBatch``)."""

    record: np.ndarray
    nearest: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    newly: np.ndarray
    cross_track: np.ndarray
    clearance: np.ndarray
    speed: np.ndarray
    realized: np.ndarray
    inside_steps: np.ndarray
    left_box: np.ndarray


def empty_obstacles(n: int, slots: int, max_faces: int) -> ObstacleSet:
    """An obstacle set of n vehicles x ``slots`` empty slots of ``max_faces`` padding rows."""
    return ObstacleSet(np.zeros((n, slots, max_faces, 3)), np.ones((n, slots, max_faces)),
                       np.zeros((n, slots), dtype=np.int64))


def step_outputs(n: int) -> StepOutputs:
    """Zeroed outputs for n vehicles."""
    return StepOutputs(np.zeros((n, REC_DIM)), np.full(n, -1, dtype=np.int64), np.zeros(n), np.zeros(n, dtype=bool),
                       np.zeros(n, dtype=bool), np.zeros(n, dtype=bool), np.zeros(n), np.zeros(n),
                       np.zeros(n), np.zeros((n, 3)), np.zeros(n, dtype=np.int64),
                       np.zeros(n, dtype=bool))
