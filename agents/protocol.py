"""What every agent is: SB3's ``predict()`` plus ``reset()``, and optional diagnostics.

The evaluation (``experiments.evaluation.runner``) flies any object with this shape; nothing in it knows an
agent's kind. An agent may also expose

* ``diagnostics(i)``: named per-episode counters of env i (ints or floats, e.g. the MPC's QP
  fallback steps), which the metrics merge as they are;
* ``decision(i)``: what it decided at its last ``predict()`` for env i, as a mapping with the keys
  ``face`` (int, the obstacle face its plan was constrained by, -1 for none), ``reason`` and
  ``status`` (strings), or None; the metrics read the face at first sight of the obstacle and the
  reason and status at a collision's entry step;
* ``last_row_times_s``: an (n,) array of the compute seconds each env's row took in the last
  batched ``predict()`` (otherwise the runner splits the call's time evenly over the rows).

An agent *factory* given as ``--agent module:callable`` (or by entry point) may declare the env
conventions its agents need, as a run folder's ``run.yaml`` does for a learned agent: an
attribute ``env_overrides`` on the callable, a mapping of the env's convention keys
(``CONVENTION_KEYS``: ``observation``, ``normalize_actions``, ``dtype``, ``max_obstacle_faces``),
applied on top of every
scenario (:func:`declared_env_overrides`).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Agent(Protocol):
    """SB3's ``PolicyPredictor`` plus ``reset()`` (called at the start of every episode)."""

    def predict(self, observation: np.ndarray | dict[str, np.ndarray],
                state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]: ...

    def reset(self) -> None: ...


def diagnostics(agent: Any, i: int = 0) -> dict | None:
    """The agent's named per-episode counters of env i, or None when it keeps none."""
    f = getattr(agent, "diagnostics", None)
    return dict(f(i)) if callable(f) else None


def decision(agent: Any, i: int = 0) -> dict | None:
    """The agent's decision of its last ``predict()`` for env i, or None when it reports none."""
    f = getattr(agent, "decision", None)
    return f(i) if callable(f) else None


def reset(agent: Any) -> None:
    """``agent.reset()`` when it has one (a plain SB3 model has not: it has no memory)."""
    f = getattr(agent, "reset", None)
    if callable(f):
        f()


#: The env keys an agent factory may declare (its observation and action conventions).
CONVENTION_KEYS = ("observation", "normalize_actions", "dtype", "max_obstacle_faces", "observed_obstacles",
                   "append_paper_observation")


def declared_env_overrides(factory: Any, name: str = "agent") -> dict:
    """The ``env_overrides`` an agent factory declares (see the module docstring), checked:
    a mapping of ``CONVENTION_KEYS`` only; ValueError naming the factory otherwise."""
    d = getattr(factory, "env_overrides", None)
    if d is None:
        return {}
    if not isinstance(d, dict):
        raise ValueError(f"{name}: env_overrides must be a mapping of {list(CONVENTION_KEYS)}, got {d!r}")
    bad = sorted(set(d) - set(CONVENTION_KEYS))
    if bad:
        raise ValueError(f"{name}: env_overrides may only declare {list(CONVENTION_KEYS)}, got {bad}")
    return dict(d)
