"""The observation contract of WaypointQuad-v0: layouts, sizes and builders, in one place.

Two observations, chosen by ``EnvConfig.observation``:

* ``"paper"`` (default): the quantities the paper's MPC reads, in physical units, frame G.
  Readers (the MPC, the baselines, the evaluation) use the ``OBS_*`` names below, never raw
  slices.
* ``"rl"``: features for learning, every entry scaled to order one. Each is a function of the
  paper observation, the mission's previous waypoint (the start of the current leg) and the
  fraction of the episode left, so the learner sees nothing the MPC could not: in particular
  not the disturbance (Assumption 1).

F = ``max_obstacle_faces`` (8 by default). Frames: ground G (z up), body B.

## Paper observation, 29 + 4 F entries (61 by default)

| index | name | content | unit | min | max |
|---|---|---|---|---|---|
| 0:3 | OBS_POSITION | position r_G | m | position_min_m | position_max_m |
| 3:6 | OBS_VELOCITY | velocity v_G | m/s | -inf | inf |
| 6:10 | OBS_QUATERNION | attitude quaternion [w, x, y, z], B -> G | 1 | -1 | 1 |
| 10:13 | OBS_BODY_RATES | body rates w_B | rad/s | -inf | inf |
| 13:16 | OBS_WAYPOINT | current waypoint w(j) | m | position_min_m | position_max_m |
| 16:19 | OBS_NEXT_WAYPOINT | w(j+1), or w(j) when it is the last | m | position_min_m | position_max_m |
| 19 | OBS_IS_LAST | 1 when w(j) is the last waypoint w(q) | 1 | 0 | 1 |
| 20 | OBS_LAST_REACHED | 1 once w(q) has been reached (hold phase) | 1 | 0 | 1 |
| 21 | OBS_REFERENCE_SPEED | reference speed v_ref | m/s | 0 | inf |
| 22:25 | OBS_PREV_THRUST | thrust command applied at the previous step, after clipping | N | thrust_min_n | thrust_max_n |
| 25:28 | OBS_TO_OBSTACLE | vector from r_G to the obstacle's nearest point (0 inside / none) | m | -inf | inf |
| 28 | OBS_HAS_OBSTACLE | 1 when there is an obstacle | 1 | 0 | 1 |
| 29: | OBS_FACES | F rows [Theta_i (unit), theta_i]; padding rows [0, 0, 0, 1] | 1, m | -1 / -inf | 1 / inf |

### Several obstacles (``max_obstacles`` K > 1)
Slot 0 above (OBS_TO_OBSTACLE, OBS_HAS_OBSTACLE, OBS_FACES) holds the nearest obstacle, refreshed
every step; ``observed_obstacles`` = M > 1 appends M - 1 slots of 4 + 4 F entries each, the
second nearest first: [vector to its nearest point (3, m), flag (1), F face rows (4 F)]
(``obstacle_slot``); a slot without an obstacle holds zeros and padding rows. With K = M = 1 the
layout is the one above, entry for entry (its face rows written once per episode).

## RL observation (layout rl@3), 46 + 5 F entries (86 by default)

| index | name | content | scale |
|---|---|---|---|
| 0:3 | RL_TO_WAYPOINT | w(j) - r, clipped to +-2 after scaling | 1 / 10 m |
| 3:6 | RL_WAYPOINT_DIR | (w(j) - r) / max(abs(w(j) - r), 1 m): the direction to w(j), shrinking to 0 within 1 m of it (continuous there) | 1 |
| 6 | RL_WAYPOINT_DIST | min(abs(w(j) - r), 20 m) | 1 / 10 m |
| 7:10 | RL_NEXT_LEG | w(j+1) - w(j), clipped to +-2 after scaling | 1 / 10 m |
| 10:13 | RL_LEG_DIR | unit direction of the current leg w(j-1) -> w(j) | 1 |
| 13:16 | RL_CROSS_TRACK | r minus its projection on the current leg, clipped to +-2 | 1 / 2 m |
| 16:19 | RL_VELOCITY | v_G | 1 / 5 m/s |
| 19:22 | RL_VELOCITY_ERROR | v_d - v_G, clipped to +-3; v_d the reference velocity: v_ref (w(j) - r)/abs(w(j) - r) en route (eqs. 33-34), (w(q) - r) / 1 s capped at v_ref in the hold phase | 1 / v_ref |
| 22 | RL_REFERENCE_SPEED | v_ref | 1 / 5 m/s |
| 23:26 | RL_BODY_Z | body z axis in G (the thrust direction) | 1 |
| 26:29 | RL_BODY_RATES | w_B, clipped to +-3 | 1 / 5 rad/s |
| 29:32 | RL_PREV_ACTION | previous thrust command in the hover-centred normalized units | 1 |
| 32 | RL_IS_LAST | 1 when w(j) is the last waypoint | 1 |
| 33 | RL_LAST_REACHED | 1 in the hold phase | 1 |
| 34 | RL_TIME_LEFT | fraction of the time limit left | 1 |
| 35 | RL_HAS_OBSTACLE | 1 when there is an obstacle | 1 |
| 36:39 | RL_OBSTACLE_DIR | unit vector from r to the obstacle's nearest point (0 if none) | 1 |
| 39 | RL_PROXIMITY | exp(-clearance / 1 m) (0 if none) | 1 |
| 40 | RL_CLOSING_SPEED | v_G . RL_OBSTACLE_DIR, clipped to +-3 | 1 / v_ref |
| 41 | RL_CONTACT_SOON | exp(-time to contact / 1 s) at the current closing speed (0 moving away) | 1 |
| 42 | RL_LEG_BLOCKED | 1 when the segment r -> w(j) meets the obstacle inflated by 0.3 m | 1 |
| 43:46 | RL_VELOCITY_CHANGE | v_G(t) - v_G(t - T), the velocity change over the last control step, clipped to +-3 (0 at reset) | 1 / 1 m/s |
| 46: | RL_FACES | F rows [Theta_i, tanh((Theta_i r - theta_i)/2 m), tanh((Theta_i w(j) - theta_i)/2 m)]; padding rows 0 | 1 |

With several obstacles and M = 1 the obstacle features (RL_HAS_OBSTACLE to RL_LEG_BLOCKED,
RL_FACES) are those of the nearest (the paper layout's slot 0).

### Several observed obstacles: layout rl@4 (``observed_obstacles`` = M > 1)
The rl@3 entries above for the nearest obstacle, entry for entry, then RL_ANY_LEG_BLOCKED (1 when
the segment r -> w(j) meets any obstacle of the mission, all K, inflated by 0.3 m), then M - 1
slots of 8 entries, the second nearest first (``rl_slot``; no face rows: the further obstacles'
face rows, 5 F entries each, kept PPO from learning medium courses in 5 M steps where rl@3 reached
44-91 %):

| offset | content |
|---|---|
| 0 | 1 when the slot holds an obstacle |
| 1:4 | unit vector to its nearest point (as RL_OBSTACLE_DIR) |
| 4 | exp(-clearance / 1 m) (as RL_PROXIMITY) |
| 5 | closing speed / v_ref, clipped to +-3 (as RL_CLOSING_SPEED) |
| 6 | exp(-time to contact / 1 s) (as RL_CONTACT_SOON) |
| 7 | 1 when the segment r -> w(j) meets this obstacle inflated by 0.3 m |

An empty slot is all zeros. Layout size 47 + 5 F + 8 (M - 1).

RL_VELOCITY_CHANGE is the one step of history the MPC's velocity form has (it reads x_{k-1}):
with the previous thrust it carries the disturbance's effect, never f_d itself.

## Layout versions
Each layout has a version (``LAYOUT_VERSIONS``); a trained policy records ``name@version``
(``layout_id``) and refuses an env whose layout differs, also when the size is the same.
rl@1 (wpmpc-gym <= 0.3) had no RL_VELOCITY_CHANGE (43 + 5 F entries).
rl@2 (wpmpc-gym 0.4) had the unit vector to w(j) as RL_WAYPOINT_DIR and v_ref towards w(q) as
the hold phase's reference velocity: a vehicle holding w(q) was told to fly at v_ref through it
(discontinuous at w(q)), and PPO policies trained on it circled w(q) at about 0.5 m instead of
settling (``results/ppo_trials/``). rl@3 holds w(q) with a reference that vanishes there, as the
MPC's hold reference does. rl@4 (wpmpc-gym 0.7) is rl@3 for M > 1 observed obstacles (above):
an env with M = 1 keeps rl@3, so policies trained on it load unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from .config import LAYOUT_VERSIONS, RL_SLOTS_VERSION  # the versions, kept beside the config's checks
from .obstacle import segment_entry_one


def layout_id(observation: str, slots: int = 1) -> str:
    """``name@version`` of an observation layout with ``slots`` = M observed obstacles (what a
    trained policy records): rl@4 for the RL layout with M > 1, else the name's version."""
    if observation == "rl" and slots > 1:
        return f"rl@{RL_SLOTS_VERSION}"
    return f"{observation}@{LAYOUT_VERSIONS[observation]}"


# ------------------------------------------------------------------ the paper observation
OBS_POSITION = slice(0, 3)
OBS_VELOCITY = slice(3, 6)
OBS_QUATERNION = slice(6, 10)
OBS_BODY_RATES = slice(10, 13)
OBS_WAYPOINT = slice(13, 16)
OBS_NEXT_WAYPOINT = slice(16, 19)
OBS_IS_LAST = 19
OBS_LAST_REACHED = 20
OBS_REFERENCE_SPEED = 21
OBS_PREV_THRUST = slice(22, 25)
OBS_TO_OBSTACLE = slice(25, 28)
OBS_HAS_OBSTACLE = 28
OBS_FACES = 29  # start of the F face rows of 4 entries
# first indices of the 3-vector entries, as ints for the compiled writer
_WAYPOINT0, _NEXT_WAYPOINT0 = OBS_WAYPOINT.start, OBS_NEXT_WAYPOINT.start
_PREV_THRUST0, _TO_OBSTACLE0 = OBS_PREV_THRUST.start, OBS_TO_OBSTACLE.start

# ------------------------------------------------------------------ the RL observation
RL_TO_WAYPOINT = slice(0, 3)
RL_WAYPOINT_DIR = slice(3, 6)
RL_WAYPOINT_DIST = 6
RL_NEXT_LEG = slice(7, 10)
RL_LEG_DIR = slice(10, 13)
RL_CROSS_TRACK = slice(13, 16)
RL_VELOCITY = slice(16, 19)
RL_VELOCITY_ERROR = slice(19, 22)
RL_REFERENCE_SPEED = 22
RL_BODY_Z = slice(23, 26)
RL_BODY_RATES = slice(26, 29)
RL_PREV_ACTION = slice(29, 32)
RL_IS_LAST = 32
RL_LAST_REACHED = 33
RL_TIME_LEFT = 34
RL_HAS_OBSTACLE = 35
RL_OBSTACLE_DIR = slice(36, 39)
RL_PROXIMITY = 39
RL_CLOSING_SPEED = 40
RL_CONTACT_SOON = 41
RL_LEG_BLOCKED = 42
RL_VELOCITY_CHANGE = slice(43, 46)
RL_FACES = 46  # start of the F face rows of 5 entries
#: rl@4's further obstacle slots: entries per slot
RL_SLOT = 8

#: Inflation of the obstacle for RL_LEG_BLOCKED, m.
LEG_BLOCKED_MARGIN_M = 0.3
#: Time constant of the hold phase's reference velocity (w(q) - r) / tau, s (RL_VELOCITY_ERROR).
HOLD_TIME_CONSTANT_S = 1.0
#: Distance within which RL_WAYPOINT_DIR shrinks linearly to 0, m.
DIRECTION_FADE_M = 1.0


def obs_dim(max_faces: int, observation: str = "paper", slots: int = 1) -> int:
    """Number of entries of the observation kind for F = ``max_faces`` and M = ``slots``
    obstacle slots."""
    if observation == "paper":
        return OBS_FACES + 4 * max_faces + (slots - 1) * (4 + 4 * max_faces)
    if slots == 1:
        return RL_FACES + 5 * max_faces
    return RL_FACES + 5 * max_faces + 1 + (slots - 1) * RL_SLOT


def rl_any_leg_blocked(max_faces: int) -> int:
    """Index of rl@4's RL_ANY_LEG_BLOCKED (after rl@3's entries; table above)."""
    return RL_FACES + 5 * max_faces


def rl_slot(s: int, max_faces: int) -> int:
    """First index of the RL layout's obstacle slot s >= 1 (rl@4; table above)."""
    return RL_FACES + 5 * max_faces + 1 + (s - 1) * RL_SLOT


def obstacle_slot(s: int, max_faces: int) -> tuple[int, int, int]:
    """(first index of the vector to the nearest point, index of the flag, first index of the
    face rows) of the paper layout's obstacle slot s (slot 0: OBS_TO_OBSTACLE,
    OBS_HAS_OBSTACLE, OBS_FACES)."""
    if s == 0:
        return _TO_OBSTACLE0, OBS_HAS_OBSTACLE, OBS_FACES
    base = OBS_FACES + 4 * max_faces + (s - 1) * (4 + 4 * max_faces)
    return base, base + 3, base + 4


def paper_bounds(cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the paper observation for an EnvConfig (the table above)."""
    F, M = cfg.max_obstacle_faces, cfg.observed_obstacles
    lo = np.full(obs_dim(F, "paper", M), -np.inf)
    hi = np.full(obs_dim(F, "paper", M), np.inf)
    for s in (OBS_WAYPOINT, OBS_NEXT_WAYPOINT):
        lo[s], hi[s] = cfg.position_min_m, cfg.position_max_m
    lo[OBS_QUATERNION], hi[OBS_QUATERNION] = -1.0, 1.0
    for k in (OBS_IS_LAST, OBS_LAST_REACHED):
        lo[k], hi[k] = 0.0, 1.0
    lo[OBS_REFERENCE_SPEED] = 0.0
    lo[OBS_PREV_THRUST], hi[OBS_PREV_THRUST] = cfg.thrust_min_n, cfg.thrust_max_n
    for slot in range(M):
        _, has, faces = obstacle_slot(slot, F)
        lo[has], hi[has] = 0.0, 1.0
        faces_lo = lo[faces:faces + 4 * F].reshape(F, 4)
        faces_hi = hi[faces:faces + 4 * F].reshape(F, 4)
        faces_lo[:, :3], faces_hi[:, :3] = -1.0, 1.0
    # Positions can leave the box within the step that ends the episode: left unbounded.
    return lo, hi


def rl_bounds(cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the RL observation: every entry is clipped or bounded by construction."""
    F, M = cfg.max_obstacle_faces, cfg.observed_obstacles
    hi = np.ones(obs_dim(F, "rl", M))
    for s, v in ((RL_TO_WAYPOINT, 2.0), (RL_WAYPOINT_DIST, 2.0), (RL_NEXT_LEG, 2.0),
                 (RL_CROSS_TRACK, 2.0), (RL_VELOCITY_ERROR, 3.0), (RL_BODY_RATES, 3.0),
                 (RL_CLOSING_SPEED, 3.0), (RL_VELOCITY, np.inf), (RL_REFERENCE_SPEED, np.inf),
                 (RL_VELOCITY_CHANGE, 3.0)):
        hi[s] = v
    lo = -hi
    for k in (RL_WAYPOINT_DIST, RL_IS_LAST, RL_LAST_REACHED, RL_TIME_LEFT, RL_HAS_OBSTACLE,
              RL_PROXIMITY, RL_CONTACT_SOON, RL_LEG_BLOCKED, RL_REFERENCE_SPEED):
        lo[k] = 0.0
    if M > 1:
        lo[rl_any_leg_blocked(F)] = 0.0
    for slot in range(1, M):
        b = rl_slot(slot, F)
        hi[b + 5], lo[b + 5] = 3.0, -3.0  # closing speed
        for k in (0, 4, 6, 7):  # flag, proximity, contact soon, leg blocked
            lo[b + k] = 0.0
    return lo, hi


@numba.njit(cache=True)
def fill_paper_row(out, state, waypoints, n_waypoints, index, last_reached, ref_speed, prev_thrust,
                   to_obstacle, has_obstacle):
    """Write the per-step entries of one vehicle's paper observation into ``out`` (layout above).

    ``out``: its (29 + 4F,) row; state (17,); waypoints (Q, 3) padded; index j of the current
    waypoint; prev_thrust (3,) the command applied; to_obstacle (3,). The face rows OBS_FACES:
    are mission data, written once per episode (:func:`fill_face_rows`).
    """
    for k in range(13):  # r, v, q, w_B: the state vector's first 13 entries
        out[k] = state[k]
    nxt = min(index + 1, n_waypoints - 1)
    for k in range(3):
        out[_WAYPOINT0 + k] = waypoints[index, k]
        out[_NEXT_WAYPOINT0 + k] = waypoints[nxt, k]
        out[_PREV_THRUST0 + k] = prev_thrust[k]
        out[_TO_OBSTACLE0 + k] = to_obstacle[k]
    out[OBS_IS_LAST] = 1.0 if index >= n_waypoints - 1 else 0.0
    out[OBS_LAST_REACHED] = 1.0 if last_reached else 0.0
    out[OBS_REFERENCE_SPEED] = ref_speed
    out[OBS_HAS_OBSTACLE] = 1.0 if has_obstacle else 0.0


def fill_face_rows(out: np.ndarray, normals: np.ndarray, offsets: np.ndarray) -> None:
    """Write the F padded face rows [Theta_i, theta_i] of slot 0 into one observation row ``out``."""
    F = normals.shape[0]
    faces = out[OBS_FACES:OBS_FACES + 4 * F].reshape(-1, 4)
    faces[:, 0:3] = normals
    faces[:, 3] = offsets


@numba.njit(cache=True)
def fill_obstacle_slots(out, to_all, dist_all, normals, offsets, n_slots):
    """Write the paper layout's ``n_slots`` obstacle slots of one row ``out``, nearest first:
    slot s holds the s-th nearest obstacle's vector to its nearest point, the flag and its face
    rows; slots beyond the obstacles hold zeros and padding rows [0, 0, 0 | 1]. to_all (K, 3),
    dist_all (K,) (inf: empty slot of the set), normals (K, F, 3), offsets (K, F)."""
    F = normals.shape[1]
    order = np.argsort(dist_all, kind="mergesort")  # stable: ties keep the lower slot first
    for s in range(n_slots):
        if s == 0:
            to0, has, faces = _TO_OBSTACLE0, OBS_HAS_OBSTACLE, OBS_FACES
        else:
            to0 = OBS_FACES + 4 * F + (s - 1) * (4 + 4 * F)
            has, faces = to0 + 3, to0 + 4
        real = s < order.shape[0] and np.isfinite(dist_all[order[s]])
        k = order[s] if real else 0
        for c in range(3):
            out[to0 + c] = to_all[k, c] if real else 0.0
        out[has] = 1.0 if real else 0.0
        for i in range(F):
            for c in range(3):
                out[faces + 4 * i + c] = normals[k, i, c] if real else 0.0
            out[faces + 4 * i + 3] = offsets[k, i] if real else 1.0


def paper_observation(core: Any) -> np.ndarray:
    """(n, 29 + 4F) paper observations of a ``QuadBatch`` (a copy of the rows it keeps current)."""
    return core.obs.copy()


def rl_observation(core: Any) -> np.ndarray:
    """(n, 46 + 5F) RL features of a ``QuadBatch`` from its paper observation ``core.obs``.

    Reads from the core only what the paper observation lacks and the MPC could know as well:
    the start of the current leg (mission data), the step count (for the time left), the
    previous step's velocity (the MPC's x_{k-1}) and the previous thrust in hover-centred
    normalized units.
    One compiled pass per vehicle (``_rl_rows``); the plain-numpy statement of the same features
    is ``tests/reference_observation.py``, which a test holds it to.
    """
    F, M = core.cfg.max_obstacle_faces, core.cfg.observed_obstacles
    out = np.zeros((core.n, obs_dim(F, "rl", M)))
    pg, ob = core.progress, core.obstacles
    _rl_rows(core.obs, core.routes.waypoints, pg.wp_index, pg.steps, core.max_steps,
             pg.prev_velocity, pg.prev_action, F, M, ob.normals, ob.offsets, ob.n_faces, out)
    return out


@numba.njit(cache=True, inline="always")
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@numba.njit(cache=True)
def _rl_rows(paper, waypoints, wp_index, steps, max_steps, prev_velocity, prev_action, F, M,
             set_normals, set_offsets, set_n_faces, out):
    """The RL features (layout above) of every vehicle, written into ``out`` (zeros on entry):
    rl@3 for M = 1 observed obstacle slots, rl@4 for M > 1 (RL_ANY_LEG_BLOCKED over the whole
    obstacle set ``set_*``: normals (n, K, F, 3), offsets (n, K, F), face counts (n, K))."""
    u_w = np.empty(3)
    v_d = np.empty(3)
    leg = np.empty(3)
    for v in range(paper.shape[0]):
        p, o = paper[v], out[v]
        v_ref = p[OBS_REFERENCE_SPEED] if p[OBS_REFERENCE_SPEED] > 0 else 1.0  # never-reset rows hold 0
        j = wp_index[v]
        jp = max(j - 1, 0)
        d_w = math.sqrt((p[_WAYPOINT0] - p[0]) ** 2 + (p[_WAYPOINT0 + 1] - p[1]) ** 2
                        + (p[_WAYPOINT0 + 2] - p[2]) ** 2)
        leg_len = math.sqrt((p[_WAYPOINT0] - waypoints[v, jp, 0]) ** 2
                            + (p[_WAYPOINT0 + 1] - waypoints[v, jp, 1]) ** 2
                            + (p[_WAYPOINT0 + 2] - waypoints[v, jp, 2]) ** 2)
        # the reference velocity's gain on w(j) - r: v_ref / distance en route (eqs. 33-34); in
        # the hold phase 1 / HOLD_TIME_CONSTANT_S, capped at v_ref / distance (0 at w(q))
        holding = p[OBS_LAST_REACHED] > 0.5
        gain = v_ref / d_w if d_w > 1e-9 else 0.0
        if holding:
            gain = min(gain, 1.0 / HOLD_TIME_CONSTANT_S)
        for c in range(3):
            to_w = p[_WAYPOINT0 + c] - p[c]
            u_w[c] = to_w / d_w if d_w > 1e-9 else 0.0
            v_d[c] = gain * to_w
            o[c] = _clip(to_w / 10.0, -2.0, 2.0)  # RL_TO_WAYPOINT
            o[3 + c] = to_w / max(d_w, DIRECTION_FADE_M)  # RL_WAYPOINT_DIR
            o[7 + c] = _clip((p[_NEXT_WAYPOINT0 + c] - p[_WAYPOINT0 + c]) / 10.0, -2.0, 2.0)  # RL_NEXT_LEG
        o[6] = min(d_w, 20.0) / 10.0  # RL_WAYPOINT_DIST
        along = 0.0
        for c in range(3):
            lc = (p[_WAYPOINT0 + c] - waypoints[v, jp, c]) / leg_len if leg_len > 1e-9 else 0.0
            leg[c] = lc if leg_len > 1e-9 else u_w[c]  # before the first switch: towards w(1)
        for c in range(3):
            along += (p[c] - waypoints[v, jp, c]) * leg[c]
        for c in range(3):
            o[10 + c] = leg[c]  # RL_LEG_DIR
            o[13 + c] = _clip((p[c] - waypoints[v, jp, c] - along * leg[c]) / 2.0, -2.0, 2.0)
            vel = p[3 + c]
            o[16 + c] = vel / 5.0  # RL_VELOCITY
            o[19 + c] = _clip((v_d[c] - vel) / v_ref, -3.0, 3.0)  # RL_VELOCITY_ERROR
            o[26 + c] = _clip(p[10 + c] / 5.0, -3.0, 3.0)  # RL_BODY_RATES (OBS_BODY_RATES)
            o[29 + c] = prev_action[v, c]  # RL_PREV_ACTION
            o[43 + c] = _clip(vel - prev_velocity[v, c], -3.0, 3.0)  # RL_VELOCITY_CHANGE
        o[22] = v_ref / 5.0  # RL_REFERENCE_SPEED
        qw, qx, qy, qz = p[6], p[7], p[8], p[9]  # OBS_QUATERNION
        o[23] = 2 * (qx * qz + qw * qy)  # RL_BODY_Z: the body z axis in G
        o[24] = 2 * (qy * qz - qw * qx)
        o[25] = 1 - 2 * (qx * qx + qy * qy)
        o[32] = p[OBS_IS_LAST]
        o[33] = p[OBS_LAST_REACHED]
        o[34] = 1.0 - steps[v] / max_steps  # RL_TIME_LEFT
        # the nearest obstacle (slot 0) at rl@3's places, then rl@4's further slots
        blocked = _rl_obstacle(p, o, v_ref, F, _TO_OBSTACLE0, OBS_HAS_OBSTACLE, OBS_FACES, 35, RL_FACES, True)
        o[RL_LEG_BLOCKED] = 1.0 if blocked else 0.0
        if M == 1:
            continue
        for s in range(1, M):
            to0 = OBS_FACES + 4 * F + (s - 1) * (4 + 4 * F)  # obstacle_slot(s, F)
            b = RL_FACES + 5 * F + 1 + (s - 1) * RL_SLOT  # rl_slot(s, F)
            if _rl_obstacle(p, o, v_ref, F, to0, to0 + 3, to0 + 4, b, 0, False):
                o[b + 7] = 1.0
        for k in range(set_n_faces.shape[1]):  # RL_ANY_LEG_BLOCKED: over the whole set
            nf = set_n_faces[v, k]
            if nf > 0 and np.isfinite(segment_entry_one(p[0:3], p[_WAYPOINT0:_WAYPOINT0 + 3],
                                                        set_normals[v, k], set_offsets[v, k], nf,
                                                        LEG_BLOCKED_MARGIN_M)):
                o[RL_FACES + 5 * F] = 1.0  # rl_any_leg_blocked(F)
                break


@numba.njit(cache=True)
def _rl_obstacle(p, o, v_ref, F, to0, has, faces0, out0, out_faces0, with_faces):
    """One obstacle slot's RL features: from the paper row ``p``'s slot (vector to the nearest
    point at ``to0``, flag at ``has``, face rows at ``faces0``) into ``o``: [flag, direction (3),
    proximity, closing speed, contact soon] at ``out0`` and, ``with_faces``, the F face rows at
    ``out_faces0``.
    Returns whether the segment r -> w(j) meets the obstacle inflated by LEG_BLOCKED_MARGIN_M
    (False for an empty slot, whose features stay 0)."""
    if not p[has] > 0:
        return False
    o[out0] = 1.0  # RL_HAS_OBSTACLE
    clearance = math.sqrt(p[to0] ** 2 + p[to0 + 1] ** 2 + p[to0 + 2] ** 2)
    closing = 0.0
    for c in range(3):
        u = p[to0 + c] / clearance if clearance > 1e-9 else 0.0
        closing += p[3 + c] * u
        o[out0 + 1 + c] = u  # RL_OBSTACLE_DIR
    ttc = clearance / max(closing, 1e-6) if closing > 1e-6 else np.inf
    o[out0 + 4] = math.exp(-clearance)  # RL_PROXIMITY
    o[out0 + 5] = _clip(closing / v_ref, -3.0, 3.0)  # RL_CLOSING_SPEED
    o[out0 + 6] = math.exp(-ttc)  # RL_CONTACT_SOON
    # padding rows [0, 0, 0 | 1] never bind
    fr = p[faces0:faces0 + 4 * F].reshape(F, 4)
    t_in = segment_entry_one(p[0:3], p[_WAYPOINT0:_WAYPOINT0 + 3], fr[:, :3], fr[:, 3], F,
                             LEG_BLOCKED_MARGIN_M)
    for f in range(F if with_faces else 0):
        b0 = faces0 + 4 * f
        n0, n1, n2, off = p[b0], p[b0 + 1], p[b0 + 2], p[b0 + 3]
        real = abs(n0) + abs(n1) + abs(n2) > 0.5  # unit normals vs the [0, 0, 0 | 1] padding
        r5 = out_faces0 + 5 * f
        o[r5], o[r5 + 1], o[r5 + 2] = n0, n1, n2
        if real:
            o[r5 + 3] = math.tanh((n0 * p[0] + n1 * p[1] + n2 * p[2] - off) / 2.0)
            o[r5 + 4] = math.tanh((n0 * p[_WAYPOINT0] + n1 * p[_WAYPOINT0 + 1]
                                   + n2 * p[_WAYPOINT0 + 2] - off) / 2.0)
    return bool(np.isfinite(t_in))
