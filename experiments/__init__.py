"""The experiment stage: scenario sets, the episode runner (serial, local processes or Ray),
metrics, reports, the paper's outcome table and figures, and PPO training.

Everything here uses only public APIs: ``gym.make``, ``reset``/``step``/``info`` and an agent's
``predict()``.
"""

from pathlib import Path

#: The repository's configs/ folder (shipped configs are resolved against it, so the console
#: scripts work from any directory of an editable install).
CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def resolve_path(path: str | Path) -> Path:
    """``path`` as given when it exists, else relative to the repository (``configs/...``)."""
    p = Path(path)
    if p.exists() or p.is_absolute():
        return p
    alt = CONFIGS.parent / p
    return alt if alt.exists() else p
