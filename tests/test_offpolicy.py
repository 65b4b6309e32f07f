"""Off-policy learners on the batched SB3 VecEnv: what their replay buffer receives at episode
ends. A truncated transition (the time limit) is stored with its true next observation (the
``terminal_observation``, not the reset one) and bootstrapped; a terminated one (the position
box left) is not."""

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
    trainer refused use_sde before), and a model builds with them on the batched env."""
    from experiments.training.train import algorithm_kwargs

    kw = algorithm_kwargs({"use_sde": True, "sde_sample_freq": 4, "use_sde_at_warmup": True,
                           "batch_size": 64}, "SAC")
    assert kw == {"use_sde": True, "sde_sample_freq": 4, "use_sde_at_warmup": True, "batch_size": 64}
    env = WaypointQuadSB3VecEnv(2, config="paper", observation="rl", normalize_actions=True, dtype="float32")
    model = SAC("MlpPolicy", env, learning_starts=0, seed=0, verbose=0, policy_kwargs={"net_arch": [16]}, **kw)
    model.learn(total_timesteps=8)
    assert model.use_sde and model.actor.use_sde
