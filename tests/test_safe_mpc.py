"""The predictive mode's braking awareness: terminal rows, the lag model, the governor, overshoot."""

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from agents.avoidance import overshoot_speed, polyline_reference
from agents.mpc import (
    CondensedMPC,
    MPCAgent,
    MPCConfig,
    design_model,
    lag_time_constants,
    prediction_matrices,
    realized_acceleration,
)
from experiments.evaluation.metrics import overshoot
from wpmpc_gym.config import ConfigError, env_config

OLD = {"terminal_braking": False, "speed_governor": False, "lag_model": False}  # the 0.2 mode


def test_terminal_rows_equal_the_hand_computed_chords():
    T, N, K = 0.1, 3, 2
    cfg = MPCConfig(horizon=N, terminal_segments=K, solver="daqp")
    qp = CondensedMPC(cfg, T, 1.0, 9.81, np.full(3, -50.0), np.full(3, 50.0),
                      np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]), terminal=True)
    n, c, a, s_top = np.array([-1.0, 0, 0]), -12.8, 0.8, 4.0
    y, v = np.array([5.0, 1.0, 2.0]), np.array([3.0, 0.5, 0.0])
    z = np.r_[np.zeros(6), y]  # no increments: the free response keeps y and v
    rows, lb = qp.terminal_rows(z, v, (n, c, a, s_top))
    # double integrator: a step Delta u at step i moves y_N by ((N - i) T)^2 / 2, v_N by (N - i) T
    dy = np.array([((N - i) * T) ** 2 / 2 for i in range(N)])
    dv = np.array([(N - i) * T for i in range(N)])
    knots = np.array([0.0, 2.0, 4.0])
    for j in range(K):
        alpha = (knots[j] + knots[j + 1]) / (2 * a)
        beta = knots[j] * knots[j + 1] / (2 * a)
        want = np.zeros(3 * N)
        want[0::3] = -(dy + alpha * dv)  # n = -x: only the x components
        assert np.allclose(rows[j], want, atol=1e-12)
        assert lb[j] == pytest.approx(c - beta - n @ y - alpha * (n @ v))
    want = np.zeros(3 * N)
    want[0::3] = -dv
    assert np.allclose(rows[K], want) and lb[K] == pytest.approx(-s_top - n @ v)


def test_the_chords_never_admit_an_unsafe_terminal_state():
    # any (d, s) meeting every row can still stop: d >= s^2 / (2 a) on [0, s_top]
    a, s_top, K = 0.8, 5.0, 8
    knots = np.linspace(0, s_top, K + 1)
    alpha = (knots[:-1] + knots[1:]) / (2 * a)
    beta = knots[:-1] * knots[1:] / (2 * a)
    s = np.linspace(0, s_top, 2001)
    d_min = np.max(alpha[:, None] * s[None, :] - beta[:, None], axis=0)  # the rows' least d
    assert np.all(d_min >= s ** 2 / (2 * a) - 1e-12)
    assert np.max(d_min - s ** 2 / (2 * a)) <= (s_top / K) ** 2 / (8 * a) + 1e-9  # docstring bound


def test_lag_model_reduces_to_the_paper_model_without_lag():
    A0, B0, C0 = design_model(0.1)
    A, B, C = design_model(0.1, np.zeros(3))  # tau = 0: the input acts at once
    assert np.allclose(A[:6, :6], A0) and np.allclose(B[:6], B0) and np.allclose(A[:6, 6:], 0)
    M = prediction_matrices(0.1, 20, np.array([0.4, 0.4, 0.0]))
    assert M["calA"].shape == (60, 12) and M["calB"].shape == (60, 60)
    assert np.array_equal(M["calB"] != 0, prediction_matrices(0.1, 20)["calB"] != 0)  # same sparsity


def test_lag_time_constant_is_kd_over_kp():
    assert lag_time_constants(env_config())[0] == pytest.approx(8.0 / 20.0)
    fast = env_config(vehicle={"attitude_kp_1_s2": 400.0, "attitude_kd_1_s": 40.0})
    assert lag_time_constants(fast)[0] == pytest.approx(0.1)
    assert lag_time_constants(env_config(), 0.3)[0] == 0.3


def test_lag_model_predicts_the_realized_thrust_one_step_ahead():
    env = gym.make("WaypointQuad-v0", config="configs/paper.yaml", reference_speed=4.0, dtype="float64")
    agent = MPCAgent.from_env(env, solver="daqp")
    cfg = env.unwrapped.config
    m, g = cfg.vehicle.mass_kg, np.array([0, 0, -cfg.vehicle.gravity_m_s2])
    e = np.exp(-0.1 / lag_time_constants(cfg)[:2])
    obs, _ = env.reset(seed=0)
    err_lag, err_none = [], []
    for _ in range(200):  # trajectory 1 at 4 m/s: the corners make the thrust swing
        f, _ = agent.predict(obs)
        a_now, u = realized_acceleration(obs, m, g), f / m + g
        obs, *_, info = env.step(f)
        real = info["thrust_realized_n"] / m + g
        err_lag.append((e * a_now[:2] + (1 - e) * u[:2]) - real[:2])
        err_none.append(u[:2] - real[:2])  # Assumption 2: f = f_bar at once
    rms_lag = np.sqrt(np.mean(np.square(err_lag)))
    rms_none = np.sqrt(np.mean(np.square(err_none)))
    assert rms_lag < 0.08  # m/s^2, stated tolerance (measured 0.034)
    assert rms_lag < 0.25 * rms_none  # measured 0.37 without the lag


def _fly_to_cube_beyond_the_last_waypoint(**mpc):
    env = gym.make("WaypointQuad-v0", waypoints=[[0, 0, 5], [12, 0, 5]], reference_speed=4.0,
                   dtype="float64", obstacle={"box_min_m": [13.0, -0.75, 4.25],
                                              "box_max_m": [14.5, 0.75, 5.75]})
    agent = MPCAgent.from_env(env, avoidance="predictive", solver="daqp", **mpc)
    obs, _ = env.reset(seed=0)
    inside, x_max = 0, 0.0
    for _ in range(300):
        a, _ = agent.predict(obs)
        obs, _, term, trunc, info = env.step(a)
        inside += int(info["inside_obstacle_steps"])
        x_max = max(x_max, float(info["position"][0]))
    return inside, x_max


@pytest.mark.slow
def test_cube_one_metre_past_the_last_waypoint_old_mode_enters_new_mode_stops_short():
    inside_old, _ = _fly_to_cube_beyond_the_last_waypoint(**OLD)
    assert inside_old > 0  # the 0.2 predictive mode overshoots into it
    for mpc in ({}, {"speed_governor": False}):  # the terminal rows alone suffice here too
        inside, x_max = _fly_to_cube_beyond_the_last_waypoint(**mpc)
        assert inside == 0 and x_max < 13.0, mpc


def test_governor_slows_only_where_the_ray_meets_the_obstacle():
    cube_n = np.vstack([np.eye(3), -np.eye(3)])
    cube_o = np.r_[[14.5, 0.75, 5.75], [-13.0, 0.75, -4.25]]
    w = np.array([12.0, 0, 5])
    v_end = overshoot_speed(np.zeros(3) + [0, 0, 5], w, cube_n, cube_o, 0.5, 4.0, 0.5)
    assert v_end == pytest.approx(np.sqrt(2 * 0.5 * (1.0 - 0.5 - 0.1)))  # D = 1 m - margin
    away = overshoot_speed(np.array([12.0, -8, 5]), w, cube_n, cube_o, 0.5, 4.0, 0.5)
    assert away == 4.0  # approaching along +y: the ray misses the cube
    start = np.array([0.0, 0, 5])
    ref = polyline_reference(start, [w], 4.0, 0.1, 60, v_end, 0.5)
    pts = np.vstack([start, ref])
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1) / 0.1  # reference speeds, m/s
    s_before = np.linalg.norm(pts[:-1] - start, axis=1)  # arc length at each step's start
    profile = np.minimum(4.0, np.sqrt(v_end ** 2 + 2 * 0.5 * (12.0 - s_before)))
    moving = steps > 1e-12
    assert np.all(steps[moving] <= profile[moving] + 1e-9)  # never faster than the braking profile
    assert np.all(np.diff(steps[moving]) <= 1e-9)  # slows monotonically into the waypoint
    assert np.allclose(ref[-1], w)  # and arrives
    free = polyline_reference(start, [w], 4.0, 0.1, 20)  # no cap: v_ref T spacing, as eq. (33)
    assert np.allclose(np.linalg.norm(np.diff(np.vstack([start, free]), axis=0), axis=1)[:3], 0.4)


def test_overshoot_metric_on_a_hand_made_path():
    w = np.array([[0.0, 0, 0], [10, 0, 0], [10, 10, 0]])
    pos = np.array([[5.0, 0, 0], [10.5, 0, 0], [11.2, 3, 0], [10, 10, 0], [10.4, 10.8, 0]])
    index = np.array([1, 2, 2, 2, 2])
    last = np.array([False, False, False, True, True])
    worst, final = overshoot(pos, index, last, w)
    assert worst == pytest.approx(1.2)  # 1.2 m past w(2) along +x, after switching to w(3)
    assert final == pytest.approx(0.8)  # 0.8 m past w(3) along +y during the hold


def test_new_config_keys_are_validated():
    for bad in ({"braking_fraction": 0.0}, {"braking_fraction": 1.5}, {"terminal_segments": 0},
                {"lag_time_constant_s": -1.0}, {"lag_model": "yes"}, {"governor_margin_m": -1}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            MPCConfig(**bad).validate()
