"""Agent specs (``--agent``): parsed once into an :class:`AgentSpec`, made into an
:class:`AgentFactory` that builds the agent for each scenario's env.

Kinds: ``mpc`` (the MPC, with the scenario's ``mpc`` overrides); ``velocity`` (the
obstacle-blind baseline) or any name a package registers under the entry-point group
``wpmpc_gym.agents``; a trained run's folder (it holds ``run.yaml``, which names the algorithm:
PPO or SAC), also written ``ppo:<run folder or model zip>`` or ``sac:<...>`` (the run's
normalization and conventions come with it); or ``module:callable`` (called with the env, e.g.
``agents.baselines:make_velocity_agent``; it may declare the env conventions it needs,
``agents.protocol.declared_env_overrides``); or ``filtered:<any of these>``: that agent under
the predictive MPC's safety filter (``agents.SafetyFilter``; the scenario's ``mpc`` items and the
overrides configure the filter's constraint set; ``filtered[margin_m=0.02,fallback=nearest]:<agent>``
sets the filter's own parameters, ``agents.safety_filter.FilterConfig``).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

import wpmpc_gym  # noqa: F401  (registers the env)
from agents.protocol import declared_env_overrides
from wpmpc_gym.config import ConfigError

from .scenarios import Scenario, ScenarioSet, scenario_set

AGENT_KINDS = ("'mpc', 'velocity', a run folder (or 'ppo:'/'sac:' + run folder or model.zip), an agent "
               "name registered under the entry-point group 'wpmpc_gym.agents', 'module:callable', "
               "or 'filtered:' + any of these")
#: The prefix of an agent under the safety filter.
FILTERED_PREFIX = "filtered:"
LEARNED_PREFIXES = ("ppo:", "sac:")
#: Agents by name: the built-ins besides ``mpc``; packages outside this repository add theirs
#: under the entry-point group ENTRY_POINT_GROUP (``name = "module:callable"``, the callable
#: taking the env and returning an agent, ``agents.protocol.Agent``).
NAMED_AGENTS = {"velocity": "agents.baselines:make_velocity_agent"}
ENTRY_POINT_GROUP = "wpmpc_gym.agents"


def named_agent(name: str) -> str | None:
    """The ``module:callable`` an agent name stands for (built-in or entry point), or None."""
    if name in NAMED_AGENTS:
        return NAMED_AGENTS[name]
    from importlib.metadata import entry_points

    return next((ep.value for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == name), None)


@dataclass(frozen=True)
class AgentSpec:
    """An ``--agent`` value parsed once, at the command line's edge, and passed down as it is
    (to the runner, the workers, the caches): the kinds of the module docstring.

    ``kind``: ``"mpc"``, ``"learned"`` (``run``: the run folder or model zip; ``algorithm``: the
    one a ``ppo:``/``sac:`` prefix names, else None: the run's own), ``"callable"`` (``target``:
    its ``module:callable``, a registered name resolved), ``"filtered"`` (``inner``: the spec of
    the agent under the filter) or ``"unknown"`` (refused, with the reason, when its factory is
    made).
    """

    text: str
    kind: str
    run: str | None = None
    algorithm: str | None = None
    target: str | None = None
    inner: AgentSpec | None = None
    options: tuple[tuple[str, Any], ...] = ()  # a filter's FilterConfig items

    @classmethod
    def parse(cls, spec: str | AgentSpec) -> AgentSpec:
        """The spec of an ``--agent`` string (an AgentSpec is returned as given)."""
        if isinstance(spec, AgentSpec):
            return spec
        if not isinstance(spec, str):
            raise ConfigError(f"agent must be a string ({AGENT_KINDS}), got {type(spec).__name__}: {spec!r}")
        if spec == "mpc":
            return cls(spec, "mpc")
        if spec.startswith(FILTERED_PREFIX) or spec.startswith("filtered["):
            options, rest = _filter_options(spec)
            inner = cls.parse(rest)
            if inner.kind == "filtered":
                raise ConfigError(f"agent {spec!r}: a filtered agent inside a filter")
            return cls(spec, "filtered", inner=inner, options=options)
        for p in LEARNED_PREFIXES:
            if spec.startswith(p):
                return cls(spec, "learned", run=spec[len(p):], algorithm=p[:-1].upper())
        if ":" not in spec and (Path(spec) / "run.yaml").is_file():
            return cls(spec, "learned", run=spec)
        target = spec if ":" in spec else named_agent(spec)
        return cls(spec, "callable", target=target) if target else cls(spec, "unknown")

    def __str__(self) -> str:
        return self.text


class AgentFactory:
    """Builds the agent for one scenario's env; ``env_overrides`` are the env conventions the
    agent needs (a learned agent's observation and action kinds), applied on top of the scenario.
    """

    def __init__(self, build: Callable[[gym.Env, Scenario], Any], env_overrides: dict | None = None):
        self.build = build
        self.env_overrides = dict(env_overrides or {})

    def __call__(self, env: gym.Env, sc: Scenario) -> Any:
        return self.build(env, sc)


def make_agent_factory(agent: str | AgentSpec, solver: str | None = None,
                       mpc_overrides: dict | None = None) -> AgentFactory:
    """The factory of an agent spec (module docstring); ConfigError names a bad one.
    ``solver`` and ``mpc_overrides`` apply to the MPC on top of each scenario's ``mpc`` items."""
    parsed = AgentSpec.parse(agent)
    spec = parsed.text
    if parsed.kind == "filtered":
        return _filtered_factory(parsed, solver, mpc_overrides)
    if parsed.kind == "mpc":
        from agents.mpc import MPCAgent, MPCConfig

        extra = {**(mpc_overrides or {}), **({"solver": solver} if solver else {})}
        MPCConfig.from_dict(extra)  # refuse a bad override before flying anything
        return AgentFactory(lambda env, sc: MPCAgent.from_env(env, **{**sc.mpc, **extra}))
    if parsed.kind == "learned":
        from agents.learned import LearnedAgent

        assert parsed.run is not None
        learned = LearnedAgent.load(parsed.run)
        named = parsed.algorithm or learned.algorithm
        if named != learned.algorithm:
            raise ConfigError(f"agent {spec!r}: the run is a {learned.algorithm} run, not {named}")
        return AgentFactory(lambda env, sc: learned.for_env(env), learned.env_overrides)
    if parsed.kind == "callable":
        assert parsed.target is not None
        mod, fn = parsed.target.split(":", 1)
        try:
            f = getattr(importlib.import_module(mod), fn)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"agent {spec!r}: cannot import {fn!r} from {mod!r} ({exc})") from None
        except Exception as exc:  # the module itself fails on import
            raise ConfigError(f"agent {spec!r}: importing module {mod!r} raised "
                              f"{type(exc).__name__}: {exc}") from None
        if not callable(f):
            raise ConfigError(f"agent {spec!r}: {fn!r} in {mod!r} is not callable; an agent "
                              "factory takes the env and returns an object with predict()")

        def build(env: gym.Env, sc: Scenario) -> Any:
            try:
                agent = f(env)
            except TypeError as exc:
                raise ConfigError(f"agent {spec!r}: calling {fn}(env) failed ({exc}); an agent "
                                  "factory takes the env and returns an object with predict()") from exc
            if not callable(getattr(agent, "predict", None)):
                raise ConfigError(f"agent {spec!r}: {fn}(env) returned {type(agent).__name__}, "
                                  "which has no predict(observation, ...) method")
            return agent

        try:
            declared = declared_env_overrides(f, f"agent {spec!r}")
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
        return AgentFactory(build, declared)
    path = Path(spec)
    if path.is_dir():
        raise ConfigError(f"agent {spec!r}: the folder has no run.yaml, so it is not a run folder "
                          "(experiments.training.train writes one beside the model); give the model zip itself "
                          f"as ppo:{spec}/model.zip to load it without the run's conventions")
    if "/" in spec or os.sep in spec or spec.endswith(".zip"):
        raise ConfigError(f"agent {spec!r}: no such run folder or model file")
    raise ConfigError(f"unknown agent {spec!r}: use {AGENT_KINDS}")


def _filter_options(spec: str) -> tuple[tuple[tuple[str, Any], ...], str]:
    """(the FilterConfig items, the inner spec) of ``filtered:<inner>`` or
    ``filtered[key=value,...]:<inner>`` (values read as YAML scalars); ConfigError if malformed."""
    import yaml

    from agents.safety_filter import FilterConfig

    if spec.startswith(FILTERED_PREFIX):
        return (), spec[len(FILTERED_PREFIX):]
    close = spec.find("]:")
    if close < 0:
        raise ConfigError(f"agent {spec!r}: write filtered[key=value,...]:<agent>")
    items = []
    for part in filter(None, (p.strip() for p in spec[len("filtered["):close].split(","))):
        key, eq, value = part.partition("=")
        if not eq:
            raise ConfigError(f"agent {spec!r}: filter option {part!r} is not key=value")
        try:
            items.append((key.strip(), yaml.safe_load(value)))
        except yaml.YAMLError as exc:
            raise ConfigError(f"agent {spec!r}: filter option {part!r}: {exc}") from None
    FilterConfig.from_dict(dict(items))  # refuse bad options at parse time
    return tuple(items), spec[close + 2:]


def _filtered_factory(parsed: AgentSpec, solver: str | None, mpc_overrides: dict | None) -> AgentFactory:
    """The factory of ``filtered:<inner>``: the inner agent's, its actions through
    ``agents.SafetyFilter`` (an rl policy's env also carries the paper observation)."""
    from agents.mpc import MPCConfig
    from agents.safety_filter import SafetyFilter

    assert parsed.inner is not None
    extra = {**(mpc_overrides or {}), **({"solver": solver} if solver else {})}
    MPCConfig.from_dict({**extra, "avoidance": "predictive"})  # refuse a bad override early
    inner = parsed.inner
    if inner.kind == "learned":
        from agents.learned import LearnedAgent

        assert inner.run is not None
        learned = LearnedAgent.load(inner.run)
        if inner.algorithm and inner.algorithm != learned.algorithm:
            raise ConfigError(f"agent {parsed.text!r}: the run is a {learned.algorithm} run, not {inner.algorithm}")
        overrides = dict(learned.env_overrides)
        if learned.layout == "rl@3":  # the scenario's obstacle slots for the constraint set: the
            overrides.pop("observed_obstacles", None)  # policy reads rl@4's rl@3 prefix

        def learned_policy(env: gym.Env, sc: Scenario) -> Any:
            return learned.for_env(env, policy_part=True)

        policy: Callable[[gym.Env, Scenario], Any] = learned_policy
    else:
        base = make_agent_factory(inner, solver, mpc_overrides)
        overrides = dict(base.env_overrides)
        policy = base.build
    if overrides.get("observation", "paper") != "paper":
        overrides.update(SafetyFilter.APPENDED)

    def build(env: gym.Env, sc: Scenario) -> Any:
        return SafetyFilter.for_env(policy(env, sc), env, filter=dict(parsed.options), base_mpc=sc.mpc, **extra)

    return AgentFactory(build, overrides)


#: The factories built in this process (``cached_agent_factory``).
_WORKER_FACTORY: dict[tuple, AgentFactory] = {}


def cached_agent_factory(spec: str | AgentSpec, solver: str | None = None,
                         mpc_overrides: dict | None = None) -> AgentFactory:
    """``make_agent_factory``, built once per process for the same arguments (a learned model is
    loaded once: by the CLI's check, then reused by the episodes it flies)."""
    key = (AgentSpec.parse(spec), solver, repr(sorted((mpc_overrides or {}).items())))
    if key not in _WORKER_FACTORY:
        _WORKER_FACTORY[key] = make_agent_factory(key[0], solver, mpc_overrides)
    return _WORKER_FACTORY[key]


def check_agent(scenario_file: str | Path | ScenarioSet, factory: AgentFactory) -> None:
    """Build the agent once for the set's first scenario, so that a factory that fails or
    returns no predict() is refused before any episode flies (ConfigError)."""
    sset = scenario_set(scenario_file)
    base, scenarios = sset.base, sset.scenarios
    sc = scenarios[0]
    try:
        env = gym.make("WaypointQuad-v0", config=str(base) if base else None,
                       **{**sc.env, **factory.env_overrides}, vehicle=sc.vehicle)
    except ConfigError:
        return  # the scenario itself is bad: reported per episode with its name
    try:
        factory(env, sc)
    finally:
        env.close()
