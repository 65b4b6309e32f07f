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

from wpmpc_gym.config import ConfigError, load_mapping_file
from wpmpc_gym.files import FileFormatError, load_yaml_file

from .. import resolve_path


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
    path = resolve_path(path, "scenarios")
    data = load_mapping_file(path, "scenario file")
    unknown = sorted(set(data) - {"base_config", "axes", "agent", "seeds"})
    if unknown:
        raise ConfigError(f"scenario file {str(path)!r}: unknown key(s) {unknown}")
    if not isinstance(data.get("axes"), dict) or not data["axes"]:
        raise ConfigError(f"scenario file {str(path)!r} needs a non-empty 'axes' mapping")
    bc = data.get("base_config")
    if bc is not None and not isinstance(bc, str):
        raise ConfigError(f"scenario file {str(path)!r}: base_config must be a config file path "
                          f"(or null for none), got {bc!r}")
    base = (path.parent / bc).resolve() if bc is not None else None
    seeds = _seeds(data.get("seeds", [0]), path)
    names = list(data["axes"])
    for a in names:
        ref = data["axes"][a]
        if isinstance(ref, dict) and set(ref) == {"from"}:  # the axis of another scenario file
            src = path.parent / str(ref["from"])
            if not src.is_file():
                raise ConfigError(f"scenario file {str(path)!r}: axis {a!r} refers to "
                                  f"{ref['from']!r}, which does not exist ({str(src)!r})")
            try:
                other = load_yaml_file(src) or {}
            except FileFormatError as exc:
                raise ConfigError(f"scenario file {exc}") from None
            if not isinstance(other, dict) or a not in (other.get("axes") or {}):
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
            for sect in ("env", "vehicle", "mpc"):
                if not isinstance(item.get(sect, {}), dict):
                    raise ConfigError(f"scenario file {str(path)!r}, axis {axis!r}, item "
                                      f"{item.get('label')!r}: {sect} must be a mapping of fields, "
                                      f"got {item[sect]!r}")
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
    where = f"scenario file {str(path)!r}: seeds"

    def seed_int(x: Any) -> bool:
        return isinstance(x, int) and not isinstance(x, bool) and x >= 0

    if isinstance(spec, dict) and set(spec) == {"start", "count"}:
        a, n = spec["start"], spec["count"]
        if not seed_int(a):
            raise ConfigError(f"{where}.start must be an int >= 0, got {a!r}")
        if not seed_int(n) or n < 1:
            raise ConfigError(f"{where}.count must be an int >= 1, got {n!r}")
        return list(range(a, a + n))
    if isinstance(spec, list) and spec:
        bad = [x for x in spec if not seed_int(x)]
        if bad:
            raise ConfigError(f"{where} must be ints >= 0 (no bools), got {bad[0]!r}")
        dup = sorted({x for x in spec if spec.count(x) > 1})
        if dup:
            raise ConfigError(f"{where} lists {dup} more than once: each mission would count twice")
        return list(spec)
    raise ConfigError(f"{where} must be a non-empty list of ints or {{start, count}}, got {spec!r}")


def paper_trajectories(path: str | Path = "configs/scenarios/paper.yaml") -> dict[str, dict]:
    """{label: env overrides} of the paper's trajectories (waypoints and cube), read from the
    scenario file, the one place that holds them with the grid."""
    _, _, data = load_scenarios(path)
    return {item["label"]: dict(item["env"]) for item in data["axes"]["trajectory"]}


@dataclass(frozen=True)
class ScenarioSet:
    """A scenario file parsed once (:func:`scenario_set`): its path, base config, expanded
    scenarios and raw mapping. The evaluation passes this value down instead of the path, so
    one command reads the file once."""

    path: Path
    base: Path | None
    scenarios: list[Scenario]
    raw: dict

    @property
    def agent(self) -> str | None:
        """The ``agent`` the file names (None when it names none); checked to be a string."""
        agent = self.raw.get("agent")
        if agent is not None and (not isinstance(agent, str) or not agent):
            raise ConfigError(f"scenario file {str(self.path)!r}: agent must be an agent spec string, "
                              f"got {agent!r}")
        return agent


def scenario_set(src: str | Path | ScenarioSet) -> ScenarioSet:
    """``src`` parsed (a path or a shipped set's name), or ``src`` itself if it is parsed already."""
    if isinstance(src, ScenarioSet):
        return src
    base, scenarios, raw = load_scenarios(src)
    return ScenarioSet(resolve_path(src, "scenarios"), base, scenarios, raw)


def scenario_agent(path: str | Path | ScenarioSet) -> str | None:
    """The ``agent`` a scenario file names (None when it names none); checked to be a string."""
    return scenario_set(path).agent
