"""wpmpc-gym: a Gymnasium environment for waypoint-based multirotor guidance (WaypointQuad-v0).

``import wpmpc_gym`` registers ``WaypointQuad-v0``; ``gym.make("wpmpc_gym:WaypointQuad-v0")``
imports and registers it too.
"""

from gymnasium.envs.registration import register, registry

# first: keys the compiled kernels' cache on every source of the package (before any kernel
# module is imported)
from . import kernel_cache  # noqa: F401
from .config import ConfigError, EnvConfig, env_config
from .env import WaypointQuadEnv  # (imports courses.py: the course tiers the config checks)
from .mission import Mission, sample_mission
from .obstacle import Polytope

__all__ = ["ConfigError", "EnvConfig", "Mission", "Polytope", "WaypointQuadEnv", "env_config",
           "sample_mission"]
__version__ = "0.5.0"

#: The course task's defaults: a medium course at every reset, room for the hardest tier's
#: obstacles, collisions ending the episode (``wpmpc_gym.courses``).
COURSE_DEFAULTS = {"difficulty": "medium", "max_obstacles": 16, "terminate_on_collision": True}

if "WaypointQuadCourse-v0" not in registry:
    register(
        id="WaypointQuadCourse-v0",
        entry_point="wpmpc_gym.env:WaypointQuadEnv",
        vector_entry_point="wpmpc_gym.vector_env:WaypointQuadVectorEnv",
        kwargs=dict(COURSE_DEFAULTS),
    )

if "WaypointQuad-v0" not in registry:
    register(
        id="WaypointQuad-v0",
        entry_point="wpmpc_gym.env:WaypointQuadEnv",
        vector_entry_point="wpmpc_gym.vector_env:WaypointQuadVectorEnv",
    )
