"""Bad input is refused at construction with the field named; faults take documented fallbacks;
a reset agent is a fresh one. Each test here failed on the code before the robustness issue."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent, MPCConfig
from agents.qp import RaisingBackend, make_backend
from experiments.evaluation.runner import run_episode
from wpmpc_gym.config import ConfigError, env_config
from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv
from wpmpc_gym.vector_env import WaypointQuadVectorEnv

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("field", ["terminate_on_collision", "normalize_actions", "random_mission"])
@pytest.mark.parametrize("value", ["no", "False", 0, 1, None])
def test_bool_fields_take_bools_only(field, value):
    with pytest.raises(ConfigError, match=field):
        env_config(**{field: value})


def test_bool_from_yaml_string_is_refused(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text('env: {terminate_on_collision: "no"}\n')
    with pytest.raises(ConfigError, match="terminate_on_collision"):
        env_config(p)


@pytest.mark.parametrize("value", ["no", 1, None])
def test_mpc_bool_fields_take_bools_only(value):
    with pytest.raises(ConfigError, match="obstacle_avoidance"):
        MPCConfig.from_dict({"obstacle_avoidance": value})


@pytest.mark.parametrize("value", [np.float32(4), np.int64(4), np.float64(2.5), 4])
def test_real_numpy_scalars_are_accepted(value):
    assert float(env_config(reference_speed=value).reference_speed_m_s) == float(value)
    WaypointQuadVectorEnv(np.int64(2))  # num_envs as a numpy int


@pytest.mark.parametrize("value", [True, 1 + 2j, "4", float("nan"), -1.0])
def test_non_real_numbers_are_refused(value):
    with pytest.raises(ConfigError, match="reference_speed_m_s"):
        env_config(reference_speed=value)


@pytest.mark.parametrize("kwargs, match", [
    ({"obstacle": {"normals": [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                   "offsets": [10, -10, 1, 1, 1, 1]}}, "thinner than|empty or flat"),
    ({"disturbance_force_n": [5, 0, 0]}, "disturbance_force_n .* exceeds the thrust authority"),
    ({"disturbance_force_n": [0, 0, -11]}, "disturbance_force_n"),
    ({"time_limit_s": 0.05}, "time_limit_s=0.05 is shorter than one control period"),
    ({"initial_position_noise_m": 40.0}, "initial_position_noise_m"),
    ({"initial_position_noise_m": 6.0}, "initial_position_noise_m=6.0 m can start the vehicle outside"),
    ({"thrust_max_n": [1, 1, 9.0]}, "cannot hold the vehicle's weight"),
    ({"waypoints": [[i % 5, 0, 0] for i in range(17)]}, "17 waypoints, more than the 16"),
    ({"waypoints": [[0, 0, 0], [1, 2]]}, "waypoints_m"),
    ({"waypoints": [[0, 0, 0], ["1", "2", "3"]]}, "waypoints_m must hold numbers"),
    ({"vehicle": "crazyflie"}, "no named vehicle presets"),
    ({"mission_options": {"p_obstacel": 0.5}}, "unknown mission_options key 'p_obstacel'"),
    ({"observation": "pixels"}, "observation must be one of"),
])
def test_physically_meaningless_or_malformed_configs_are_refused(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        gym.make("WaypointQuad-v0", **kwargs)


def test_config_path_that_is_a_directory(tmp_path):
    with pytest.raises(ConfigError, match="is a folder; give a YAML file such as configs/paper.yaml"):
        env_config(tmp_path)


def test_reset_options_must_be_a_mapping():
    env = gym.make("WaypointQuad-v0")
    with pytest.raises(ConfigError, match="must be a mapping"):
        env.reset(options=[("reference_speed", 3.0)])


def test_step_before_reset_is_a_clear_error_on_every_env():
    with pytest.raises(gym.error.ResetNeeded):
        gym.make("WaypointQuad-v0").unwrapped.step(np.array([0, 0, 9.81]))
    with pytest.raises(gym.error.ResetNeeded):
        WaypointQuadVectorEnv(2).step(np.tile([0, 0, 9.81], (2, 1)))
    vec = WaypointQuadSB3VecEnv(2)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(np.tile([0, 0, 9.81], (2, 1)))


def test_reset_mask_of_the_wrong_length():
    venv = WaypointQuadVectorEnv(3)
    with pytest.raises(ValueError, match="reset_mask must be a \\(3,\\) bool array"):
        venv.reset(options={"reset_mask": np.array([True, False])})


@pytest.mark.parametrize("action, match", [
    (np.zeros((1, 3)), "shape \\(3,\\)"),
    (np.array([1 + 0j, 0, 10]), "real numbers"),
    (np.array([True, False, True]), "real numbers"),
    (["a", "b", "c"], "real numbers"),
    ([0.0, np.nan, 10.0], "NaN or inf"),
])
def test_bad_actions_to_the_single_env(action, match):
    env = gym.make("WaypointQuad-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize("overrides, match", [
    ({"osqp": {"eps_abss": 1e-6}}, "unknown osqp setting 'eps_abss'"),
    ({"osqp": {"eps_abs": -1e-6}}, "mpc.osqp.eps_abs must be > 0"),
    ({"daqp": {"primal_tol": "tight"}}, "mpc.daqp.primal_tol must be a float"),
    ({"horizon": True}, "mpc.horizon"),
    ({"osqp": 5}, "mpc.osqp must be a mapping"),
    ({"avoidance": "magic"}, "mpc.avoidance must be one of"),
])
def test_mpc_overrides_are_checked_in_from_env(overrides, match):
    env = gym.make("WaypointQuad-v0")
    with pytest.raises(ConfigError, match=match):
        MPCAgent.from_env(env, **overrides)


def test_episode_start_of_the_wrong_length():
    env = gym.make("WaypointQuad-v0")
    obs, _ = env.reset(seed=0)
    agent = MPCAgent.from_env(env, solver="daqp")
    with pytest.raises(ValueError, match="episode_start must have one entry per observation"):
        agent.predict(np.stack([obs, obs]), episode_start=np.array([True]))


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_a_reused_agent_flies_an_episode_exactly_as_a_fresh_one(solver):
    kw = dict(config=str(ROOT / "configs/paper.yaml"), time_limit_s=8.0)
    env = gym.make("WaypointQuad-v0", **kw)
    reused = MPCAgent.from_env(env, solver=solver)
    run_episode(env, reused, seed=0)  # warm the solver on another episode (adaptive rho, ...)
    run_episode(gym.make("WaypointQuad-v0", **kw, reference_speed=5.0), reused, seed=0)
    a = run_episode(env, reused, seed=0)
    b = run_episode(env, MPCAgent.from_env(env, solver=solver), seed=0)
    pa = np.array([i["thrust_commanded_n"] for i in a["infos"]])
    pb = np.array([i["thrust_commanded_n"] for i in b["infos"]])
    assert np.array_equal(pa, pb)


@pytest.mark.parametrize("factory, status", [
    (RaisingBackend, "hold_fallback"),  # a solver that raises: hold the input, counted
    (lambda name, P, A, pat, dyn, s: make_backend("osqp", P, A, pat, dyn,
                                                   {**s, "max_iter": 1}), None),
])
def test_forced_solver_failures_take_the_documented_fallback(factory, status):
    env = gym.make("WaypointQuad-v0", time_limit_s=3.0)
    agent = MPCAgent.from_env(env, solver="osqp", backend_factory=factory)
    run = run_episode(env, agent, seed=0)
    assert all(np.all(np.isfinite(i["thrust_commanded_n"])) for i in run["infos"])
    c = agent.counters[0]
    if status == "hold_fallback":
        assert c["hold_fallback"] == c["steps"] == 30 and c["solver_errors"] > 0
    else:  # iteration limit 1: OSQP stops early every step; the steps are counted as such
        assert c["inaccurate"] + c["soft_fallback"] + c["hold_fallback"] == c["steps"]


# ------------------------------------------------------------------ property-based

@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(speed=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 10)),
       radius=st.one_of(st.floats(-1, 3), st.just(float("nan"))),
       noise=st.one_of(st.floats(-1, 10), st.just(float("nan"))),
       fd=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
       lo=st.floats(-0.5, 0.5), side=st.floats(-0.2, 2.0))
def test_every_config_either_builds_and_steps_finitely_or_names_its_field(speed, radius, noise, fd,
                                                                         lo, side):
    kw = dict(reference_speed=speed, detection_radius=radius, initial_position_noise_m=noise,
              disturbance_force=fd, waypoints=[[0, 0, 0], [8, 1, 5]],
              obstacle={"box_min_m": [4 + lo, 3, 1], "box_max_m": [4 + lo + side, 4, 2]},
              time_limit_s=1.0)
    try:
        env = gym.make("WaypointQuad-v0", **kw)
    except ConfigError as exc:
        names = ("reference_speed", "detection_radius", "initial_position_noise", "disturbance",
                 "obstacle", "waypoint")
        assert any(n in str(exc) for n in names), str(exc)
        return
    obs, _ = env.reset(seed=0)
    for _ in range(10):
        obs, r, term, trunc, info = env.step(np.array([0.3, -0.2, 10.5]))
        assert np.all(np.isfinite(obs)) and np.isfinite(r)
        assert abs(np.linalg.norm(obs[6:10]) - 1) < 1e-5
        if term or trunc:
            break


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1),
       options=st.fixed_dictionaries({}, optional={
           "p_obstacle": st.floats(0, 1), "corner_fraction": st.floats(0, 1),
           "leg_offset_m": st.floats(0.05, 3), "speed_m_s": st.tuples(st.floats(0.5, 2), st.floats(2, 6))}))
def test_random_missions_of_any_valid_distribution_build_and_step(seed, options):
    env = gym.make("WaypointQuad-v0", random_mission=True, mission_options=options, time_limit_s=1.0,
                   observation="rl")
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for _ in range(10):
        obs, r, *_ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(r)


def test_the_grid_report_checks_the_filter_against_its_parts_per_cell():
    """experiments.studies.robustness.filter_against_parts: per cell, collided <= the lower of
    PPO's and the MPC's, success >= the higher minus 1 point; the counts over the cells."""
    from experiments.studies.robustness import AGENTS, filter_against_parts

    label = {folder: lab for folder, lab, _ in AGENTS}

    def rows(ok: int, hit: int) -> list[dict]:  # 100 missions: ok succeed, hit collide, the rest fail
        r = [{"waypoints_reached": 3, "n_waypoints": 3, "collision": False, "position_box_violations": 0,
              "cross_track_rms_m": 0.1} for _ in range(100)]
        for i in range(ok, 100):
            r[i]["waypoints_reached"] = 2
        for i in range(100 - hit, 100):
            r[i]["collision"] = True
        return r

    # cell a: the filter meets both; b: collides more than the MPC; c: 2 points below PPO
    data = {label["mpc_predictive"]: {"a": rows(99, 0), "b": rows(99, 0), "c": rows(90, 1)},
            label["ppo"]: {"a": rows(100, 0), "b": rows(100, 1), "c": rows(99, 1)},
            label["ppo_filtered"]: {"a": rows(99, 0), "b": rows(99, 1), "c": rows(97, 0)}}
    text = "\n".join(filter_against_parts(data, ["a", "b", "c"]))
    assert "| a | 99 / 0 | 100 / 0 | 99 / 0 | yes | yes |" in text
    assert "| b | 99 / 0 | 99 / 1 | 99 / 1 | **no** | yes |" in text
    assert "| c | 90 / 1 | 99 / 1 | 97 / 0 | yes | **no** |" in text
    assert "**2 of 3** cells, success >= the higher minus 1 in **2 of 3**" in text
    assert "the MPC 1, PPO 2, the filter 1" in text
    assert filter_against_parts({k: v for k, v in data.items() if k != label["ppo"]}, ["a"]) == []
