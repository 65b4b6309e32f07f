"""A trained Stable-Baselines3 policy as an agent: the model with the observation normalization
and the env conventions it was trained with.

A run folder (written by ``experiments.training.train``) holds ``model.zip`` (the SB3 model kept on
validation), ``vecnormalize.pkl`` (SB3
``VecNormalize`` statistics) and ``run.yaml``: the algorithm (``algorithm: PPO`` or ``SAC``), the
env overrides the policy needs (e.g. ``observation: rl``, ``normalize_actions: true``), the
observation layout it was trained on (``observation_layout: rl@3``) and how it was trained.
``LearnedAgent.load(path)`` takes the folder or the model zip inside it, and reads the algorithm
from the run; ``for_env`` refuses an env whose conventions or observation layout differ. An rl run
that records no ``observation_layout`` (wpmpc-gym <= 0.3, layout rl@1) is refused at load.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from wpmpc_gym.config import ConfigError

from .envinfo import env_config_of
from .protocol import CONVENTION_KEYS  # the env fields a run may fix (its conventions)

#: SB3 algorithms a run may name (``run.yaml``'s ``algorithm``, its first word).
ALGORITHMS = ("PPO", "SAC")
#: Model file name of a run folder.
MODEL_FILE = "model.zip"


#: run.yaml's key of the files' fingerprints (``wpmpc_gym.files.file_digest``), by file name
FINGERPRINTS = "files"


def norm_file(model_path: Path) -> Path:
    """The normalization statistics of a model file: model.zip -> vecnormalize.pkl;
    <prefix>_model.zip -> <prefix>_vecnormalize.pkl."""
    name = model_path.name
    prefix = name[: -len("_model.zip")] if name.endswith("_model.zip") else ""
    return model_path.parent / (f"{prefix}_vecnormalize.pkl" if prefix else "vecnormalize.pkl")


def check_fingerprints(meta: dict, meta_path: Path, files: list[Path]) -> None:
    """Every existing file of ``files`` matches the fingerprint ``meta`` (a run.yaml) records
    for it, before it is read (a pickle runs code as it loads); ConfigError names the file."""
    from wpmpc_gym.files import file_digest

    prints = meta.get(FINGERPRINTS)
    if not isinstance(prints, dict):
        raise ConfigError(f"learned agent: {str(meta_path)!r} records no fingerprints of the run's files "
                          f"(its '{FINGERPRINTS}' mapping), so they cannot be trusted; if they are this run's, "
                          f"record them with: python -m experiments.fingerprint {str(meta_path.parent)!r}")
    for f in files:
        if not f.is_file():
            continue
        want = prints.get(f.name)
        if want is None:
            raise ConfigError(f"learned agent: {str(meta_path)!r} records no fingerprint of {f.name!r}; "
                              "the file is not this run's")
        if file_digest(f) != want:
            raise ConfigError(f"learned agent: {str(f)!r} does not match the fingerprint in "
                              f"{str(meta_path)!r}: the file was changed or comes from another run")


def gym_box_head(space: Any, k: int) -> Any:
    """The first k entries of a 1-D Box space (its shape is what ``for_env`` compares)."""
    import gymnasium as gym

    return gym.spaces.Box(space.low[:k], space.high[:k], dtype=space.dtype)


def run_algorithm(meta: dict) -> str:
    """The SB3 algorithm a run's metadata names ("PPO (stable-baselines3)" -> "PPO"); PPO when absent."""
    name = str(meta.get("algorithm", "PPO")).split()[0].upper()
    if name not in ALGORITHMS:
        raise ConfigError(f"learned agent: run algorithm {meta.get('algorithm')!r} is not one of {list(ALGORITHMS)}")
    return name


def run_layout(meta: dict, meta_path: Path | str = "run.yaml") -> str | None:
    """The observation layout a run records (None for runs on the paper observation that record
    none); an rl run that records none was trained on rl@1 (wpmpc-gym <= 0.3): refused."""
    if "observation_layout" in meta:
        return str(meta["observation_layout"])
    if (meta.get("env") or {}).get("observation") == "rl":
        raise ConfigError(f"learned agent: {str(meta_path)!r} records no observation_layout: a run of "
                          "wpmpc-gym <= 0.3, trained on the layout rl@1, which no env offers any more "
                          "(retrain it)")
    return None


#: The policy is evaluated on a multiple of this many rows (``LearnedAgent.predict``).
ROWS = 16


class _NoOptimizer:
    """Stands in for the policy's optimizer when a model is loaded for evaluation only: SB3
    builds one and restores its state; neither is used to act."""

    def __init__(self, params: Any, lr: float = 0.0, **kwargs: Any):
        self.param_groups: list = []

    def load_state_dict(self, state: Any, *args: Any, **kwargs: Any) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def zero_grad(self, set_to_none: bool = True) -> None:
        pass


def _no_optimizer(model_path: Path) -> dict:
    """``custom_objects`` for ``load``: the saved policy kwargs with the optimizer replaced."""
    import json
    import zipfile

    try:
        with zipfile.ZipFile(model_path) as z:
            data = json.loads(z.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return {}  # load() reports the file's problem itself
    kwargs = data.get("policy_kwargs")
    if not isinstance(kwargs, dict):
        return {}
    from stable_baselines3.common.save_util import json_to_data

    try:
        restored = json_to_data(json.dumps({"policy_kwargs": kwargs}))["policy_kwargs"]
    except Exception:  # an entry SB3 cannot restore: load() as it is
        return {}
    return {"policy_kwargs": {**restored, "optimizer_class": _NoOptimizer}}


class LearnedAgent:
    """SB3 ``predict()`` with the run's observation normalization applied first.

    Args: model (an SB3 algorithm), obs_rms (mean/var arrays of VecNormalize or None), clip_obs,
    epsilon (as VecNormalize), env_overrides (the conventions the env must use).
    """

    def __init__(self, model: Any, obs_mean: np.ndarray | None, obs_var: np.ndarray | None,
                 clip_obs: float, epsilon: float, env_overrides: dict,
                 layout: str | None = None, algorithm: str = "PPO"):
        self.model = model
        self.layout, self.algorithm = layout, algorithm
        self.obs_mean, self.obs_var = obs_mean, obs_var
        self.clip_obs, self.epsilon = clip_obs, epsilon
        self.env_overrides = dict(env_overrides)
        #: observation entries the model has that an env does not: a privileged critic's f_d
        #: (experiments.training.policies.PrivilegedCriticPolicy), which its actor never reads; filled with 0
        self.privileged_dim = int(getattr(getattr(model, "policy", None), "privileged_dim", 0))

    @classmethod
    def load(cls, path: str | Path) -> LearnedAgent:
        """Load a run folder (or its model zip); every problem is a ConfigError naming the file."""
        p = Path(path)
        if not p.exists():
            raise ConfigError(f"learned agent: no model at {str(p)!r} (no such run folder or file)")
        run = p if p.is_dir() else p.parent
        model_path = p if p.is_file() else run / MODEL_FILE
        if not model_path.is_file():
            raise ConfigError(f"learned agent: no model at {str(model_path)!r} (give a run folder "
                              f"holding {MODEL_FILE}, or the zip itself)")
        meta_path = run / "run.yaml"
        if p.is_dir() and not meta_path.is_file():
            raise ConfigError(f"learned agent: {str(meta_path)!r} is missing; a run folder records its env "
                              "conventions and observation layout there (experiments.training.train writes it); give "
                              f"the model zip itself ({str(model_path)!r}) to load it without them")
        meta: dict = {}
        if meta_path.is_file():
            from wpmpc_gym.files import FileFormatError, load_yaml_file

            try:
                meta = load_yaml_file(meta_path) or {}
            except FileFormatError as exc:
                raise ConfigError(f"learned agent: run file {exc}") from None
            if not isinstance(meta, dict) or not isinstance(meta.get("env") or {}, dict):
                raise ConfigError(f"learned agent: run file {str(meta_path)!r} must be a mapping "
                                  "with an 'env' mapping (the run's env conventions)")
        if meta_path.is_file():
            check_fingerprints(meta, meta_path, [model_path, norm_file(model_path)])
        overrides = {k: v for k, v in (meta.get("env") or {}).items() if k in CONVENTION_KEYS}
        algorithm = run_algorithm(meta)
        layout = run_layout(meta, meta_path)
        if meta_path.is_file():
            # the obstacle slots it observed (1 unless its file set more: every run before rl@4),
            # so that an evaluation set giving the MPC several slots gives this policy its own
            overrides.setdefault("observed_obstacles", 1)
        import stable_baselines3

        try:
            # no optimizer: an evaluated policy is never trained, and building torch's first
            # optimizer imports torch._dynamo (about 1.4 s of every process's start-up)
            model = getattr(stable_baselines3, algorithm).load(
                str(model_path), device="cpu", custom_objects=_no_optimizer(model_path))
        except Exception as exc:  # a truncated or foreign zip: say which file
            raise ConfigError(f"learned agent: cannot load {str(model_path)!r} as a {algorithm} model "
                              f"({type(exc).__name__}: {exc})") from exc
        mean = var = None
        clip, eps = 10.0, 1e-8
        norm_path = norm_file(model_path)
        if norm_path.is_file():
            try:
                with open(norm_path, "rb") as fh:
                    vn = pickle.load(fh)
                # read through vars(): a pickled VecNormalize has no venv, and its attribute
                # lookup recurses on a name it lacks (obs_rms, when it did not normalize them)
                state = vars(vn)
                if state.get("norm_obs", True):
                    mean, var = np.asarray(state["obs_rms"].mean), np.asarray(state["obs_rms"].var)
                    clip, eps = float(state["clip_obs"]), float(state["epsilon"])
            except Exception as exc:
                raise ConfigError(f"learned agent: cannot read the normalization statistics "
                                  f"{str(norm_path)!r} ({type(exc).__name__}: {exc})") from exc
        elif meta.get("normalize", False):
            raise ConfigError(f"learned agent: {str(meta_path)!r} says the run normalized "
                              f"observations, but {str(norm_path)!r} is missing")
        return cls(model, mean, var, clip, eps, overrides, layout, algorithm)

    def for_env(self, env: Any, policy_part: bool = False) -> LearnedAgent:
        """This agent after checking that ``env``'s spaces match the model's; ConfigError if not.
        ``policy_part``: the env's observation holds the policy's entries, then the paper
        observation (``append_paper_observation``, as ``agents.SafetyFilter`` reads it), and
        the policy is handed only its own part: its first :attr:`input_dim` entries, so that an
        rl@3 policy may read the rl@3 prefix of an rl@4 observation (several observed obstacles,
        for the filter's constraint set)."""
        from wpmpc_gym.observation import layout_id, obs_dim

        cfg = env_config_of(env)
        # an rl@3 policy under a filter that observes several obstacles: rl@4 starts with rl@3
        prefix = (policy_part and self.layout == layout_id("rl", 1) and cfg.observation == "rl"
                  and cfg.observed_obstacles > 1)
        if cfg.append_paper_observation and not policy_part:
            raise ConfigError("learned agent: the env appends the paper observation "
                              "(append_paper_observation=True), which the policy does not read; "
                              "wrap it in agents.SafetyFilter, or make the env without it")
        for k, v in self.env_overrides.items():
            if prefix and k == "observed_obstacles":
                continue
            if getattr(cfg, k) != v:
                raise ConfigError(f"learned agent: the policy was trained with {k}={v!r}, the "
                                  f"env has {k}={getattr(cfg, k)!r}")
        env_layout = layout_id(cfg.observation, cfg.observed_obstacles)
        if self.layout is not None and self.layout != env_layout and not prefix:
            raise ConfigError(f"learned agent: the policy was trained on the observation layout "
                              f"{self.layout}, the env has {env_layout} (retrain it, "
                              "or use the wpmpc-gym version it was trained with)")
        ms, es = self.model.observation_space, getattr(env, "observation_space", None)
        if es is not None and getattr(env, "single_observation_space", None) is not None:
            es = env.single_observation_space
        want = (ms.shape[0] - self.privileged_dim,) if self.privileged_dim else ms.shape
        if es is not None and cfg.append_paper_observation:  # the policy's part only
            es = gym_box_head(es, es.shape[0] - obs_dim(cfg.max_obstacle_faces, "paper",
                                                        cfg.observed_obstacles))
            if prefix:  # rl@3's entries of rl@4
                es = gym_box_head(es, obs_dim(cfg.max_obstacle_faces, "rl", 1))
        if es is not None and want != es.shape:
            raise ConfigError(f"learned agent: the policy's observation space {want} does not "
                              f"match the env's {es.shape}")
        ma = self.model.action_space
        ea = getattr(env, "single_action_space", None) or getattr(env, "action_space", None)
        if ea is not None and (ma.shape != ea.shape or not np.allclose(ma.low, ea.low)
                               or not np.allclose(ma.high, ea.high)):
            raise ConfigError(f"learned agent: the policy's action space {ma} does not match the "
                              f"env's {ea}")
        return self

    @property
    def input_dim(self) -> int:
        """Observation entries the policy reads (its actor's input)."""
        return int(self.model.observation_space.shape[-1]) - self.privileged_dim

    def reset(self) -> None:
        """Feed-forward policy: no memory."""

    def _policy_actions(self, rows: np.ndarray, deterministic: bool) -> np.ndarray:
        """SB3's ``BasePolicy.predict`` for a batch of rows, minus its per-call switch of every
        module to eval mode (done once here; it costs more than the forward pass of a small
        MLP): the same operations, so the same actions."""
        import torch

        policy = self.model.policy
        if policy.training:
            policy.set_training_mode(False)
        obs = torch.as_tensor(rows.reshape((-1, *self.model.observation_space.shape)), device=policy.device)
        with torch.no_grad():
            actions = policy._predict(obs, deterministic=deterministic)
        out = actions.cpu().numpy().reshape((-1, *self.model.action_space.shape))
        space = self.model.action_space
        if policy.squash_output:
            return policy.unscale_action(out)
        return np.clip(out, space.low, space.high)

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_mean is None or self.obs_var is None:
            return obs
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon),
                       -self.clip_obs, self.clip_obs).astype(np.float32)

    def predict(self, observation: np.ndarray | dict[str, np.ndarray],
                state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's predict on one observation or a batch, batch-invariant: the policy always sees a
        multiple of ``ROWS`` rows (padded with copies of the last), because torch's float32
        matrix products give a row different last bits for batches of 1-15 rows than for 16 or
        more, while every multiple of 16 gives each row the same bits whatever its position
        (measured on this machine's CPU kernels, 1 or 2 threads). So one episode flies the same
        in a single env and in a batched evaluation (tests/test_batched_eval.py)."""
        obs = np.asarray(observation, dtype=np.float64)
        want = self.model.observation_space.shape[-1] - self.privileged_dim
        if obs.ndim not in (1, 2) or obs.shape[-1] != want:
            layout = f" (layout {self.layout})" if self.layout else ""
            raise ValueError(f"LearnedAgent.predict: observation of shape {obs.shape}; this {self.algorithm} "
                             f"policy reads {want} entries per vehicle{layout}, as (n, {want}) or ({want},): "
                             "make the env with the agent's env_overrides")
        if self.privileged_dim:  # the critic's entries: the actor ignores them (any value)
            obs = np.concatenate([obs, np.zeros((*obs.shape[:-1], self.privileged_dim))], axis=-1)
        obs = self.normalize(obs)
        single = obs.ndim == 1
        rows = np.atleast_2d(obs)
        n = rows.shape[0]
        pad = (-n) % ROWS
        if pad:
            rows = np.vstack([rows, np.repeat(rows[-1:], pad, axis=0)])
        action = self._policy_actions(rows, deterministic)[:n]
        return (action[0] if single else action), None
