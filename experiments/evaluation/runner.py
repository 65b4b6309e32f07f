"""Fly agents over scenarios: one episode, or a whole scenario set serially, on local worker
processes or on Ray, with identical results (each episode depends only on its scenario and seed).

Two paths fly the same episodes: ``fly`` builds one single env per episode; ``fly_batch`` (the
default) flies a chunk of missions at once in one batched env (``gym.make_vec``, the shared
simulation core), each vehicle its own mission through ``reset(options={"env_options": ...})``,
a finished vehicle's slot refilled with the chunk's next mission, and calls the agent once per
step on the whole batch. Scenarios are batched together only when everything but their mission
(``wpmpc_gym.env.MISSION_KEYS``) is equal: vehicle, boxes, rates, MPC settings. Per episode the
two paths give the same metrics (tests/test_batched_eval.py), compute times aside.

Agent specs (``--agent``) and their factories: ``agent_spec.py``.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import wpmpc_gym  # noqa: F401  (registers the env)
from agents.protocol import decision, diagnostics
from agents.protocol import reset as reset_agent
from wpmpc_gym.config import ConfigError, canonical_fields
from wpmpc_gym.env import MISSION_KEYS
from wpmpc_gym.info import INFO_KEYS

from .agent_spec import AgentFactory, AgentSpec, cached_agent_factory
from .metrics import columns, entry_decision, episode_metrics, first_sight
from .scenarios import Scenario, ScenarioSet, scenario_set


@dataclass
class Episode:
    scenario: Scenario
    metrics: dict
    path: np.ndarray  # (k+1, 3) positions at the control instants, m
    inside: np.ndarray  # (k,) bool, step k -> k+1 had a physics step inside the obstacle
    mission: Any  # its waypoints are the reference polyline
    config: Any = None  # the episode's EnvConfig
    #: (k,) bool, the steps the agent's decision marked ``intervened`` (a safety filter's
    #: changed actions), or None for agents that mark none
    marked: np.ndarray | None = None


def run_episode(env: gym.Env, agent: Any, seed: int = 0) -> dict:
    """One episode: infos, predict() times, positions and velocities at the control instants and,
    for agents that report one (``agents.protocol.decision``), their decision per step."""
    obs, info0 = env.reset(seed=seed)
    reset_agent(agent)
    infos, times, decisions = [], [], []
    path, vel = [info0["position"].copy()], [info0["velocity"].copy()]
    start = True
    while True:
        t0 = time.perf_counter()
        action, _ = agent.predict(obs, episode_start=np.array([start]), deterministic=True)
        times.append(time.perf_counter() - t0)
        decisions.append(decision(agent, 0))
        start = False
        obs, _, term, trunc, info = env.step(action)
        infos.append(info)
        path.append(info["position"].copy())
        vel.append(info["velocity"].copy())
        if term or trunc:
            return {"infos": infos, "times": times, "path": np.array(path),
                    "velocity": np.array(vel), "decisions": decisions}


def _episode(sc: Scenario, run: dict, mission: Any, cfg: Any, counters: dict | None) -> Episode:
    """The Episode of one flown run (``run_episode``'s dict): metrics, path, collisions."""
    faces = [d["face"] if d else -1 for d in run["decisions"]]
    observed = None
    if len(mission.obstacles) > 1:  # the decision at step k saw the nearest obstacle after step k - 1
        start = int(np.argmin([o.distance(run["path"][0]) for o in mission.obstacles]))
        observed = np.r_[start, columns(run["infos"])["nearest_obstacle"][:-1]]
    sight = first_sight(run["path"], run["velocity"], faces, mission,
                        np.array(cfg.thrust_min_n), np.array(cfg.thrust_max_n),
                        cfg.vehicle.mass_kg, cfg.vehicle.gravity_m_s2, observed)
    sight.update(entry_decision(run["infos"], run["decisions"], run["velocity"]))
    m = episode_metrics(run["infos"], mission, cfg.physics_rate_hz, cfg.hold_radius_m,
                        run["times"], counters, sight, run["path"])
    inside = columns(run["infos"])["inside_obstacle_steps"] > 0
    marked = None
    if any(d is not None and "intervened" in d for d in run["decisions"]):
        marked = np.array([bool(d.get("intervened")) if d else False for d in run["decisions"]])
    return Episode(sc, m, run["path"], inside, mission, cfg, marked)


def fly(base: Path | None, sc: Scenario, factory: AgentFactory, render_mode: str | None = None,
        wrap: Callable[[gym.Env], gym.Env] | None = None) -> Episode:
    """Build the scenario's env and agent, fly one episode, compute its metrics. ``wrap``
    (e.g. a recorder, with ``render_mode``) wraps the env the episode is flown through."""
    env = gym.make("WaypointQuad-v0", render_mode=render_mode, config=str(base) if base else None,
                   **{**sc.env, **factory.env_overrides}, vehicle=sc.vehicle)
    agent = factory(env, sc)
    run = run_episode(wrap(env) if wrap else env, agent, seed=sc.seed)
    u: Any = env.unwrapped
    counters = diagnostics(agent, 0)
    ep = _episode(sc, run, u.mission, u.config, counters)
    env.close()
    return ep


def batch_key(sc: Scenario) -> str:
    """Scenarios with the same key can fly in one batched env: equal but for their mission."""
    env = canonical_fields(sc.env)
    shared = sorted((k, repr(v)) for k, v in env.items() if k not in MISSION_KEYS)
    return repr((shared, sorted((k, repr(v)) for k, v in sc.vehicle.items()),
                 sorted((k, repr(v)) for k, v in sc.mpc.items())))


def _mission_options(sc: Scenario) -> dict:
    return {k: v for k, v in canonical_fields(sc.env).items() if k in MISSION_KEYS}


def fly_batch(base: Path | None, items: list[tuple[int, Scenario]], factory: AgentFactory,
              width: int = 16) -> list[tuple[int, Episode | str]]:
    """Fly (index, scenario) items that share a ``batch_key`` in one batched env of at most
    ``width`` vehicles; the agent is called once per step on the batch. A mission that cannot
    start (a bad config) becomes an error string naming its scenario and seed; the others fly.
    A failure while stepping fails the missions then in flight, and the rest go on afresh."""
    if not items:
        return []
    first = items[0][1]
    shared = {k: v for k, v in canonical_fields(first.env).items() if k not in MISSION_KEYS}
    queue = list(items)
    out: list[tuple[int, Episode | str]] = []
    while queue:
        n = min(width, len(queue))
        # the batched env and its agent are kept for the next chunk of the same kind in this
        # process (a worker's or a Ray task's): every slot starts by a reset of its env and of the
        # agent's memory, as when a slot is refilled within a chunk, so results do not change
        key = (str(base), repr(sorted(shared.items())), repr(first.vehicle), repr(sorted(first.mpc.items())), n)
        cached = _BATCH_CACHE.get(key)
        if cached is not None and cached[2] is not factory:  # the same factory object, not its id:
            cached = None  # an id can be reused once the old factory is gone
        if cached is None:
            _drop_batch_cache()
            try:
                venv = gym.make_vec("WaypointQuad-v0", num_envs=n, vectorization_mode="vector_entry_point",
                                    config=str(base) if base else None,
                                    **{**shared, **factory.env_overrides}, vehicle=first.vehicle)
                agent = factory(venv, first)  # type: ignore[arg-type]  # factories take vector envs too
            except Exception:  # fly each mission alone: the failing ones are named, the rest kept
                return out + [fly_one(base, it, factory) for it in queue]
            _BATCH_CACHE[key] = (venv, agent, factory)
        else:
            venv, agent, _ = cached
        try:
            done, failed = _fly_slots(venv, agent, queue, n)
        except Interrupted as exc:
            _drop_batch_cache()  # mid-episode: never reused
            raise Interrupted(out + exc.done) from None
        if failed:
            _drop_batch_cache()  # a step raised: the env is mid-episode; build afresh
        out += done
        # a step of the batch failed: the missions then in flight fly again, each alone, so
        # that the failure is pinned on its own mission; the queue goes on in a fresh batch
        out += [fly_one(base, it, factory) for it in failed]
    return out


#: This process's batched env, agent and agent factory of the last chunk flown (``fly_batch``).
_BATCH_CACHE: dict[tuple, tuple[Any, Any, AgentFactory]] = {}


def _drop_batch_cache() -> None:
    for venv, _, _ in _BATCH_CACHE.values():
        venv.close()
    _BATCH_CACHE.clear()


def failure(sc: Scenario, exc: BaseException | None) -> str:
    """The error string of a failed episode: its scenario, seed, exception and where it was
    raised (the innermost frame of its traceback, which survives the trip back from a worker)."""
    import traceback

    where = ""
    if exc is not None and exc.__traceback__ is not None:
        f = traceback.extract_tb(exc.__traceback__)[-1]
        where = f" [raised at {Path(f.filename).name}:{f.lineno} in {f.name}]"
    return f"scenario {sc.name!r} (seed {sc.seed}): {type(exc).__name__}: {exc}{where}"


def fly_one(base: Path | None, item: tuple[int, Scenario], factory: AgentFactory
            ) -> tuple[int, Episode | str]:
    """``fly`` for one (index, scenario); a failure becomes the error string."""
    k, sc = item
    try:
        return k, fly(base, sc, factory)
    except Exception as exc:
        return k, failure(sc, exc)


class _Slots:
    """n slots of a batched env flying a queue of missions, with per-slot column buffers.

    Each step's info is written into the buffers (one vectorized copy per key for the whole
    batch); an episode's columns are sliced out when it ends and its metrics computed from them.
    """

    def __init__(self, venv: Any, agent: Any, queue: list[tuple[int, Scenario]], n: int):
        self.venv, self.agent, self.queue, self.n = venv, agent, queue, n
        self.cfg = venv.unwrapped.config if hasattr(venv, "unwrapped") else venv.config
        self.missions = getattr(venv, "unwrapped", venv)
        max_steps = int(round(self.cfg.time_limit_s / self.cfg.control_period_s))
        self.max_steps = max_steps
        self.out: list[tuple[int, Episode | str]] = []  # finished episodes or start errors
        self.slot: list[tuple[int, Scenario] | None] = [None] * n
        self.decisions: list[list[dict | None]] = [[] for _ in range(n)]
        self.step = np.zeros(n, dtype=np.int64)  # steps flown in each slot's episode
        self.start = np.zeros(n, dtype=bool)
        self.cols: dict[str, np.ndarray] = {}  # key -> (n, max_steps, ...) per-slot columns
        self.times = np.zeros((n, max_steps))
        self.path = np.zeros((n, max_steps + 1, 3))  # positions at the control instants, reset included
        self.vel = np.zeros((n, max_steps + 1, 3))
        decide = getattr(agent, "decision", None)  # agents.protocol: optional, looked up once
        self.decide = decide if callable(decide) else None
        self.obs: Any = None

    def start_slots(self, slots: list[int]) -> None:
        """Start the queue's next missions in the given slots, in one reset when all start
        (a mission that cannot start is reported and its slot tries the next one)."""
        pending = list(slots)
        while pending and self.queue:
            take = [(i, self.queue.pop(0)) for i in pending[:len(self.queue)]]
            mask = np.zeros(self.n, dtype=bool)
            seeds: list[int | None] = [None] * self.n
            per_env: list[dict | None] = [None] * self.n
            for i, (_, sc) in take:
                mask[i] = True
                seeds[i] = sc.seed
                per_env[i] = _mission_options(sc)
            try:
                self.obs, info0 = self.venv.reset(seed=seeds, options={"reset_mask": mask, "env_options": per_env})
            except Exception:
                if len(take) == 1:
                    (i, (k, sc)), = take
                    self.out.append((k, failure(sc, sys.exc_info()[1])))
                    continue
                for it in reversed(take):  # find the bad one: start them one by one
                    self.queue.insert(0, it[1])
                for i in pending:
                    self.start_slots([i])
                return
            for i, (k, sc) in take:
                self.slot[i] = (k, sc)
                self.decisions[i] = []
                self.step[i] = 0
                self.path[i, 0] = info0["position"][i]
                self.vel[i, 0] = info0["velocity"][i]
                self.start[i] = True
            pending = pending[len(take):]
        for i in pending:
            self.slot[i] = None

    def record(self, idx: np.ndarray, info: dict, dt: float, row_t: Any) -> None:
        """Write one step's info of the active slots ``idx`` into the buffers; ``dt`` the batch's
        predict() time, ``row_t`` the agent's per-row times if it reports them."""
        at = self.step[idx]
        if not self.cols:
            self.cols = {key: np.zeros((self.n, self.max_steps) + np.shape(info[key][0]),
                                       dtype=np.asarray(info[key]).dtype) for key in INFO_KEYS}
        for key in INFO_KEYS:
            self.cols[key][idx, at] = info[key][idx]
        per_row = row_t is not None and len(row_t) == self.n
        self.times[idx, at] = row_t[idx] if per_row and row_t is not None else dt / len(idx)
        self.path[idx, at + 1] = info["position"][idx]
        self.vel[idx, at + 1] = info["velocity"][idx]
        self.step[idx] += 1

    def finish(self, i: int) -> None:
        """Slot i's episode ended: slice its columns out into an Episode."""
        k, sc = self.slot[i]  # type: ignore[misc]
        m = int(self.step[i])
        run = {"infos": {key: self.cols[key][i, :m].copy() for key in INFO_KEYS},
               "times": self.times[i, :m].copy(), "decisions": self.decisions[i],
               "path": self.path[i, :m + 1].copy(), "velocity": self.vel[i, :m + 1].copy()}
        counters = diagnostics(self.agent, i)
        self.out.append((k, _episode(sc, run, self.missions.missions[i], self.cfg, counters)))

    def in_flight(self) -> list[tuple[int, Scenario]]:
        return [s for s in self.slot if s is not None]


def _fly_slots(venv: Any, agent: Any, queue: list[tuple[int, Scenario]], n: int
               ) -> tuple[list[tuple[int, Episode | str]], list[tuple[int, Scenario]]]:
    """Keep n slots busy with the queue's missions until it is empty (consumes ``queue``).

    Returns (finished episodes or start errors, the missions in flight when a step raised)."""
    s = _Slots(venv, agent, queue, n)
    try:  # Ctrl-C anywhere in the loop: the finished episodes are kept, those in flight dropped
        s.start_slots(list(range(n)))
        while s.in_flight():
            active = np.array([sl is not None for sl in s.slot])
            try:
                t0 = time.perf_counter()
                actions, _ = agent.predict(s.obs, episode_start=s.start.copy(), deterministic=True)
                dt = time.perf_counter() - t0
                row_t = getattr(agent, "last_row_times_s", None)
                s.start[:] = False
                actions = np.asarray(actions)
                # idle slots fly on with whatever the agent said for them (their results are ignored)
                s.obs, _, term, trunc, info = venv.step(actions)
            except Exception:
                return s.out, s.in_flight()  # the caller retries them alone
            idx = np.nonzero(active)[0]
            s.record(idx, info, dt, row_t)
            ended = []
            for i in idx.tolist():
                s.decisions[i].append(s.decide(int(i)) if s.decide is not None else None)
                if term[i] or trunc[i]:
                    s.finish(i)
                    ended.append(i)
            if ended:
                s.start_slots(ended)
    except KeyboardInterrupt:
        raise Interrupted(s.out) from None
    return s.out, []


# ------------------------------------------------------------------ distributing episodes

def fly_chunk(base: Path | None, items: list[tuple[int, Scenario]], agent_spec: AgentSpec,
              solver: str | None, mpc_overrides: dict | None = None,
              batch: int = 1, physics_threads: int | None = None) -> list[tuple[int, Episode | str]]:
    """Worker task: fly a chunk of (index, scenario), ``batch`` > 1 vehicles at a time in one
    batched env (``fly_batch``, per group of equal ``batch_key``) or one single env per episode;
    a failure becomes an error string naming the scenario and seed, so the driver keeps every
    episode that did finish. ``physics_threads``: numba threads of the batched physics in this
    process (worker processes share the cores: 1 each, so they do not oversubscribe them)."""
    if physics_threads is not None:
        import numba

        numba.set_num_threads(max(1, min(int(physics_threads), getattr(numba.config, "NUMBA_NUM_THREADS", 1))))
    if agent_spec.kind == "learned":
        import torch

        torch.set_num_threads(1)  # one small forward pass per step: threads only contend
    factory = cached_agent_factory(agent_spec, solver, mpc_overrides)
    out: list[tuple[int, Episode | str]] = []
    try:
        if batch > 1:
            for group in group_items(items).values():
                out += fly_batch(base, group, factory, batch)
            return out
        for it in items:
            out.append(fly_one(base, it, factory))
        return out
    except Interrupted as exc:
        raise Interrupted(out + exc.done) from None
    except KeyboardInterrupt:
        raise Interrupted(out) from None


class Interrupted(KeyboardInterrupt):
    """Ctrl-C while flying: ``done`` holds the (index, episode or error) items finished before it."""

    def __init__(self, done: list[tuple[int, Episode | str]]):
        super().__init__(done)  # the args: a worker's Interrupted pickles back to the driver whole
        self.done = done

    def __str__(self) -> str:
        return f"interrupted after {len(self.done)} missions"


class EvaluationInterrupted(KeyboardInterrupt):
    """Ctrl-C during ``evaluate``: ``episodes`` are the missions complete before it (file order),
    ``errors`` the failures among them, ``total`` the set's size. Nothing in flight is kept."""

    def __init__(self, episodes: list[Episode], errors: list[str], total: int):
        super().__init__(f"interrupted after {len(episodes) + len(errors)} of {total} missions")
        self.episodes, self.errors, self.total = episodes, errors, total


def _ignore_sigint() -> None:
    """Worker processes leave Ctrl-C to the driver, which stops them (``evaluate``)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


class EvaluationError(RuntimeError):
    """Some episodes failed; ``episodes`` holds those that finished, ``errors`` the failures,
    ``failed`` (scenario labels, error) for each failure."""

    def __init__(self, episodes: list[Episode], errors: list[str],
                 failed: list[tuple[dict, str]] | None = None):
        super().__init__(f"{len(errors)} episode(s) failed; first: {errors[0]}")
        self.episodes, self.errors = episodes, errors
        self.failed = failed or [({}, e) for e in errors]


def group_items(items: list[tuple[int, Scenario]]) -> dict[str, list[tuple[int, Scenario]]]:
    """The items grouped by ``batch_key``, each group in the items' order."""
    groups: dict[str, list[tuple[int, Scenario]]] = {}
    for it in items:
        groups.setdefault(batch_key(it[1]), []).append(it)
    return groups


#: Vehicles per batched env in an evaluation (the batched path's defaults): the MPC's compute
#: is per vehicle, so 16 suffice; a learned policy's forward pass amortizes over many more.
BATCH = 16
BATCH_LEARNED = 128


def default_batch(agent_spec: str | AgentSpec) -> int:
    return BATCH_LEARNED if AgentSpec.parse(agent_spec).kind == "learned" else BATCH


def evaluate(scenario_file: str | Path | ScenarioSet, agent_spec: str | AgentSpec = "mpc", solver: str | None = None,
             progress: bool = True, workers: int = 1, ray_address: str | None = None,
             use_ray: bool = False, chunk_size: int | None = None,
             mpc_overrides: dict | None = None, batch: int | None = None) -> list[Episode]:
    """Fly every scenario of a set; the episodes come back in the file's order whatever the
    distribution (serial, ``workers`` local processes, or Ray at ``ray_address``).

    ``batch``: vehicles per batched env (1: one single env per episode, the per-episode path;
    None: ``default_batch``, 16 for the MPC and baselines, 128 for a learned policy).
    ``chunk_size``: missions per task (default: 4 per episode; batched, 4 batches' worth when
    distributed, a whole group when serial), each task flying its chunk ``batch`` at a time."""
    sset = scenario_set(scenario_file)  # parsed once (a ScenarioSet is used as given)
    agent_spec = AgentSpec.parse(agent_spec)  # likewise
    base, scenarios = sset.base, sset.scenarios
    if not use_ray and workers == 1:
        cached_agent_factory(agent_spec, solver, mpc_overrides)  # fail early on a bad spec
    items = list(enumerate(scenarios))
    batch = default_batch(agent_spec) if batch is None else batch
    if batch <= 1:
        cs = chunk_size or 4
        chunks = [items[k:k + cs] for k in range(0, len(items), cs)]
    else:
        chunks = []
        for group in group_items(items).values():
            cs = chunk_size or (4 * batch if (use_ray or workers > 1) else len(group))
            chunks += [group[k:k + cs] for k in range(0, len(group), cs)]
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

    try:
        if use_ray:
            _run_ray(base, chunks, (agent_spec, solver, mpc_overrides, batch), ray_address, collect)
        elif workers > 1:
            _run_workers(base, chunks, (agent_spec, solver, mpc_overrides, batch), workers, collect)
        else:
            for c in chunks:
                collect(fly_chunk(base, c, agent_spec, solver, mpc_overrides, batch))
    except KeyboardInterrupt as exc:  # Ctrl-C: what was complete comes back, marked partial
        if isinstance(exc, Interrupted):
            collect(exc.done)
        if bar is not None:
            bar.close()
        raise EvaluationInterrupted(*_split(results), len(items)) from None
    if bar is not None:
        bar.close()
    episodes, errors = _split(results)
    if errors:
        failed = [(dict(scenarios[i].labels), r) for i, r in sorted(results.items())
                  if isinstance(r, str)]
        raise EvaluationError(episodes, errors, failed)
    return episodes


def _split(results: dict[int, Episode | str]) -> tuple[list[Episode], list[str]]:
    """The finished episodes and the failures' error strings, each in the file's order."""
    done = [r for _, r in sorted(results.items())]
    return [r for r in done if isinstance(r, Episode)], [r for r in done if isinstance(r, str)]


def _run_workers(base: Path | None, chunks: list, agent: tuple, workers: int,
                 collect: Callable[[Iterable[tuple[int, Episode | str]]], None]) -> None:
    """The chunks on ``workers`` spawned processes; on Ctrl-C (the driver's: workers ignore it)
    the pending chunks are cancelled and the workers stopped at once, not waited for."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    ctx = mp.get_context("spawn")  # no forked numba/torch/OSQP state
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_ignore_sigint)
    threads = max(1, (os.cpu_count() or 1) // workers)
    try:
        spec, solver, mpc_overrides, batch = agent
        futs = [pool.submit(fly_chunk, base, c, spec, solver, mpc_overrides, batch, threads) for c in chunks]
        for fut in as_completed(futs):
            collect(fut.result())
    except BaseException:
        procs = list(getattr(pool, "_processes", {}).values())  # the pool has no public stop
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        # the chunks still queued for the dead workers: the pool's feeder thread can block for
        # ever writing them into a full pipe nobody reads, its manager thread joining it, and
        # the interpreter's exit joining that (the evaluation written, the process never ended:
        # once in CI). Closing the read end makes those writes fail at once, as CPython does
        # for a broken pool (gh-94777), not for a shut-down one
        queue = getattr(pool, "_call_queue", None)
        if queue is not None:
            queue._reader.close()
        for p in procs:  # a worker that outlives SIGTERM would hold the exit's join of children
            p.join(2)
            if p.is_alive():
                p.kill()
                p.join(1)
        raise
    pool.shutdown(wait=True)


def init_ray(address: str | None) -> bool:
    """Start (no address) or join (``auto``, ``ray://host:10001``) Ray, with this repository on
    the workers' path; returns whether this call started it (and so must shut it down)."""
    try:
        import ray
    except ImportError as exc:
        raise ConfigError('--ray needs Ray: pip install -e ".[ray]"') from exc
    if ray.is_initialized():
        return False
    root = str(Path(__file__).resolve().parents[2])
    if address:
        ray.init(address=address, runtime_env={"env_vars": {"PYTHONPATH": root}}, log_to_driver=False)
    else:
        # a local instance's workers inherit this process's environment: the repository on their
        # path without a runtime environment (which Ray sets up per job, on the critical path)
        paths = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
        os.environ["PYTHONPATH"] = os.pathsep.join([root, *[p for p in paths if p != root]])
        ray.init(log_to_driver=False, include_dashboard=False)
    return True


def _run_ray(base: Path | None, chunks: list, agent: tuple, address: str | None,
             collect: Callable[[Iterable[tuple[int, Episode | str]]], None]) -> None:
    started = init_ray(address)  # first: without Ray installed, its one-line install message
    import ray

    try:
        task = ray.remote(fly_chunk)
        pending = [task.remote(base, c, *agent, 1) for c in chunks]  # one CPU per task: one thread
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                collect(ray.get(done[0]))
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            raise
    finally:
        if started:
            ray.shutdown()
