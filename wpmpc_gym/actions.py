"""Action checking and the normalized [-1, 1]^3 action variant (affine onto the thrust box)."""

from __future__ import annotations

import numpy as np


def check_action(action, space) -> np.ndarray:
    """The action as a float64 array of the space's shape; raises ValueError on NaN/inf/shape.

    Works for one action (3,) or a batch (n, 3) when ``space`` is the single-env space.
    """
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"action must be numeric, got {action!r}") from exc
    if a.shape[-1:] != space.shape:
        raise ValueError(f"action must have shape {space.shape} (or (n, 3) batched), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action holds NaN or inf: {a.tolist()}")
    return a


def action_to_thrust(action, space, normalized: bool, f_min: np.ndarray,
                     f_max: np.ndarray) -> np.ndarray:
    """The thrust command (N, frame G) for an env action: checked, then mapped if normalized.

    Clipping to the box is left to the simulation core, which records it.
    """
    a = check_action(action, space)
    return from_normalized(a, f_min, f_max) if normalized else a


def from_normalized(a: np.ndarray, f_min: np.ndarray, f_max: np.ndarray) -> np.ndarray:
    """Thrust vector (N) f_min + (a + 1)/2 (f_max - f_min) for normalized a in [-1, 1]."""
    return f_min + 0.5 * (a + 1.0) * (f_max - f_min)


def to_normalized(f: np.ndarray, f_min: np.ndarray, f_max: np.ndarray) -> np.ndarray:
    """Inverse of :func:`from_normalized`."""
    return 2.0 * (f - f_min) / (f_max - f_min) - 1.0
