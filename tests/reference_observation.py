# ruff: noqa: F403, F405
"""The RL observation in plain numpy: the statement of the features the compiled
``wpmpc_gym.observation._rl_rows`` computes (tests/test_env.py holds one to the other)."""

from __future__ import annotations

from typing import Any

import numpy as np

from wpmpc_gym.observation import *  # noqa: F403  (the layout's names)
from wpmpc_gym.observation import (
    DIRECTION_FADE_M,
    HOLD_TIME_CONSTANT_S,
    LEG_BLOCKED_MARGIN_M,
    obs_dim,
    obstacle_slot,
    rl_slot,
)
from wpmpc_gym.obstacle import segment_entry


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row-wise unit vectors (0 for zero rows) and norms."""
    norm = np.linalg.norm(v, axis=1)
    unit = np.divide(v, norm[:, None], out=np.zeros_like(v), where=norm[:, None] > 1e-9)
    return unit, norm


def rl_observation_reference(core: Any) -> np.ndarray:
    """(n, 46 + 5F, or 47 + 5F + (M - 1)(8 + 5F)) RL features (rl@3, or rl@4 for M > 1 observed obstacles)
    of a ``QuadBatch`` from its paper observation ``core.obs``.

    Reads from the core only what the paper observation lacks and the MPC could know as well:
    the start of the current leg (mission data), the step count (for the time left) and the
    previous step's velocity (the MPC's x_{k-1}).
    ``core.progress.prev_action`` (n, 3): the previous thrust in hover-centred normalized units.
    """
    paper, prev_action = core.obs, core.progress.prev_action
    n = core.n
    rows = np.arange(n)
    F, M = core.cfg.max_obstacle_faces, core.cfg.observed_obstacles
    out = np.zeros((n, obs_dim(F, "rl", M)))
    r, v = paper[:, OBS_POSITION], paper[:, OBS_VELOCITY]
    w, w_next = paper[:, OBS_WAYPOINT], paper[:, OBS_NEXT_WAYPOINT]
    v_ref = paper[:, OBS_REFERENCE_SPEED]
    v_ref = np.where(v_ref > 0, v_ref, 1.0)  # rows of vehicles never reset hold zeros
    to_w = w - r
    u_w, d_w = _unit(to_w)
    out[:, RL_TO_WAYPOINT] = np.clip(to_w / 10.0, -2.0, 2.0)
    out[:, RL_WAYPOINT_DIR] = to_w / np.maximum(d_w, DIRECTION_FADE_M)[:, None]
    out[:, RL_WAYPOINT_DIST] = np.minimum(d_w, 20.0) / 10.0
    out[:, RL_NEXT_LEG] = np.clip((w_next - w) / 10.0, -2.0, 2.0)
    w_prev = core.routes.waypoints[rows, np.maximum(core.progress.wp_index - 1, 0)]
    leg, leg_len = _unit(w - w_prev)
    leg = np.where(leg_len[:, None] > 1e-9, leg, u_w)  # before the first switch: towards w(1)
    along = np.einsum("ij,ij->i", r - w_prev, leg)
    out[:, RL_LEG_DIR] = leg
    out[:, RL_CROSS_TRACK] = np.clip((r - w_prev - along[:, None] * leg) / 2.0, -2.0, 2.0)
    out[:, RL_VELOCITY] = v / 5.0
    # reference velocity: v_ref towards w(j) en route; in the hold phase (w(q) - r) / tau, capped at v_ref
    holding = paper[:, OBS_LAST_REACHED] > 0.5
    hold_v = to_w / HOLD_TIME_CONSTANT_S
    hold_speed = np.linalg.norm(hold_v, axis=1)
    hold_v = np.where((hold_speed > v_ref)[:, None], v_ref[:, None] * u_w, hold_v)
    v_d = np.where(holding[:, None], hold_v, v_ref[:, None] * u_w)
    out[:, RL_VELOCITY_ERROR] = np.clip((v_d - v) / v_ref[:, None], -3.0, 3.0)
    out[:, RL_REFERENCE_SPEED] = v_ref / 5.0
    qw, qx, qy, qz = (paper[:, OBS_QUATERNION][:, i] for i in range(4))
    out[:, RL_BODY_Z] = np.stack([2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx),
                                  1 - 2 * (qx * qx + qy * qy)], axis=1)
    out[:, RL_BODY_RATES] = np.clip(paper[:, OBS_BODY_RATES] / 5.0, -3.0, 3.0)
    out[:, RL_PREV_ACTION] = prev_action
    out[:, RL_IS_LAST] = paper[:, OBS_IS_LAST]
    out[:, RL_LAST_REACHED] = paper[:, OBS_LAST_REACHED]
    out[:, RL_TIME_LEFT] = 1.0 - core.progress.steps / core.max_steps
    out[:, RL_VELOCITY_CHANGE] = np.clip(v - core.progress.prev_velocity, -3.0, 3.0)
    # the nearest obstacle at rl@3's places; rl@4's further slots after the face rows
    blocked = _obstacle_features(paper, r, v, w, v_ref, F, *obstacle_slot(0, F), out,
                                 RL_HAS_OBSTACLE, RL_FACES)
    out[:, RL_LEG_BLOCKED] = blocked
    if M > 1:
        for s in range(1, M):
            b = rl_slot(s, F)
            out[:, b + 7] = _obstacle_features(paper, r, v, w, v_ref, F, *obstacle_slot(s, F), out,
                                               b, None)
        ob = core.obstacles  # RL_ANY_LEG_BLOCKED: over every obstacle of the set
        any_blocked = np.zeros(n, dtype=bool)
        for k in range(ob.n_faces.shape[1]):
            real_k = ob.n_faces[:, k] > 0
            t_k = segment_entry(r, w, ob.normals[:, k], ob.offsets[:, k], LEG_BLOCKED_MARGIN_M)
            any_blocked |= real_k & np.isfinite(t_k)
        out[:, rl_any_leg_blocked(F)] = any_blocked
    return out


def _obstacle_features(paper, r, v, w, v_ref, F, to0, has_i, faces0, out, out0, out_faces0):
    """One obstacle slot's features [flag, direction, proximity, closing, contact] at ``out0``
    and its face rows at ``out_faces0`` (None: none); returns (n,) whether the leg r -> w meets
    it inflated."""
    n = paper.shape[0]
    has = paper[:, has_i] > 0
    out[:, out0] = has
    u_o, clearance = _unit(paper[:, to0:to0 + 3])
    closing = np.einsum("ij,ij->i", v, u_o)
    with np.errstate(divide="ignore"):
        ttc = np.where(closing > 1e-6, clearance / np.maximum(closing, 1e-6), np.inf)
    faces = paper[:, faces0:faces0 + 4 * F].reshape(n, F, 4)
    normals, offsets = faces[:, :, :3], faces[:, :, 3]
    real = np.abs(normals).sum(axis=2) > 0.5
    t_in = segment_entry(r, w, normals, offsets, LEG_BLOCKED_MARGIN_M)
    hm = has[:, None]
    if out_faces0 is not None:
        rl_faces = out[:, out_faces0:out_faces0 + 5 * F].reshape(n, F, 5)
        rl_faces[:, :, :3] = normals * hm[:, :, None]
        rl_faces[:, :, 3] = np.tanh((np.einsum("nfc,nc->nf", normals, r) - offsets) / 2.0) * real * hm
        rl_faces[:, :, 4] = np.tanh((np.einsum("nfc,nc->nf", normals, w) - offsets) / 2.0) * real * hm
    out[:, out0 + 1:out0 + 4] = u_o * hm
    out[:, out0 + 4] = np.exp(-clearance) * has
    out[:, out0 + 5] = np.clip(closing / v_ref, -3.0, 3.0) * has
    out[:, out0 + 6] = np.exp(-ttc) * has
    return np.isfinite(t_in) & has
