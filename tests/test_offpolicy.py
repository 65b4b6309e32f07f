"""Off-policy learners on the batched SB3 VecEnv: what their replay buffer receives at episode
ends. A truncated transition (the time limit) is stored with its true next observation (the
``terminal_observation``, not the reset one) and bootstrapped; a terminated one (the position
box left) is not."""

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import SAC

from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv


def _filled(env: WaypointQuadSB3VecEnv, steps: int) -> SAC:
    """A SAC model whose buffer holds ``steps`` vector steps of random actions (no update)."""
    model = SAC("MlpPolicy", env, learning_starts=10**9, buffer_size=10_000, seed=0, verbose=0,
                policy_kwargs={"net_arch": [16]})
    model.learn(total_timesteps=steps * env.num_envs)
    return model


@pytest.mark.parametrize("ending", ["truncated", "terminated"])
def test_the_replay_buffer_bootstraps_truncations_and_not_terminations(ending):
    kw = dict(config="paper", obstacle=None, observation="rl", normalize_actions=True,
              dtype="float32", waypoints=[[5, 5, 5], [9, 5, 5]])
    if ending == "truncated":
        env = WaypointQuadSB3VecEnv(1, time_limit_s=0.5, **kw)  # 5 control steps, inside the box
    else:  # a box 5 cm round the start: random thrust leaves it within a few steps
        env = WaypointQuadSB3VecEnv(1, position_min_m=[4.95, 4.95, 4.95], position_max_m=[5.05, 5.05, 5.05],
                                    waypoints=[[5, 5, 5], [5.01, 5, 5]], hold_radius_m=0.02,
                                    **{k: v for k, v in kw.items() if k != "waypoints"})
    env.seed(0)
    model = _filled(env, 60)  # one env: SB3's sampler draws the env index at random
    buf = model.replay_buffer
    n = buf.pos
    dones, timeouts = buf.dones[:n], buf.timeouts[:n]
    ends = np.argwhere(dones > 0)
    assert len(ends) >= 4  # several episodes ended in 60 steps
    if ending == "truncated":
        assert np.all(timeouts[dones > 0] == 1)  # every end was the time limit
    else:
        assert np.all(timeouts[dones > 0] == 0)
    # what the critic's target sees: SB3 samples done * (1 - timeout), the bootstrap mask
    samples = buf._get_samples(ends[:, 0], env=None)
    want = 0.0 if ending == "truncated" else 1.0
    np.testing.assert_array_equal(samples.dones.numpy().ravel(), np.full(len(ends), want))
    # the stored next observation of an ended episode is its last one, not the reset state's
    for k, e in ends:
        nxt, first = buf.next_observations[k, e], buf.observations[(k + 1) % buf.buffer_size, e]
        assert not np.array_equal(nxt, first)  # the next row starts the new episode


def test_the_trainer_passes_sac_s_state_dependent_exploration_keys():
    """use_sde, sde_sample_freq and use_sde_at_warmup reach SB3's SAC from a training file (the
    trainer refused use_sde before), and n_steps (n-step returns); a model builds with them on
    the batched env."""
    from experiments.training.train import algorithm_kwargs

    kw = algorithm_kwargs({"use_sde": True, "sde_sample_freq": 4, "use_sde_at_warmup": True,
                           "batch_size": 64, "n_steps": 3}, "SAC")
    assert kw == {"use_sde": True, "sde_sample_freq": 4, "use_sde_at_warmup": True, "batch_size": 64,
                  "n_steps": 3}
    env = WaypointQuadSB3VecEnv(2, config="paper", observation="rl", normalize_actions=True, dtype="float32")
    model = SAC("MlpPolicy", env, learning_starts=0, seed=0, verbose=0, policy_kwargs={"net_arch": [16]}, **kw)
    model.learn(total_timesteps=8)
    assert model.use_sde and model.actor.use_sde
    from stable_baselines3.common.buffers import NStepReplayBuffer

    assert isinstance(model.replay_buffer, NStepReplayBuffer)  # n-step returns reach SAC too
    assert model.replay_buffer.n_steps == 3 and model.replay_buffer.gamma == model.gamma


def _fly_out_of_the_box(reward: dict) -> tuple[float, int]:
    """(the terminating step's reward, control steps left at it) of a vehicle that leaves a box
    5 cm round its start under full thrust (deterministic: no noise, no mission draw)."""
    import gymnasium as gym

    env = gym.make("WaypointQuad-v0", obstacle=None, observation="rl", normalize_actions=True,
                   waypoints=[[5, 5, 5], [5.01, 5, 5]], position_min_m=[4.95, 4.95, 4.95],
                   position_max_m=[5.05, 5.05, 5.05], hold_radius_m=0.02, time_limit_s=10.0,
                   reward=reward)
    env.reset(seed=0)
    for k in range(100):
        _, r, term, trunc, info = env.step(np.array([1.0, 1.0, 1.0]))
        if term or trunc:
            assert term and info["out_of_bounds"]
            return float(r), 100 - (k + 1)
    raise AssertionError("the vehicle did not leave the box")


def test_the_termination_charge_can_be_discounted_and_the_reward_scaled():
    """reward.termination_discount d replaces the charge n x bound by bound x sum_{k<n} d^k (the
    rest of the step's reward unchanged); reward.scale multiplies the whole reward."""
    from wpmpc_gym.config import RewardConfig
    from wpmpc_gym.reward import per_step_cost_bound

    base = {"cross_track": 1.0, "hold": 1.0}
    r1, n = _fly_out_of_the_box(base)
    bound = per_step_cost_bound(RewardConfig(**base))
    assert n > 50 and bound == pytest.approx(6.0)
    rd, nd = _fly_out_of_the_box({**base, "termination_discount": 0.99})
    assert nd == n
    # same flight, same terms: only the charge differs
    assert rd - r1 == pytest.approx(bound * n - bound * (1 - 0.99 ** n) / (1 - 0.99), rel=1e-12)
    rs, _ = _fly_out_of_the_box({**base, "termination_discount": 0.99, "scale": 0.1})
    assert rs == pytest.approx(0.1 * rd, rel=1e-12)


@pytest.mark.parametrize("field,value", [("termination_discount", 0.0), ("termination_discount", 1.5),
                                         ("scale", 0.0)])
def test_bad_reward_shaping_fields_are_refused_by_name(field, value):
    import gymnasium as gym

    from wpmpc_gym.config import ConfigError

    with pytest.raises(ConfigError, match=f"reward.{field}"):
        gym.make("WaypointQuad-v0", reward={field: value})


def test_the_shipped_sac_file_is_a_fair_off_policy_setup():
    """configs/sac/sac.yaml: one gradient step per transition (SB3 counts train_freq per vector
    step), no running normalization of rewards, the termination charge discounted by the
    critic's own gamma, and validation returns in the reward's own units."""
    from experiments.training.train import Trainer, load_config

    zoo, ours, path = load_config("configs/sac/sac.yaml")
    assert ours.algorithm == "SAC"
    assert zoo["gradient_steps"] / (zoo["train_freq"] * zoo["n_envs"]) == 1.0
    assert zoo["normalize"]["norm_reward"] is False
    reward = zoo["env_kwargs"]["reward"]
    assert reward["termination_discount"] == zoo["gamma"] and reward["scale"] < 1
    tr = Trainer(zoo, ours, path, 0, Path("/nonexistent"), 1.0, 1)
    assert tr.make_env(1).config.reward.scale == reward["scale"]
    val = tr.validation_env(1).config.reward
    assert (val.scale, val.termination_discount, val.cross_track) == (1.0, 1.0, reward["cross_track"])
