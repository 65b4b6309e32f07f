"""Action checking and the normalized action, centred on hover.

With ``normalize_actions=True`` the action ``a`` lies in [-1, 1]^3 and maps, axis by axis and
piecewise linearly, onto the thrust box with a = 0 at the hover thrust f_h = (0, 0, m g):

    f = f_h + a (f_max - f_h)   for a >= 0,        f = f_h + a (f_h - f_min)   for a < 0,

so a = -1 is f_min, a = 0 hovers and a = +1 is f_max (Table 1's box: z from 2 N at -1 through
9.81 N at 0 to 20 N at +1; x, y linear, +-1 N). The map is continuous and monotone.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def check_action(action: Any, space: Any) -> np.ndarray:
    """The action as a float64 array of the space's shape; raises ValueError on NaN/inf/shape.

    Works for one action (3,) or a batch (n, 3) when ``space`` is the single-env space.
    Real numbers only: a complex, bool or string action is refused, not cast.
    """
    if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == space.shape:
        # the common case (a float array of the space's shape), without the general conversions
        if not np.isfinite(action).all():
            raise ValueError(f"action holds NaN or inf: {action.tolist()}")
        return action.astype(np.float64, copy=False)
    a = np.asarray(action)
    if a.dtype == object or not (np.issubdtype(a.dtype, np.floating)
                                 or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"action must hold real numbers, got dtype {a.dtype}: {action!r}")
    a = a.astype(np.float64, copy=False)
    if a.shape[-1:] != space.shape or a.ndim > 2:
        raise ValueError(f"action must have shape {space.shape} (or (n, 3) batched), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action holds NaN or inf: {a.tolist()}")
    return a


def hover_thrust(mass_kg: float, gravity_m_s2: float) -> np.ndarray:
    """f_h = (0, 0, m g), N, frame G: the thrust that holds the vehicle still."""
    return np.array([0.0, 0.0, mass_kg * gravity_m_s2])


def from_normalized(a: np.ndarray, f_min: np.ndarray, f_max: np.ndarray,
                    f_hover: np.ndarray) -> np.ndarray:
    """Thrust vector (N) for a normalized action a in [-1, 1]^3 (map: module docstring)."""
    return f_hover + np.where(a >= 0, a * (f_max - f_hover), a * (f_hover - f_min))


def to_normalized(f: np.ndarray, f_min: np.ndarray, f_max: np.ndarray,
                  f_hover: np.ndarray) -> np.ndarray:
    """Inverse of :func:`from_normalized`."""
    d = f - f_hover
    return np.where(d >= 0, d / (f_max - f_hover), d / (f_hover - f_min))


def action_to_thrust(action: Any, space: Any, normalized: bool, f_min: np.ndarray,
                     f_max: np.ndarray, f_hover: np.ndarray) -> np.ndarray:
    """The thrust command (N, frame G) for an env action: checked, then mapped if normalized.

    Clipping to the box is left to the simulation core, which records it.
    """
    a = check_action(action, space)
    return from_normalized(a, f_min, f_max, f_hover) if normalized else a
