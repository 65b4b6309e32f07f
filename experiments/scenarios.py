"""Scenario sets (configs/scenarios/*.yaml): a grid of axes, each item overriding the base
config's ``env``, ``vehicle`` and ``mpc`` sections, times an optional seed list.

A scenario set is ``{base_config, agent, seeds, axes}``: ``axes`` maps an axis name to a list of
items ``{label, env: {...}, vehicle: {...}, mpc: {...}}``; every combination of one item per axis
is a scenario. An axis given as ``{from: other.yaml}`` is that file's axis of the same name.
``seeds`` is a list of ints or ``{start, count}`` (a held-out set is a seed range).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from wpmpc_gym.config import ConfigError

from . import resolve_path


@dataclass
class Scenario:
    labels: dict[str, str]  # axis -> item label
    seed: int = 0  # reset(seed=...) of the episode
    env: dict = field(default_factory=dict)
    vehicle: dict = field(default_factory=dict)
    mpc: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return " | ".join(f"{v}" for v in self.labels.values())


def load_scenarios(path: str | Path) -> tuple[Path | None, list[Scenario], dict]:
    """Expand a scenario file's grid. Returns (base config path, scenarios, raw file)."""
    path = resolve_path(path)
    if not path.is_file():
        raise ConfigError(f"scenario file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"scenario file {str(path)!r} is not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"scenario file {str(path)!r} must hold a mapping")
    unknown = sorted(set(data) - {"base_config", "axes", "agent", "seeds"})
    if unknown:
        raise ConfigError(f"scenario file {str(path)!r}: unknown key(s) {unknown}")
    if not isinstance(data.get("axes"), dict) or not data["axes"]:
        raise ConfigError(f"scenario file {str(path)!r} needs a non-empty 'axes' mapping")
    base = (path.parent / data["base_config"]).resolve() if "base_config" in data else None
    seeds = _seeds(data.get("seeds", [0]), path)
    names = list(data["axes"])
    for a in names:
        ref = data["axes"][a]
        if isinstance(ref, dict) and set(ref) == {"from"}:  # the axis of another scenario file
            other = yaml.safe_load((path.parent / str(ref["from"])).read_text()) or {}
            if a not in (other.get("axes") or {}):
                raise ConfigError(f"scenario file {str(path)!r}: axis {a!r} refers to "
                                  f"{ref['from']!r}, which has no such axis")
            data["axes"][a] = other["axes"][a]
        if not isinstance(data["axes"][a], list) or not data["axes"][a]:
            raise ConfigError(f"scenario file {str(path)!r}: axis {a!r} must be a non-empty list")
    out = []
    for combo, seed in itertools.product(itertools.product(*(data["axes"][a] for a in names)), seeds):
        sc = Scenario({}, seed)
        for axis, item in zip(names, combo):
            if not isinstance(item, dict):
                raise ConfigError(f"scenario file {str(path)!r}, axis {axis!r}: items must be "
                                  f"mappings, got {item!r}")
            bad = sorted(set(item) - {"label", "env", "vehicle", "mpc"})
            if bad or "label" not in item:
                raise ConfigError(f"scenario file {str(path)!r}, axis {axis!r}: items need a "
                                  f"'label' and only env/vehicle/mpc, got {sorted(item)}")
            sc.labels[axis] = str(item["label"])
            sc.env.update(item.get("env", {}))
            sc.vehicle.update(item.get("vehicle", {}))
            sc.mpc.update(item.get("mpc", {}))
        if len(seeds) > 1:
            sc.labels["seed"] = str(seed)
        out.append(sc)
    return base, out, data


def _seeds(spec: Any, path: Path) -> list[int]:
    """``seeds``: a list of ints or {start, count} (a held-out set is a seed range)."""
    if isinstance(spec, dict) and set(spec) == {"start", "count"}:
        return list(range(int(spec["start"]), int(spec["start"]) + int(spec["count"])))
    if isinstance(spec, list) and spec and all(isinstance(x, int) for x in spec):
        return spec
    raise ConfigError(f"scenario file {str(path)!r}: 'seeds' must be a list of ints or "
                      f"{{start, count}}, got {spec!r}")


def paper_trajectories(path: str | Path = "configs/scenarios/paper.yaml") -> dict[str, dict]:
    """{label: env overrides} of the paper's trajectories (waypoints and cube), read from the
    scenario file, the one place that holds them with the grid."""
    _, _, data = load_scenarios(path)
    return {item["label"]: dict(item["env"]) for item in data["axes"]["trajectory"]}
