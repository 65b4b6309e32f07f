"""Controllers for WaypointQuad-v0, each with SB3's ``predict()``: the paper's MPC (and its
predictive avoidance mode), a velocity-tracking baseline, and trained SB3 policies."""

from .learned import LearnedAgent
from .mpc import MPCAgent, MPCConfig

__all__ = ["LearnedAgent", "MPCAgent", "MPCConfig"]
