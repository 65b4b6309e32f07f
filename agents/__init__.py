"""Agents for WaypointQuad-v0: the paper's MPC baseline, evaluation and the PPO comparator."""

from .mpc import MPCAgent, MPCConfig

__all__ = ["MPCAgent", "MPCConfig"]
