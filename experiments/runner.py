"""Fly agents over scenarios: one episode, or a whole scenario set serially, on local worker
processes or on Ray, with identical results (each episode depends only on its scenario and seed).

Agent specs: ``mpc`` (the MPC, with the scenario's ``mpc`` overrides), ``ppo:<run folder or
model zip>`` (a trained PPO run, with its normalization and conventions) or ``module:callable``
(called with the env, e.g. ``agents.baselines:make_velocity_agent``).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401  (registers the env)
from wpmpc_gym.config import ConfigError

from .metrics import entry_decision, episode_metrics, first_sight
from .scenarios import Scenario, load_scenarios

AGENT_KINDS = "'mpc', 'ppo:<run folder or model.zip>' or 'module:callable'"


@dataclass
class Episode:
    scenario: Scenario
    metrics: dict
    path: np.ndarray  # (k+1, 3) positions at the control instants, m
    inside: np.ndarray  # (k,) bool, step k -> k+1 had a physics step inside the obstacle
    mission: Any  # its waypoints are the reference polyline
    config: Any = None  # the episode's EnvConfig


class AgentFactory:
    """Builds the agent for one scenario's env; ``env_overrides`` are the env conventions the
    agent needs (a learned agent's observation and action kinds), applied on top of the scenario.
    """

    def __init__(self, build: Callable[[gym.Env, Scenario], Any], env_overrides: dict | None = None):
        self.build = build
        self.env_overrides = dict(env_overrides or {})

    def __call__(self, env: gym.Env, sc: Scenario) -> Any:
        return self.build(env, sc)


def make_agent_factory(spec: str, solver: str | None = None,
                       mpc_overrides: dict | None = None) -> AgentFactory:
    """The factory of an agent spec (module docstring); ConfigError names a bad one.
    ``solver`` and ``mpc_overrides`` apply to the MPC on top of each scenario's ``mpc`` items."""
    if spec == "mpc":
        from agents.mpc import MPCAgent, MPCConfig

        extra = {**(mpc_overrides or {}), **({"solver": solver} if solver else {})}
        MPCConfig.from_dict(extra)  # refuse a bad override before flying anything
        return AgentFactory(lambda env, sc: MPCAgent.from_env(env, **{**sc.mpc, **extra}))
    if spec.startswith("ppo:"):
        from agents.learned import LearnedAgent

        learned = LearnedAgent.load(spec[4:])
        return AgentFactory(lambda env, sc: learned.for_env(env), learned.env_overrides)
    if ":" in spec:
        mod, fn = spec.split(":", 1)
        try:
            f = getattr(importlib.import_module(mod), fn)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"agent {spec!r}: cannot import {fn!r} from {mod!r} ({exc})") from exc
        return AgentFactory(lambda env, sc: f(env))
    raise ConfigError(f"unknown agent {spec!r}: use {AGENT_KINDS}")


def run_episode(env: gym.Env, agent: Any, seed: int = 0) -> dict:
    """One episode: infos, predict() times, positions and velocities at the control instants and,
    for agents that expose a plan (the MPC's ``last_plans``), its face decision per step."""
    obs, info0 = env.reset(seed=seed)
    if hasattr(agent, "reset"):
        agent.reset()
    infos, times, decisions = [], [], []
    path, vel = [info0["position"].copy()], [info0["velocity"].copy()]
    start = True
    while True:
        t0 = time.perf_counter()
        action, _ = agent.predict(obs, episode_start=np.array([start]), deterministic=True)
        times.append(time.perf_counter() - t0)
        plans = getattr(agent, "last_plans", None)
        decisions.append({"face": plans[0].face, "reason": plans[0].face_reason,
                          "status": plans[0].status} if plans else None)
        start = False
        obs, _, term, trunc, info = env.step(action)
        infos.append(info)
        path.append(info["position"].copy())
        vel.append(info["velocity"].copy())
        if term or trunc:
            return {"infos": infos, "times": times, "path": np.array(path),
                    "velocity": np.array(vel), "decisions": decisions}


def fly(base: Path | None, sc: Scenario, factory: AgentFactory) -> Episode:
    """Build the scenario's env and agent, fly one episode, compute its metrics."""
    env = gym.make("WaypointQuad-v0", config=str(base) if base else None,
                   **{**sc.env, **factory.env_overrides}, vehicle=sc.vehicle)
    agent = factory(env, sc)
    run = run_episode(env, agent, seed=sc.seed)
    u: Any = env.unwrapped
    cfg = u.config
    counters = agent.counters[0] if hasattr(agent, "counters") else None
    faces = [d["face"] if d else -1 for d in run["decisions"]]
    sight = first_sight(run["path"], run["velocity"], faces, u.mission,
                        np.array(cfg.thrust_min_n), np.array(cfg.thrust_max_n),
                        cfg.vehicle.mass_kg, cfg.vehicle.gravity_m_s2)
    sight.update(entry_decision(run["infos"], run["decisions"], run["velocity"]))
    m = episode_metrics(run["infos"], u.mission, cfg.physics_rate_hz, cfg.hold_radius_m,
                        run["times"], counters, sight, run["path"])
    inside = np.array([i["inside_obstacle_steps"] > 0 for i in run["infos"]])
    env.close()
    return Episode(sc, m, run["path"], inside, u.mission, cfg)


# ------------------------------------------------------------------ distributing episodes

_WORKER_FACTORY: dict[tuple, AgentFactory] = {}


def fly_chunk(base: Path | None, items: list[tuple[int, Scenario]], agent_spec: str,
              solver: str | None, mpc_overrides: dict | None = None) -> list[tuple[int, Episode | str]]:
    """Worker task: fly a chunk of (index, scenario); a failure becomes an error string naming
    the scenario and seed, so the driver keeps every episode that did finish."""
    key = (agent_spec, solver, repr(sorted((mpc_overrides or {}).items())))
    if agent_spec.startswith("ppo:"):
        import torch

        torch.set_num_threads(1)  # one small forward pass per step: threads only contend
    if key not in _WORKER_FACTORY:  # load a learned model once per worker process
        _WORKER_FACTORY[key] = make_agent_factory(agent_spec, solver, mpc_overrides)
    factory = _WORKER_FACTORY[key]
    out: list[tuple[int, Episode | str]] = []
    for i, sc in items:
        try:
            out.append((i, fly(base, sc, factory)))
        except Exception as exc:  # reported by the driver with the scenario that failed
            out.append((i, f"scenario {sc.name!r} (seed {sc.seed}): {type(exc).__name__}: {exc}"))
    return out


class EvaluationError(RuntimeError):
    """Some episodes failed; ``episodes`` holds those that finished, ``errors`` the failures."""

    def __init__(self, episodes: list[Episode], errors: list[str]):
        super().__init__(f"{len(errors)} episode(s) failed; first: {errors[0]}")
        self.episodes, self.errors = episodes, errors


def evaluate(scenario_file: str | Path, agent_spec: str = "mpc", solver: str | None = None,
             progress: bool = True, workers: int = 1, ray_address: str | None = None,
             use_ray: bool = False, chunk_size: int = 4,
             mpc_overrides: dict | None = None) -> list[Episode]:
    """Fly every scenario of a set; the episodes come back in the file's order whatever the
    distribution (serial, ``workers`` local processes, or Ray at ``ray_address``)."""
    base, scenarios, _ = load_scenarios(scenario_file)
    if not use_ray and workers == 1:
        make_agent_factory(agent_spec, solver, mpc_overrides)  # fail early on a bad spec
    items = list(enumerate(scenarios))
    chunks = [items[k:k + chunk_size] for k in range(0, len(items), chunk_size)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(items), desc="episodes", unit="ep")
    results: dict[int, Episode | str] = {}

    def collect(done: Iterable[tuple[int, Episode | str]]) -> None:
        for i, r in done:
            results[i] = r
            if bar is not None:
                bar.update(1)

    if use_ray:
        _run_ray(base, chunks, (agent_spec, solver, mpc_overrides), ray_address, collect)
    elif workers > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        ctx = mp.get_context("spawn")  # no forked numba/torch/OSQP state
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futs = [pool.submit(fly_chunk, base, c, agent_spec, solver, mpc_overrides)
                    for c in chunks]
            for fut in as_completed(futs):
                collect(fut.result())
    else:
        for c in chunks:
            collect(fly_chunk(base, c, agent_spec, solver, mpc_overrides))
    if bar is not None:
        bar.close()
    episodes = [r for i, r in sorted(results.items()) if isinstance(r, Episode)]
    errors = [r for i, r in sorted(results.items()) if isinstance(r, str)]
    if errors:
        raise EvaluationError(episodes, errors)
    return episodes


def init_ray(address: str | None) -> bool:
    """Start (no address) or join (``auto``, ``ray://host:10001``) Ray, with this repository on
    the workers' path; returns whether this call started it (and so must shut it down)."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError('--ray needs Ray: pip install -e ".[ray]"') from exc
    if ray.is_initialized():
        return False
    runtime_env = {"env_vars": {"PYTHONPATH": str(Path(__file__).resolve().parents[1])}}
    if address:
        ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
    else:
        ray.init(runtime_env=runtime_env, log_to_driver=False, include_dashboard=False)
    return True


def _run_ray(base: Path | None, chunks: list, agent: tuple, address: str | None,
             collect: Callable[[Iterable[tuple[int, Episode | str]]], None]) -> None:
    import ray

    started = init_ray(address)
    try:
        task = ray.remote(fly_chunk)
        pending = [task.remote(base, c, *agent) for c in chunks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            collect(ray.get(done[0]))
    finally:
        if started:
            ray.shutdown()
