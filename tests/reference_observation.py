# ruff: noqa: F403, F405
"""The RL observation in plain numpy: the statement of the features the compiled
``wpmpc_gym.observation._rl_rows`` computes (tests/test_env.py holds one to the other)."""

from __future__ import annotations

from typing import Any

import numpy as np

from wpmpc_gym.observation import *  # noqa: F403  (the layout's names)
from wpmpc_gym.observation import DIRECTION_FADE_M, HOLD_TIME_CONSTANT_S, LEG_BLOCKED_MARGIN_M, obs_dim
from wpmpc_gym.obstacle import segment_entry


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row-wise unit vectors (0 for zero rows) and norms."""
    norm = np.linalg.norm(v, axis=1)
    unit = np.divide(v, norm[:, None], out=np.zeros_like(v), where=norm[:, None] > 1e-9)
    return unit, norm


def rl_observation_reference(core: Any) -> np.ndarray:
    """(n, 46 + 5F) RL features of a ``QuadBatch`` from its paper observation ``core.obs``.

    Reads from the core only what the paper observation lacks and the MPC could know as well:
    the start of the current leg (mission data), the step count (for the time left) and the
    previous step's velocity (the MPC's x_{k-1}).
    ``core.progress.prev_action`` (n, 3): the previous thrust in hover-centred normalized units.
    """
    paper, prev_action = core.obs, core.progress.prev_action
    n = core.n
    rows = np.arange(n)
    F = core.cfg.max_obstacle_faces
    out = np.zeros((n, obs_dim(F, "rl")))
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
    has = paper[:, OBS_HAS_OBSTACLE] > 0
    out[:, RL_HAS_OBSTACLE] = has
    if np.any(has):
        u_o, clearance = _unit(paper[:, OBS_TO_OBSTACLE])
        closing = np.einsum("ij,ij->i", v, u_o)
        with np.errstate(divide="ignore"):
            ttc = np.where(closing > 1e-6, clearance / np.maximum(closing, 1e-6), np.inf)
        faces = paper[:, OBS_FACES:].reshape(n, F, 4)
        normals, offsets = faces[:, :, :3], faces[:, :, 3]
        real = np.abs(normals).sum(axis=2) > 0.5
        t_in = segment_entry(r, w, normals, offsets, LEG_BLOCKED_MARGIN_M)
        rl_faces = out[:, RL_FACES:].reshape(n, F, 5)
        rl_faces[:, :, :3] = normals
        rl_faces[:, :, 3] = np.tanh((np.einsum("nfc,nc->nf", normals, r) - offsets) / 2.0) * real
        rl_faces[:, :, 4] = np.tanh((np.einsum("nfc,nc->nf", normals, w) - offsets) / 2.0) * real
        hm = has[:, None]
        out[:, RL_OBSTACLE_DIR] = u_o * hm
        out[:, RL_PROXIMITY] = np.exp(-clearance) * has
        out[:, RL_CLOSING_SPEED] = np.clip(closing / v_ref, -3.0, 3.0) * has
        out[:, RL_CONTACT_SOON] = np.exp(-ttc) * has
        out[:, RL_LEG_BLOCKED] = np.isfinite(t_in) & has
        rl_faces *= hm[:, :, None]
    return out
