"""Controllers for WaypointQuad-v0, each with SB3's ``predict()``: the paper's MPC (and its
predictive avoidance mode), a velocity-tracking baseline, trained SB3 policies, and a safety
filter that puts any of them under the predictive MPC's constraint set."""

from .learned import LearnedAgent
from .mpc import MPCAgent, MPCConfig
from .safety_filter import SafetyFilter

__all__ = ["LearnedAgent", "MPCAgent", "MPCConfig", "SafetyFilter"]
