"""The MPC's parts for the real world (agents/mpc/agent.py): the delay predicted over exactly,
the measurement filter's noise reduction, the disturbance estimate's convergence, and which mode
turns which on by default."""

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from agents import MPCAgent
from agents.mpc.model import kalman_gain
from wpmpc_gym import observation as ob

STILL = dict(obstacle=None, waypoints=[[0, 0, 5], [10, 0, 5]], dtype="float64", time_limit_s=20.0)


def test_the_delay_is_predicted_over_with_the_inputs_in_flight():
    env = gym.make("WaypointQuad-v0", **STILL, action_delay_steps=2)
    mpc = MPCAgent.from_env(env, delay_compensation=True, lag_model=False)  # paper mode, double integrator
    assert mpc.delay == 2
    obs, _ = env.reset(seed=0)
    mpc.predict(obs)  # builds the per-env state
    u1, u2 = np.array([0.4, -0.2, 0.1]), np.array([-0.3, 0.5, 0.0])
    mpc._sent[0] = [u1, u2]
    o = obs.astype(float).copy()
    z = np.r_[np.zeros(6), o[ob.OBS_POSITION]]  # at rest: no increments
    u_prev = o[ob.OBS_PREV_THRUST] / mpc.mass + mpc.g  # hover: 0
    z2, up, o2 = mpc._over_the_delay(0, o, z, u_prev)
    T, r0 = mpc.T, o[ob.OBS_POSITION]
    r1, v1 = r0 + 0.5 * T * T * u1, T * u1
    r2, v2 = r1 + T * v1 + 0.5 * T * T * u2, v1 + T * u2
    np.testing.assert_allclose(o2[ob.OBS_POSITION], r2, atol=1e-12)
    np.testing.assert_allclose(o2[ob.OBS_VELOCITY], v2, atol=1e-12)
    np.testing.assert_allclose(up, u2)
    np.testing.assert_allclose(o2[ob.OBS_PREV_THRUST], mpc.mass * (u2 - mpc.g))


def test_the_predictive_mode_compensates_the_envs_delays_and_the_paper_mode_stays_literal():
    env = gym.make("WaypointQuad-v0", **STILL, action_delay_steps=1, observation_delay_steps=2,
                   sensor_noise="nominal")
    pred = MPCAgent.from_env(env, avoidance="predictive")
    paper = MPCAgent.from_env(env)
    assert pred.delay == 3 and pred.filtering and not pred.estimate
    assert paper.delay == 0 and not paper.filtering and not paper.estimate
    clean = MPCAgent.from_env(gym.make("WaypointQuad-v0", **STILL), avoidance="predictive")
    assert clean.delay == 0 and not clean.filtering  # nothing declared: nothing changes


def test_the_measurement_filter_cuts_the_noise_of_a_steady_flight():
    T, sp, sv = 0.1, 0.05, 0.1
    K = kalman_gain(T, sp, sv, 0.5)
    assert K.shape == (2, 2) and np.all(np.linalg.eigvals(np.eye(2) - K) > 0)
    rng = np.random.default_rng(0)
    x, est, errs_m, errs_f = np.array([0.0, 1.0]), None, [], []
    A = np.array([[1.0, T], [0.0, 1.0]])
    for _ in range(3000):
        x = A @ x  # constant velocity: the filter's model with a = 0
        meas = x + rng.normal(0, [sp, sv])
        est = meas.copy() if est is None else A @ est
        est = est + K @ (meas - est)
        errs_m.append(meas - x)
        errs_f.append(est - x)
    m, f = np.std(errs_m[100:], axis=0), np.std(errs_f[100:], axis=0)
    assert f[0] < 0.7 * m[0] and f[1] < 0.5 * m[1]


def test_the_disturbance_estimate_converges_to_a_constant_push():
    push = np.array([0.4, -0.3, 0.0])
    env = gym.make("WaypointQuad-v0", **STILL, disturbance_force_n=push.tolist())
    mpc = MPCAgent.from_env(env, avoidance="predictive", disturbance_estimate=True)
    obs, _ = env.reset(seed=0)
    for _ in range(60):
        obs, *_ = env.step(mpc.predict(obs)[0])
    np.testing.assert_allclose(mpc.disturbance(0), push / 1.0, atol=0.05)  # f_d / m, m = 1 kg


def test_the_robustness_study_flies_a_cell_and_draws_its_report(tmp_path):
    from experiments.studies import robustness as study

    line = study.trial("delay 1 step", 2, {}, workers=1)
    assert "success 2 / 2" in line
    # the report from two agents' episode files of two cells
    import csv

    cols = ["cell", "waypoints_reached", "n_waypoints", "collision", "position_box_violations", "cross_track_rms_m"]
    for folder in ("mpc_predictive", "ppo"):
        (tmp_path / folder).mkdir()
        with open(tmp_path / folder / "episodes.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for cell, ok in (("nominal", 3), ("push 1.0 N", 1)):
                w.writerow([cell, ok, 3, "no", 0, 0.5])  # booleans as the evaluation writes them
                w.writerow([cell, 3, 3, "no", 0, 0.4])
    text = study.report(tmp_path, [("mpc_predictive", "MPC"), ("ppo", "PPO")])
    assert "| push 1.0 N | 50 [" in text and (tmp_path / "robustness.png").exists()


def test_the_thrust_authority_study_writes_its_table(tmp_path):
    from experiments.studies import thrust_authority

    out = tmp_path / "t.md"
    thrust_authority.main(["--missions", "1", "--out", str(out), "--grid", str(tmp_path / "none")])
    text = out.read_text()
    assert text.count("| nominal |") == 2 and text.count("| push 1.0 N |") == 2


def test_the_push_read_back_is_the_one_the_grid_flew():
    """The authority table resets the push 1.0 N cell's env with a mission's seed: that env is
    the one the evaluation builds from the grid's scenario file, so the push is the flown one."""
    import gymnasium as gym

    from experiments.evaluation.scenarios import load_scenarios
    from experiments.studies.thrust_authority import push_authority_left

    base, scenarios, _ = load_scenarios("configs/scenarios/robustness.yaml")
    cell = [sc for sc in scenarios if sc.labels.get("cell") == "push 1.0 N"][:3]
    for sc in cell:
        env = gym.make("WaypointQuad-v0", config=str(base), **sc.env, vehicle=sc.vehicle)
        _, info = env.reset(seed=sc.seed)
        push = np.asarray(info["push_n"])
        assert np.hypot(push[0], push[1]) == pytest.approx(1.0)
        assert push_authority_left(sc.seed) == 1.0 - np.max(np.abs(push[:2]))


def test_the_robustness_report_counts_collisions(tmp_path):
    """episodes.csv writes booleans as yes/no: the grid's rates read them as such (its first
    version compared them with "True" and counted no collision at all)."""
    from experiments.studies.robustness import rates, read

    head = "cell,seed,waypoints_reached,n_waypoints,collision,position_box_violations,cross_track_rms_m\n"
    rows = ["a,1,3,3,no,0,0.1", "a,2,3,3,yes,0,0.1", "a,3,2,3,no,1,0.1", "a,4,3,3,no,0,0.1"]
    (tmp_path / "episodes.csv").write_text(head + "\n".join(rows) + "\n")
    r = rates(read(tmp_path)["a"])
    assert r["success"][0] == 50.0 and r["collided"][0] == 25.0 and r["left box"][0] == 25.0
    (tmp_path / "episodes.csv").write_text(head + "a,1,3,3,False,0,0.1\n")  # not the CSV's format
    with pytest.raises(ValueError, match="collision"):
        read(tmp_path)
