"""The episodes of a flown set, kept as data so that ``compare --reuse`` can rebuild its tables.

Two files beside the set's results: ``episodes.json`` (the fingerprint of what produced them,
their count, and per episode its scenario index, labels, seed and metrics) and ``episodes.npz``
(each episode's path and inside-obstacle flags, read with ``allow_pickle=False``). Neither
format can run code when read. The mission and config of an episode are rebuilt from its
scenario and seed by a reset (no flight), as the runner built them. A cache is used only if it
reads cleanly, carries the expected fingerprint (the package's source files, the agent spec and
overrides, the scenario file's bytes, a learned agent's model files) and holds one episode per
scenario of the set; otherwise :func:`load` says why and the set is flown again.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from wpmpc_gym.files import file_digest, write_atomic

from .agent_spec import AgentFactory
from .runner import Episode
from .scenarios import load_scenarios

JSON_NAME, NPZ_NAME = "episodes.json", "episodes.npz"
#: the format of the two files (a change of it makes every older cache stale)
FORMAT = 1


def code_fingerprint(root: Path | None = None) -> str:
    """sha256 of the ``.py`` files of the packages that fly and measure episodes, their
    sub-packages included (``agents/mpc``, ``experiments/evaluation``, ``experiments/studies``:
    before 2026-12-18 only each package's top-level files counted, so a change to the MPC's QP
    did not make a kept cache stale). ``root``: the checkout (default: this one)."""
    root = Path(__file__).resolve().parents[2] if root is None else Path(root)
    h = hashlib.sha256()
    for pkg in ("wpmpc_gym", "agents", "experiments"):
        for p in sorted((root / pkg).rglob("*.py")):
            h.update(p.relative_to(root).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()


def _encode(v: Any) -> Any:
    """A metric as JSON data, arrays and numpy scalars tagged so that they come back as such."""
    if isinstance(v, np.ndarray):
        return {"__ndarray__": v.tolist(), "dtype": str(v.dtype)}
    if isinstance(v, np.generic):
        return _encode(v.item())
    if isinstance(v, float) and not math.isfinite(v):
        return {"__float__": repr(v)}
    if isinstance(v, dict):
        return {str(k): _encode(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_encode(x) for x in v]
    return v


def _decode(v: Any) -> Any:
    if isinstance(v, dict):
        if "__ndarray__" in v:
            return np.asarray(v["__ndarray__"], dtype=v["dtype"])
        if "__float__" in v:
            return float(v["__float__"])
        return {k: _decode(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_decode(x) for x in v]
    return v


def save(out: Path, fingerprint: str, episodes: list[Episode], scenario_file: str | Path) -> None:
    """Write the cache of ``episodes`` (flown from ``scenario_file``) into ``out``."""
    _, scenarios, _ = load_scenarios(scenario_file)
    index = {(sc.name, sc.seed): i for i, sc in enumerate(scenarios)}
    records, arrays = [], {}
    for k, e in enumerate(episodes):
        records.append({"index": index[(e.scenario.name, e.scenario.seed)], "labels": dict(e.scenario.labels),
                        "seed": e.scenario.seed, "metrics": _encode(e.metrics)})
        arrays[f"path_{k}"] = np.asarray(e.path)
        arrays[f"inside_{k}"] = np.asarray(e.inside)
        if e.marked is not None:
            arrays[f"marked_{k}"] = np.asarray(e.marked)
    def npz(p: Path) -> None:
        with open(p, "wb") as fh:
            np.savez(fh, **arrays)  # type: ignore[arg-type]  # numpy's stub types the first kwarg

    write_atomic(out / NPZ_NAME, npz)
    # the arrays' own digest: a swapped episodes.npz (another agent's run of the set) is not reused
    write_atomic(out / JSON_NAME, json.dumps({"format": FORMAT, "fingerprint": fingerprint,
                                              "npz": file_digest(out / NPZ_NAME),
                                              "count": len(records), "episodes": records}))
    (out / "episodes.pkl").unlink(missing_ok=True)  # the pickled cache of wpmpc-gym <= 0.5


def load(out: Path, fingerprint: str, scenario_file: str | Path,
         factory: AgentFactory) -> tuple[list[Episode] | None, str]:
    """The cached episodes in ``out`` and "" if they can be trusted, else (None, why not);
    ``factory``: the agent's, whose env conventions the episodes were flown with."""
    jf, nf = out / JSON_NAME, out / NPZ_NAME
    if not jf.is_file() or not nf.is_file():
        old = " (a pickled cache of an older version is never read)" if (out / "episodes.pkl").exists() else ""
        return None, f"no cache{old}"
    try:
        meta = json.loads(jf.read_text())
        with np.load(nf, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, KeyError) as exc:  # truncated, not JSON, not an npz
        return None, f"the cache cannot be read ({type(exc).__name__}: {str(exc)[:80]})"
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        return None, "the cache is of another format"
    if meta.get("fingerprint") != fingerprint:
        return None, "the cache is stale (another version of the code, agent, scenario file or model)"
    if meta.get("npz") != file_digest(nf):
        return None, f"{NPZ_NAME} is not the one {JSON_NAME} was written with"
    base, scenarios, _ = load_scenarios(scenario_file)
    recs = meta.get("episodes")
    if not isinstance(recs, list) or meta.get("count") != len(recs) or len(recs) != len(scenarios):
        n = len(recs) if isinstance(recs, list) else "no"
        return None, f"the cache holds {n} episodes for a set of {len(scenarios)}"
    episodes = []
    overrides = dict(factory.env_overrides)
    for k, r in enumerate(recs):
        try:
            sc = scenarios[int(r["index"])]
            if dict(sc.labels) != r["labels"] or sc.seed != r["seed"]:
                return None, f"cached episode {k} is not scenario {r['index']} of the set"
            path, inside = arrays[f"path_{k}"], arrays[f"inside_{k}"]
        except (KeyError, IndexError, TypeError, ValueError):
            return None, f"cached episode {k} is incomplete"
        env = gym.make("WaypointQuad-v0", config=str(base) if base else None, **{**sc.env, **overrides},
                       vehicle=sc.vehicle)
        env.reset(seed=sc.seed)  # the episode's mission and config, drawn as when it flew
        u: Any = env.unwrapped
        marked = arrays.get(f"marked_{k}")
        episodes.append(Episode(sc, _decode(r["metrics"]), path, inside.astype(bool), u.mission, u.config,
                                None if marked is None else marked.astype(bool)))
        env.close()
    return episodes, ""
