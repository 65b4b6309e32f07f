"""The real world's features (wpmpc_gym.realism), each against a plain reference: body drag by
hand, the Dryden filter's spectrum against its stated PSD, the delays exact, the sensor noise's
statistics, the randomized vehicle's draws; the batched env equal to the single env per vehicle
with all of them on; bad configs refused by name."""

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.signal import welch

import wpmpc_gym  # noqa: F401
from wpmpc_gym import dynamics, realism
from wpmpc_gym.config import ConfigError, env_config
from wpmpc_gym.vector_env import WaypointQuadVectorEnv

STILL = dict(obstacle=None, waypoints=[[0, 0, 5], [10, 0, 5]], dtype="float64", time_limit_s=5.0)
DRAG = {"drag_coefficients_n_s_m": [0.3, 0.4, 0.1]}
ALL_ON = dict(vehicle_randomization={"mass_kg": [0.8, 1.2], "inertia_kg_m2": [0.9, 1.1],
                                     "motor_time_constant_s": [1.0, 3.0]},
              wind={"mean_speed_m_s": [0.0, 2.0], "turbulence": "moderate"}, vehicle=DRAG,
              sensor_noise="nominal", action_delay_steps=1, observation_delay_steps=1)
HOVER = np.array([0.0, 0.0, 9.81])


def _quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _rot(q):
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def test_body_drag_is_minus_R_D_RT_times_the_air_velocity():
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, v, w, D = _quat(rng), rng.normal(size=3), rng.normal(size=3), rng.uniform(0, 1, 3)
        got = dynamics._drag(*v, *q, (*w, *D))
        R = _rot(q)
        np.testing.assert_allclose(got, -R @ np.diag(D) @ R.T @ (v - w), rtol=1e-12, atol=1e-14)


def test_a_level_hovering_vehicle_relaxes_to_the_wind_exponentially():
    # level, thrust = weight: m v' = -D (v - w) per axis, v(t) = w + (v0 - w) exp(-D t / m)
    env = gym.make("WaypointQuad-v0", **STILL, vehicle=DRAG, wind={"mean_m_s": [1.0, -0.5, 0.0]})
    env.reset(seed=0)
    core = env.unwrapped._core
    core.vehicles.state[0, 3:6] = v0 = np.array([0.5, 0.5, 0.2])
    _, _, _, _, info = env.step(HOVER)
    t, D, w = 0.1, np.array([0.3, 0.4, 0.1]), np.array([1.0, -0.5, 0.0])
    np.testing.assert_allclose(info["velocity"], w + (v0 - w) * np.exp(-D * t / 1.0), atol=2e-4)
    np.testing.assert_array_equal(info["wind_m_s"], w)


def test_the_dryden_filter_has_its_stated_variance_and_spectrum():
    T, V, n = 0.1, 3.0, 2 ** 17
    Ad, Ld, C, Lp = realism.dryden_discrete("moderate", 5.0, V, T)
    L, sig = realism.dryden_scales("moderate", 5.0)
    rng = np.random.default_rng(1)
    x = Lp @ rng.normal(size=5)
    e = rng.normal(size=(n, 5))
    out = np.empty((n, 3))
    for k in range(n):
        x = Ad @ x + Ld @ e[k]
        out[k] = C @ x
    np.testing.assert_allclose(out.std(axis=0), sig, rtol=0.06)
    for comp in range(3):
        f, p = welch(out[:, comp], fs=1.0 / T, nperseg=2048)  # one-sided, per Hz
        omega, phi = 2 * np.pi * f, p / (2 * np.pi)  # per rad/s
        band = (omega > 0.05) & (omega < 0.2 * np.pi / T)  # well below Nyquist (aliasing small)
        ref = realism.dryden_psd(omega[band], L[comp], sig[comp], V, comp == 0)
        ratio = phi[band] / ref
        assert abs(np.median(ratio) - 1.0) < 0.1, (comp, np.median(ratio))
        # the shape, not only the level: the PSD falls by the stated factor across the band
        lo, hi = slice(0, 10), slice(-10, None)
        assert abs(np.log(phi[band][lo].mean() / phi[band][hi].mean())
                   - np.log(ref[lo].mean() / ref[hi].mean())) < 0.25


def test_the_dryden_scales_follow_mil_f_8785c_at_low_altitude():
    L, sig = realism.dryden_scales("light", 20 * 0.3048)  # h = 20 ft
    h = 20.0
    base = 0.177 + 0.000823 * h
    np.testing.assert_allclose(L, np.array([h / base ** 1.2, h / base ** 1.2, h]) * 0.3048)
    np.testing.assert_allclose(sig[2], 0.1 * 15 * 0.514444, rtol=1e-3)  # 0.1 W20, W20 = 15 kn
    np.testing.assert_allclose(sig[0], sig[2] / base ** 0.4)


def _open_loop(env, actions, seed=3):
    obs, info0 = env.reset(seed=seed)
    out = [(obs, info0)]
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, info))
    return out


def test_the_action_delay_applies_each_action_exactly_d_steps_late():
    rng = np.random.default_rng(2)
    acts = [HOVER + np.r_[rng.uniform(-0.9, 0.9, 2), rng.uniform(-1, 1)] for _ in range(12)]
    late = _open_loop(gym.make("WaypointQuad-v0", **STILL, action_delay_steps=2), acts)
    for k in range(12):
        applied = late[k + 1][1]["thrust_commanded_n"]
        np.testing.assert_array_equal(applied, HOVER if k < 2 else acts[k - 2])
    # and the flight equals the undelayed flight of the shifted sequence
    now = _open_loop(gym.make("WaypointQuad-v0", **STILL), [HOVER, HOVER] + acts[:10])
    for k in range(12):
        np.testing.assert_array_equal(late[k + 1][1]["position"], now[k + 1][1]["position"])


def test_the_observation_delay_returns_the_observation_of_d_steps_ago():
    rng = np.random.default_rng(3)
    acts = [HOVER + np.r_[rng.uniform(-0.9, 0.9, 2), 0.0] for _ in range(10)]
    for obs_kind in ("paper", "rl"):
        kw = dict(STILL, observation=obs_kind)
        old = _open_loop(gym.make("WaypointQuad-v0", **kw, observation_delay_steps=2), acts)
        now = _open_loop(gym.make("WaypointQuad-v0", **kw), acts)
        for k in range(11):
            np.testing.assert_array_equal(old[k][0], now[max(k - 2, 0)][0])
            np.testing.assert_array_equal(old[k][1]["position"], now[k][1]["position"])


def test_sensor_noise_perturbs_the_observation_only_with_its_stated_statistics():
    std = {"position_m": 0.1, "velocity_m_s": 0.2, "attitude_rad": 0.0, "body_rate_rad_s": 0.05}
    long = {**STILL, "time_limit_s": 200.0}
    noisy = gym.make("WaypointQuad-v0", **long,
                     sensor_noise={"std": std, "bias_std": {"position_m": 0.5, "velocity_m_s": 0.0,
                                                            "attitude_rad": 0.0, "body_rate_rad_s": 0.0}})
    clean = gym.make("WaypointQuad-v0", **long)
    acts = [HOVER] * 1500
    a, b = _open_loop(noisy, acts), _open_loop(clean, acts)
    bias = a[0][1]["sensor_bias"]
    err_p = np.array([o[:3] - i["position"] for o, i in a[1:]])
    err_v = np.array([o[3:6] - i["velocity"] for o, i in a[1:]])
    np.testing.assert_allclose(err_p.std(axis=0), 0.1, rtol=0.08)
    np.testing.assert_allclose(err_p.mean(axis=0), bias[:3], atol=0.012)  # the episode's bias
    np.testing.assert_allclose(err_v.std(axis=0), 0.2, rtol=0.08)
    # the truth is the noise-free flight, bit for bit (noise enters the observation only)
    for (_, ia), (_, ib) in zip(a, b):
        np.testing.assert_array_equal(ia["position"], ib["position"])
    # the derived entries follow the measured position: the waypoint vector of the rl layout
    # and the paper's vector to the obstacle (its nearest point seen from the measured position)
    box = gym.make("WaypointQuad-v0", **{**STILL, "obstacle": {"box_min_m": [2, -1, 4], "box_max_m": [3, 1, 6]}},
                   sensor_noise={"scale": 1.0})
    obs, _ = box.reset(seed=0)
    to = obs[25:28]
    p = obs[0:3]
    assert np.isclose(p[0] + to[0], 2.0) and np.isclose(p[1] + to[1], np.clip(p[1], -1, 1))


def test_vehicle_randomization_draws_in_range_flies_the_drawn_vehicle_and_keeps_the_nominal_action_map():
    env = gym.make("WaypointQuad-v0", **STILL, normalize_actions=True,
                   vehicle_randomization={"mass_kg": [1.4, 1.5], "arm_length_m": [0.9, 1.1]})
    obs, info = env.reset(seed=0)
    m = info["vehicle_mass_kg"]
    assert 1.4 <= m <= 1.5 and 0.18 <= info["vehicle_arm_length_m"] <= 0.22
    # action 0 is the nominal hover thrust (1 kg): the heavier drawn vehicle sinks at about
    # g (1 - 1 / m)
    for _ in range(5):
        obs, _, _, _, i = env.step(np.zeros(3))
    np.testing.assert_allclose(i["thrust_commanded_n"], HOVER, atol=1e-9)
    assert i["velocity"][2] == pytest.approx(-9.81 * (1 - 1 / m) * 0.5, rel=0.05)
    _, info2 = env.reset(seed=1)
    assert info2["vehicle_mass_kg"] != m  # drawn per episode


def test_the_batched_env_equals_the_single_env_per_vehicle_with_every_feature_on():
    n, steps = 4, 25
    kw = dict(random_mission=True, observation="rl", normalize_actions=True, dtype="float64", **ALL_ON)
    vec = WaypointQuadVectorEnv(n, **kw)
    singles = [gym.make("WaypointQuad-v0", **kw) for _ in range(n)]
    ov, iv = vec.reset(seed=[10 + i for i in range(n)])
    rng = np.random.default_rng(4)
    acts = rng.uniform(-0.5, 0.5, (steps, n, 3))
    os_ = []
    for i, e in enumerate(singles):
        o, inf = e.reset(seed=10 + i)
        os_.append(o)
        assert inf["vehicle_mass_kg"] == iv["vehicle_mass_kg"][i]
        np.testing.assert_array_equal(inf["wind_mean_m_s"], iv["wind_mean_m_s"][i])
    np.testing.assert_array_equal(ov, np.array(os_))
    for k in range(steps):
        ov, rv, tv, trv, infv = vec.step(acts[k])
        for i, e in enumerate(singles):
            o, r, t, tr, inf = e.step(acts[k, i])
            np.testing.assert_array_equal(o, ov[i])
            assert r == rv[i]
            np.testing.assert_array_equal(inf["wind_m_s"], infv["wind_m_s"][i])
    assert np.any(infv["wind_m_s"] != 0)


def test_turning_one_feature_on_leaves_the_others_draws_alone():
    acts = [HOVER] * 20
    base = dict(STILL, vehicle=DRAG, wind={"mean_m_s": [1.0, 0, 0], "turbulence": "light"})
    a = _open_loop(gym.make("WaypointQuad-v0", **base), acts)
    b = _open_loop(gym.make("WaypointQuad-v0", **base, sensor_noise="nominal"), acts)
    for (_, ia), (_, ib) in zip(a[1:], b[1:]):
        np.testing.assert_array_equal(ia["wind_m_s"], ib["wind_m_s"])
        np.testing.assert_array_equal(ia["position"], ib["position"])


def test_the_defaults_draw_nothing_more_and_take_the_drag_free_physics():
    cfg = env_config()
    assert cfg.realism == (None, None, None)
    env = gym.make("WaypointQuad-v0")
    _, info = env.reset(seed=0)
    assert set(info) == {"position", "velocity", "waypoint_index"}
    assert not env.unwrapped._core._air_model


@pytest.mark.parametrize("kw, match", [
    (dict(wind={"mean_m_s": [1, 0, 0]}), "drag"),
    (dict(wind={"turbulence": "gale"}, vehicle=DRAG), "turbulence"),
    (dict(wind={"mean_m_s": [1, 0, 0], "mean_speed_m_s": [0, 1]}, vehicle=DRAG), "not both"),
    (dict(vehicle_randomization={"gravity_m_s2": [0.9, 1.1]}), "cannot scale"),
    (dict(vehicle_randomization={"mass_kg": [1.2, 0.8]}), "mass_kg"),
    (dict(sensor_noise={"std": {"position_m": -1}}), "position_m"),
    (dict(sensor_noise="loud"), "sensor_noise"),
    (dict(action_delay_steps=4), "action_delay_steps"),
    (dict(observation_delay_steps=1.5), "observation_delay_steps"),
    (dict(vehicle={"drag_coefficients_n_s_m": [0.1, -0.1, 0]}), "drag_coefficients"),
])
def test_bad_realism_configs_are_refused_by_name(kw, match):
    with pytest.raises(ConfigError, match=match):
        env_config(**kw)


def test_wind_push_and_randomization_are_mission_keys_and_the_sensor_and_delays_are_not():
    env = gym.make("WaypointQuad-v0", **STILL, vehicle=DRAG)
    _, info = env.reset(seed=0, options={"wind": {"mean_m_s": [0.5, 0, 0]}, "push_force_n": 0.3,
                                         "vehicle_randomization": {"mass_kg": [1.1, 1.2]}})
    assert np.allclose(info["wind_mean_m_s"], [0.5, 0, 0]) and np.isclose(np.linalg.norm(info["push_n"]), 0.3)
    assert 1.1 <= info["vehicle_mass_kg"] <= 1.2
    for key, value in (("action_delay_steps", 1), ("sensor_noise", "nominal")):
        with pytest.raises(ConfigError, match="gym.make"):
            env.reset(options={key: value})
    assert math.isfinite(float(env.step(HOVER)[1]))


def test_the_randomized_parameter_row_is_the_drawn_vehicles():
    from wpmpc_gym.vehicle import param_vector

    cfg = env_config(vehicle_randomization={k: [0.7, 1.3] for k in realism.RANDOMIZABLE})
    rnd = cfg.realism[0]
    vehicle, changes = rnd.draw(np.random.default_rng(5), cfg.vehicle)
    np.testing.assert_allclose(rnd.param_row(param_vector(cfg.vehicle), changes), param_vector(vehicle),
                               rtol=1e-15)


def test_the_realism_benchmark_runs_quick(capsys):
    from benchmarks import realism as bench

    bench.main(["--quick", "--vehicles", "16"])
    assert "Ratio on / off" in capsys.readouterr().out


def test_the_push_has_its_size_in_a_drawn_horizontal_direction_and_is_the_last_draw():
    env = gym.make("WaypointQuad-v0", random_mission=True, mission_options={"p_disturbance": 0.0},
                   push_force_n=0.8)
    plain = gym.make("WaypointQuad-v0", random_mission=True, mission_options={"p_disturbance": 0.0})
    dirs = []
    for seed in range(6):
        _, info = env.reset(seed=seed)
        _, info0 = plain.reset(seed=seed)
        p = info["push_n"]
        assert p[2] == 0 and np.isclose(np.linalg.norm(p), 0.8)
        np.testing.assert_array_equal(info["position"], info0["position"])  # same mission and start
        np.testing.assert_array_equal(env.unwrapped._core.routes.disturbance[0], p)
        dirs.append(math.atan2(p[1], p[0]))
    assert np.ptp(dirs) > 1.0


@pytest.mark.parametrize("kw, match", [
    (dict(push_force_n=1.5), "push_force_n"),
    (dict(push_force_n=-0.1), "push_force_n"),
    (dict(vehicle_randomization={"mass_kg": [1.0, 2.1]}), "cannot hover"),
    (dict(vehicle_randomization={"motor_time_constant_s": [1.0, 50.0]}), "stable range"),
])
def test_pushes_and_randomized_vehicles_beyond_the_vehicles_limits_are_refused(kw, match):
    with pytest.raises(ConfigError, match=match):
        env_config(**kw)
