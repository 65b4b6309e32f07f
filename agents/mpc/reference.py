"""The reference of eqs. (33)-(34): a straight line towards the current waypoint at v_ref."""

from __future__ import annotations

import math

import numba
import numpy as np


def reference(y: np.ndarray, waypoint: np.ndarray, v_ref: float, T: float, N: int,
              hold: bool) -> np.ndarray:
    """(N, 3) reference outputs ybar_{k+1..k+N|k} from ybar_{k|k} = y_k (eqs. (33)-(34)):
    points v_ref T apart on the line from y_k towards the waypoint, never past it; the waypoint
    itself in the hold phase."""
    out = np.empty((N, 3))
    reference_kernel(np.asarray(y, dtype=float), np.asarray(waypoint, dtype=float), float(v_ref),
               float(T), bool(hold), out)
    return out


@numba.njit(cache=True)
def reference_kernel(y, w, v_ref, T, hold, out):
    d0, d1, d2 = w[0] - y[0], w[1] - y[1], w[2] - y[2]
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    for i in range(out.shape[0]):
        step = (v_ref * T) * (i + 1.0)
        if hold or dist == 0.0 or step > dist:
            out[i, 0], out[i, 1], out[i, 2] = w[0], w[1], w[2]
        else:
            out[i, 0] = y[0] + step * (d0 / dist)
            out[i, 1] = y[1] + step * (d1 / dist)
            out[i, 2] = y[2] + step * (d2 / dist)
