"""PipelinedPPO: rollouts in a worker process beside the update, with a policy lag of one update."""

import copy
import functools

import numpy as np
import pytest
import torch as th
import yaml

from experiments.training.pipelined import PipelinedPPO
from experiments.training.train import _training_env
from wpmpc_gym.config import ConfigError

N_ENVS, N_STEPS = 8, 16
NORM = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 1000.0}
ENV = {"random_mission": True, "observation": "rl", "normalize_actions": True, "dtype": "float32",
       "terminate_on_collision": True, "hold_time_s": 1.0, "time_limit_s": 3.0}


def _factory(seed: int = 7, **extra):
    return functools.partial(_training_env, "paper", False, {**ENV, **extra}, N_ENVS, seed, NORM, 0.99)


def _model(factory, seed: int = 0) -> PipelinedPPO:
    th.set_num_threads(1)
    return PipelinedPPO("MlpPolicy", factory(), env_factory=factory, seed=seed, device="cpu",
                        n_steps=N_STEPS, batch_size=64, n_epochs=2, gamma=0.99,
                        policy_kwargs={"net_arch": [16, 16]})


def _recorded_run(iterations: int, seed: int = 0):
    """A learn() of ``iterations`` updates; per update, the weights it started from and the
    rollout (observations, actions, log-probs) it trained on."""
    model = _model(_factory(), seed)
    log = []
    train = model.train

    def recording_train():
        b = model.rollout_buffer
        log.append((copy.deepcopy(model.policy.state_dict()),
                    b.observations.copy(), b.actions.copy(), b.log_probs.copy()))
        train()

    model.train = recording_train  # type: ignore[method-assign]
    model.learn(N_ENVS * N_STEPS * iterations)
    return model, log


@pytest.fixture(scope="module")
def run():
    return _recorded_run(4)


def _log_prob(model, state, obs, actions):
    cls, params = model._policy_spec()  # a fresh policy with these weights
    policy = cls(**params)
    policy.load_state_dict(state)
    with th.no_grad():
        _, lp, _ = policy.evaluate_actions(th.as_tensor(obs.reshape(-1, obs.shape[-1])),
                                           th.as_tensor(actions.reshape(-1, actions.shape[-1])))
    return lp.numpy().reshape(obs.shape[:2])


@pytest.mark.slow
def test_each_rollout_was_collected_by_the_policy_before_the_previous_update(run):
    """R_0 and R_1 by the initial policy, R_k (k >= 2) by the policy update k-2 produced, i.e.
    the weights update k-1 started from: the buffer's log-probabilities are that policy's."""
    model, log = run
    assert len(log) == 4
    for k, (_, obs, actions, stored) in enumerate(log):
        behaviour = log[max(k - 1, 0)][0]
        np.testing.assert_allclose(_log_prob(model, behaviour, obs, actions), stored, atol=1e-4)
        if k >= 2:  # and not the policy the update itself starts from
            assert not np.allclose(_log_prob(model, log[k][0], obs, actions), stored, atol=1e-4)


@pytest.mark.slow
def test_a_seed_gives_the_same_run_and_the_statistics_are_the_workers(run):
    model, log = run
    again, log2 = _recorded_run(4)
    for (s1, o1, a1, _), (s2, o2, a2, _) in zip(log, log2):
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(a1, a2)
        for k in s1:
            assert th.equal(s1[k], s2[k]), k
    for k, v in model.policy.state_dict().items():
        assert th.equal(v, again.policy.state_dict()[k]), k
    # the main env is never stepped: its VecNormalize counts the worker's reset and the four
    # rollouts it handed over (RunningMeanStd starts at a count of 1e-4)
    assert model.env.obs_rms.count == pytest.approx(1e-4 + N_ENVS * (1 + 4 * N_STEPS))
    assert model.num_timesteps == 4 * N_ENVS * N_STEPS


@pytest.mark.slow
def test_the_saved_model_is_an_ordinary_ppo_file(run, tmp_path):
    from stable_baselines3 import PPO

    model, _ = run
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    obs = np.zeros((3, *model.observation_space.shape), dtype=np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0],
                                  model.predict(obs, deterministic=True)[0])


def _broken_env():
    raise ValueError("no env here")


@pytest.mark.slow
def test_a_failing_worker_is_an_error_in_the_main_process():
    model = _model(_factory())
    model.env_factory = _broken_env
    with pytest.raises(RuntimeError, match="rollout worker failed: ValueError: no env here"):
        model.learn(N_ENVS * N_STEPS)
    assert model._proc is None  # stopped and cleaned up


def test_pipelined_needs_an_env_factory_and_refuses_sde():
    model = PipelinedPPO("MlpPolicy", _factory()(), device="cpu", n_steps=N_STEPS, batch_size=64)
    with pytest.raises(ValueError, match="needs env_factory"):
        model.learn(N_ENVS * N_STEPS)
    with pytest.raises(ValueError, match="use_sde"):
        PipelinedPPO("MlpPolicy", _factory()(), env_factory=_factory(), use_sde=True, device="cpu")


def test_the_pipelined_key_is_checked(tmp_path):
    from experiments.training.train import load_config
    from tests.test_ppo import _tiny_config

    for algo, value, match in (("ppo", "yes", "pipelined must be true or false"),
                               ("sac", True, "does not apply to SAC")):
        cfg = yaml.safe_load(_tiny_config(tmp_path, algo).read_text())
        cfg["wpmpc"]["pipelined"] = value
        p = tmp_path / f"{algo}.yaml"
        p.write_text(yaml.safe_dump(cfg))
        with pytest.raises(ConfigError, match=match):
            load_config(p)


@pytest.mark.slow
def test_the_pipelined_benchmark_reports_all_three_configurations(tmp_path):
    from benchmarks.pipelined import main

    out = tmp_path / "p.md"
    assert main(["--iterations", "2", "--repeats", "1", "--out", str(out)]) == 0
    rows = [r for r in out.read_text().splitlines() if r.startswith("| plain") or r.startswith("| Pipelined")]
    assert len(rows) == 3
    for r in rows:  # a measured iteration time and throughput in every row
        cells = [c.strip() for c in r.strip("|").split("|")]
        assert float(cells[3]) > 0 and float(cells[5].replace(",", "")) > 0
