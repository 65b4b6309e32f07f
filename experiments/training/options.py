"""The ``wpmpc`` section of a training file: the trainer's own options, beside the RL Zoo
section (``WaypointQuad-v0``) that RL Zoo reads itself.

Loaded like every other config section of the package (``wpmpc_gym.config.build_section``:
unknown keys refused, lists to tuples) into a frozen :class:`TrainingOptions`, validated once;
the trainer, the search and the CLI read its fields, never the raw mapping.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from wpmpc_gym.config import ConfigError, build_section, check_bool

from ..evaluation.seeds import overlap

#: Algorithms the trainer runs (``algorithm``).
ALGORITHMS = ("PPO", "SAC")
DEFAULT_VALIDATION_SEEDS = {"start": 200000, "count": 256}


def number(v: Any, name: str) -> float:
    """A real number from a YAML value (YAML 1.1 reads 1e-4 as a string: accepted here)."""
    if isinstance(v, bool):
        raise ConfigError(f"{name} must be a number, got {v!r}")
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {v!r}") from None


@dataclass(frozen=True)
class TrainingOptions:
    """The ``wpmpc`` section; defaults in brackets.

    algorithm ["PPO"]: PPO or SAC. curriculum [()]: stages ``{until_steps: n, mission_options:
    {...}, course_difficulty: tier}`` (either field or both). wall_clock_budget_min [60]: the
    run's budget. torch_threads [1];
    adapt_torch_threads [false]: cap them to the cores other processes leave free, per update.
    validation_seeds [{start: 200000, count: 256}]: the model-selection missions (kept off the
    evaluation ranges). eval_freq_steps [1e6], checkpoint_freq_steps [5e6]: env steps.
    tensorboard [false]. max_action_std [none]: PPO's state-independent std cap.
    privileged_critic [false]: PPO's critic sees f_d. pipelined [false]: PPO's rollouts in a
    worker process. replay_failures [none]: ``{probability: p, capacity: n}``.
    safety_filter [none]: PPO's actions through ``agents.SafetyFilter`` in the training env
    step, the applied action stored (``experiments.training.filtered``); a mapping of the
    filter's options (``FilterConfig``; ``{}`` for its defaults). filter_penalty [none]: with
    the filter, each step's reward less this weight times ||u_L - u||^2, the squared change the
    filter made to the policy's action (normalized action units, takeover steps included), so
    that the policy is charged for what the filter refuses. validate_filtered [false]: with the
    filter, validation (and so the choice of ``model.zip``) flies the policy under it.
    init_from [none]: a run folder (``model.zip``, ``vecnormalize.pkl``, ``run.yaml``): the new
    run starts from its policy and normalization statistics (fine-tuning), under this file's
    hyperparameters; its algorithm, network and observation layout must match.
    """

    algorithm: str = "PPO"
    curriculum: tuple = ()
    wall_clock_budget_min: float = 60.0
    torch_threads: float = 1
    adapt_torch_threads: bool = False
    validation_seeds: dict = field(default_factory=lambda: dict(DEFAULT_VALIDATION_SEEDS))
    eval_freq_steps: float = 1e6
    checkpoint_freq_steps: float = 5e6
    tensorboard: bool = False
    max_action_std: float | None = None
    privileged_critic: bool = False
    pipelined: bool = False
    replay_failures: dict | None = None
    safety_filter: dict | None = None
    filter_penalty: float | None = None
    validate_filtered: bool = False
    init_from: str | None = None

    @classmethod
    def from_dict(cls, d: Any, where: str) -> TrainingOptions:
        """The options of a ``wpmpc`` mapping, validated (ConfigError prefixed with ``where``)."""
        if not isinstance(d, dict):
            raise ConfigError(f"{where}: the 'wpmpc' section must be a mapping")
        try:
            opts = build_section(cls, d, "wpmpc")
            opts.validate()
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        return opts

    def replace(self, **changes: Any) -> TrainingOptions:
        """A copy with ``changes``, validated."""
        out = dataclasses.replace(self, **changes)
        out.validate()
        return out

    def as_dict(self) -> dict:
        """The options as plain YAML data (run.yaml's ``wpmpc``)."""
        d = dataclasses.asdict(self)
        d["curriculum"] = [dict(st) for st in self.curriculum]
        return d

    def validate(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(f"wpmpc.algorithm must be one of {list(ALGORITHMS)}, got {self.algorithm!r}")
        for k in ("wall_clock_budget_min", "eval_freq_steps", "checkpoint_freq_steps", "torch_threads"):
            if number(getattr(self, k), f"wpmpc.{k}") <= 0:
                raise ConfigError(f"wpmpc.{k} must be > 0, got {getattr(self, k)!r}")
        if self.max_action_std is not None:
            if number(self.max_action_std, "wpmpc.max_action_std") <= 0:
                raise ConfigError(f"wpmpc.max_action_std must be > 0, got {self.max_action_std!r}")
            if self.algorithm != "PPO":
                raise ConfigError("wpmpc.max_action_std applies to PPO's state-independent std only")
        for flag in ("adapt_torch_threads", "tensorboard", "privileged_critic", "pipelined"):
            check_bool(getattr(self, flag), f"wpmpc.{flag}")
        if self.privileged_critic and self.algorithm != "PPO":
            raise ConfigError("wpmpc.privileged_critic is built for PPO's actor-critic only")
        if self.pipelined and self.algorithm != "PPO":
            raise ConfigError(f"wpmpc.pipelined overlaps PPO's rollouts with its updates; it does not "
                              f"apply to {self.algorithm}")
        if self.replay_failures is not None:
            self._check_replay(self.replay_failures)
        if self.safety_filter is not None:
            from agents.safety_filter import FilterConfig

            FilterConfig.from_dict(self.safety_filter)
            if self.algorithm != "PPO" or self.pipelined:
                raise ConfigError("wpmpc.safety_filter stores the applied action in PPO's rollout: "
                                  "PPO, not pipelined, only")
        if self.filter_penalty is not None:
            if self.safety_filter is None:
                raise ConfigError("wpmpc.filter_penalty charges the safety filter's changes: it needs "
                                  "wpmpc.safety_filter")
            if not number(self.filter_penalty, "wpmpc.filter_penalty") >= 0:
                raise ConfigError(f"wpmpc.filter_penalty must be >= 0, got {self.filter_penalty!r}")
        check_bool(self.validate_filtered, "wpmpc.validate_filtered")
        if self.validate_filtered and self.safety_filter is None:
            raise ConfigError("wpmpc.validate_filtered flies validation under the safety filter: it "
                              "needs wpmpc.safety_filter")
        if self.init_from is not None and (not isinstance(self.init_from, str) or not self.init_from):
            raise ConfigError(f"wpmpc.init_from must be a run folder (a path), got {self.init_from!r}")
        start, count = self.validation_range()
        hit = overlap(start, count)
        if hit:
            raise ConfigError(f"wpmpc.validation_seeds {start}-{start + count - 1} overlap the "
                              f"evaluation range {hit}: model selection would see test missions")
        for n, st in enumerate(self.curriculum):
            if (not isinstance(st, dict) or "until_steps" not in st or len(st) < 2
                    or not set(st) <= {"until_steps", "mission_options", "course_difficulty"}):
                raise ConfigError(f"wpmpc.curriculum[{n}] must be {{until_steps: n, "
                                  f"mission_options: {{...}} and/or course_difficulty: tier}}, "
                                  f"got {st!r}")
            number(st["until_steps"], f"wpmpc.curriculum[{n}].until_steps")

    @staticmethod
    def _check_replay(rf: Any) -> None:
        if not isinstance(rf, dict) or not set(rf) <= {"probability", "capacity"} or "probability" not in rf:
            raise ConfigError(f"wpmpc.replay_failures must be {{probability: p, capacity: n}} "
                              f"(capacity optional), got {rf!r}")
        p_replay = number(rf["probability"], "wpmpc.replay_failures.probability")
        if not 0.0 <= p_replay < 1.0:
            raise ConfigError(f"wpmpc.replay_failures.probability must be in [0, 1), got {p_replay}")
        cap = rf.get("capacity", 1)
        if isinstance(cap, bool) or not isinstance(cap, int) or cap < 1:
            raise ConfigError(f"wpmpc.replay_failures.capacity must be an int >= 1, got {cap!r}")

    def validation_range(self) -> tuple[int, int]:
        """(first seed, count) of the validation missions, checked."""
        spec = self.validation_seeds
        if isinstance(spec, dict) and set(spec) == {"start", "count"}:
            a, n = spec["start"], spec["count"]
            if all(isinstance(x, int) and not isinstance(x, bool) for x in (a, n)) and a >= 0 and n >= 1:
                return a, n
        raise ConfigError(f"wpmpc.validation_seeds must be {{start: int >= 0, count: int >= 1}}, got {spec!r}")
