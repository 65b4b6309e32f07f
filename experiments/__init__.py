"""The experiment stage: scenario sets, the episode runner (serial, local processes or Ray),
metrics, reports, the paper's outcome table and figures, and PPO training.

Everything here uses the env's and the agents' public interfaces: ``gym.make``/``make_vec``,
``reset``/``step``/``info``, the unwrapped env's documented ``mission`` and ``config`` attributes
(what was flown), and an agent's ``predict()``/``reset()`` with the optional methods of
``agents.protocol`` (``diagnostics``, ``decision``); no private attribute.
"""

from pathlib import Path

from wpmpc_gym.files import CONFIG_DIR, shipped

#: The shipped configs (``wpmpc_gym/configs``, also reachable as ``configs/`` in a checkout):
#: commands resolve config and scenario references against it, so they work from any directory
#: and in a regular (non-editable) install.
CONFIGS = CONFIG_DIR


def resolve_path(path: str | Path, folder: str = "") -> Path:
    """``path`` as given when it exists, else a shipped config (``wpmpc_gym.files.shipped``)."""
    return shipped(path, folder)
