"""The batched envs: bit-identity with the single env, autoreset conventions, SB3 training."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.utils import check_for_correct_spaces
from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

import wpmpc_gym  # noqa: F401
from wpmpc_gym.config import ConfigError
from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv
from wpmpc_gym.vector_env import WaypointQuadVectorEnv

KW = dict(random_mission=True, initial_position_noise_m=0.3, time_limit_s=3.0)


def _actions(steps, n, seed=5):
    return np.random.default_rng(seed).uniform([-1, -1, 6], [1, 1, 14], size=(steps, n, 3))


def test_make_vec_returns_the_batched_env():
    venv = gym.make_vec("WaypointQuad-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(venv, WaypointQuadVectorEnv) and venv.num_envs == 4
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (4, 61) and venv.observation_space.contains(obs)


def test_bit_identical_to_the_single_env_with_autoreset():
    n, steps = 3, 45  # 30-step episodes: crosses an autoreset
    acts = _actions(steps, n)
    venv = WaypointQuadVectorEnv(n, **KW)
    vobs, _ = venv.reset(seed=100)
    vtraj = [vobs]
    for a in acts:
        vobs, *_ = venv.step(a)
        vtraj.append(vobs)
    vtraj = np.array(vtraj)
    for i in range(n):
        env = gym.make("WaypointQuad-v0", **KW)
        obs, _ = env.reset(seed=100 + i)
        traj, need_reset = [obs], False
        for a in acts[:, i]:
            if need_reset:  # NEXT_STEP: the step after the end returns the reset observation
                obs, _ = env.reset()
                need_reset = False
            else:
                obs, r, term, trunc, _ = env.step(a)
                need_reset = term or trunc
            traj.append(obs)
        assert np.array_equal(np.array(traj), vtraj[:, i]), f"env {i} differs"


def test_same_step_autoreset_reports_the_final_observation():
    venv = WaypointQuadVectorEnv(2, autoreset_mode="SameStep", **KW)
    venv.reset(seed=0)
    for a in _actions(30, 2):
        obs, r, term, trunc, info = venv.step(a)
    assert trunc.all() and "final_obs" in info and info["_final_obs"].all()
    assert not np.array_equal(info["final_obs"], obs)  # obs is already the new episode's


def test_sb3_vecenv_matches_and_trains():
    n = 4
    vec = WaypointQuadSB3VecEnv(n, **KW)
    check_for_correct_spaces(vec, vec.observation_space, vec.action_space)
    vec.seed(100)
    obs = vec.reset()
    single = gym.make("WaypointQuad-v0", **KW)
    sobs, _ = single.reset(seed=101)
    assert np.array_equal(obs[1], sobs)  # bit-identical to the single env, float64 like its space
    done_seen = False
    for a in _actions(31, n):
        obs, rew, done, infos = vec.step(a)
        assert obs.dtype == vec.observation_space.dtype and rew.shape == (n,) and len(infos) == n
        if done.any():
            done_seen = True
            i = int(np.argmax(done))
            assert "terminal_observation" in infos[i] and infos[i]["TimeLimit.truncated"]
    assert done_seen
    model = PPO("MlpPolicy", VecCheckNan(VecMonitor(WaypointQuadSB3VecEnv(8, **KW))), n_steps=32,
                batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=512)
    act, _ = model.predict(obs, deterministic=True)
    assert act.shape == (n, 3) and np.all(np.isfinite(act))


def test_vector_reset_refuses_shared_parameters():
    venv = WaypointQuadVectorEnv(2)
    with pytest.raises(ConfigError, match="only change the mission"):
        venv.reset(seed=0, options={"physics_rate_hz": 500.0})
    with pytest.raises(ValueError, match="NaN"):
        venv.reset(seed=0)
        venv.step(np.full((2, 3), np.nan))


def test_info_arrays_are_not_overwritten_by_later_steps():
    venv = WaypointQuadVectorEnv(2, waypoints=[[10.45, 0.5, 5.0], [10.45, 8, 5.0]])
    venv.reset(seed=0)
    kept = []
    for _ in range(30):
        *_, info = venv.step(np.tile([0.0, 1.0, 9.81], (2, 1)))
        kept.append((info, {k: np.array(v, copy=True) for k, v in info.items()}))
    for info, snapshot in kept:
        for k, v in snapshot.items():
            assert np.array_equal(np.asarray(info[k]), v), k
    assert any(s["inside_obstacle"].any() for _, s in kept)


def test_mpc_runs_on_the_sb3_vecenv_with_evaluate_policy():
    from stable_baselines3.common.evaluation import evaluate_policy

    from agents import MPCAgent

    vec = WaypointQuadSB3VecEnv(3, random_mission=True, time_limit_s=4.0)
    vec.seed(0)
    agent = MPCAgent.from_env(vec, solver="daqp")
    rewards, lengths = evaluate_policy(agent, vec, n_eval_episodes=3, return_episode_rewards=True)
    assert len(rewards) == 3 and all(l == 40 for l in lengths) and np.all(np.isfinite(rewards))


def test_sb3_set_attr_refuses_a_subset_of_sub_envs_instead_of_setting_all():
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    v = WaypointQuadSB3VecEnv(3)
    v.set_attr("tag", 1)
    v.set_attr("tag", 2, indices=[0, 1, 2])
    assert v.get_attr("tag", indices=[1, 2]) == [2, 2]
    with pytest.raises(NotImplementedError, match="share"):
        v.set_attr("tag", 3, indices=[1])
    assert v.get_attr("tag") == [2, 2, 2]


def test_the_three_envs_give_the_same_reset_info_keys_and_values():
    import gymnasium as gym

    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv
    from wpmpc_gym.vector_env import WaypointQuadVectorEnv

    kw = dict(random_mission=True, initial_position_noise_m=0.2)
    single = [gym.make("WaypointQuad-v0", **kw).reset(seed=40 + i)[1] for i in range(2)]
    _, vec = WaypointQuadVectorEnv(2, **kw).reset(seed=40)
    sb3 = WaypointQuadSB3VecEnv(2, **kw)
    sb3.seed(40)
    sb3.reset()
    for i in range(2):
        assert set(single[i]) == set(vec) == set(sb3.reset_infos[i])
        for k in single[i]:
            assert np.array_equal(single[i][k], vec[k][i]) and np.array_equal(single[i][k], sb3.reset_infos[i][k])


def test_the_three_envs_follow_one_reset_options_rule():
    """Mission fields are per-episode options in all three envs (same missions, same
    observations); anything else is refused by all three with the same message."""
    route = {"waypoints": [[1, 1, 1], [6, 2, 3]], "obstacle": None, "reference_speed": 2.0}
    single = gym.make("WaypointQuad-v0")
    o1, _ = single.reset(seed=7, options=route)
    vec = WaypointQuadVectorEnv(2)
    o2, _ = vec.reset(seed=7, options=route)
    sb3 = WaypointQuadSB3VecEnv(2)
    sb3.seed(7)
    sb3.set_options(route)
    o3 = sb3.reset()
    assert np.array_equal(o1, o2[0]) and np.array_equal(o1, o3[0])
    assert np.allclose(single.unwrapped.mission.waypoints, vec.missions[1].waypoints)
    messages = []
    for reset in (lambda: single.reset(options={"time_limit_s": 5.0}),
                  lambda: vec.reset(options={"time_limit_s": 5.0}),
                  lambda: (sb3.set_options({"time_limit_s": 5.0}), sb3.reset())):
        with pytest.raises(ConfigError, match="can only change the mission") as err:
            reset()
        messages.append(str(err.value))
    assert len(set(messages)) == 1
