"""Reading an env's configuration (never its state) through public attributes.

Works for a gymnasium env or wrapper, the batched gymnasium VectorEnv, gymnasium's SyncVectorEnv
and any SB3 VecEnv (``get_attr``).
"""

from __future__ import annotations

from typing import Any

from wpmpc_gym.config import EnvConfig


def env_config_of(env: Any) -> EnvConfig:
    """The EnvConfig of a gym env, wrapper, gymnasium VectorEnv or SB3 VecEnv."""
    base = getattr(env, "unwrapped", env)
    if isinstance(getattr(base, "config", None), EnvConfig):
        return base.config
    if hasattr(env, "get_attr"):  # SB3 VecEnv
        return env.get_attr("config", indices=[0])[0]
    if hasattr(env, "envs"):  # gymnasium SyncVectorEnv
        return env.envs[0].unwrapped.config
    raise TypeError(f"cannot find a WaypointQuad EnvConfig on {env!r}")


def config_path_of(env: Any) -> str | None:
    """The config file the env was built from (None when it was built from kwargs only)."""
    base = getattr(env, "unwrapped", env)
    if hasattr(base, "config_path"):
        return base.config_path
    if hasattr(env, "get_attr"):
        try:
            return env.get_attr("config_path", indices=[0])[0]
        except AttributeError:
            return None
    if hasattr(env, "envs"):
        return getattr(env.envs[0].unwrapped, "config_path", None)
    return None
