"""The paper's MPC: condensed model, QP accuracy, constraints, face rule, closed loop, SB3 API."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import wpmpc_gym  # noqa: F401
from agents.mpc import CondensedMPC, MPCAgent, MPCConfig, prediction_matrices, reference, select_face
from wpmpc_gym.obstacle import Polytope

T, N = 0.1, 20
BOX = (np.full(3, -5.0), np.full(3, 50.0))
FBOX = (np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]))


def test_condensed_matrices_equal_a_rollout_of_the_incremental_model():
    M = prediction_matrices(T, N)
    rng = np.random.default_rng(0)
    z = rng.normal(size=9)
    dU = rng.normal(size=3 * N)
    zk, Y = z.copy(), []
    for i in range(N):
        zk = M["At"] @ zk + M["Bt"] @ dU[3 * i:3 * i + 3]  # eq. (11)
        Y.append(M["Ct"] @ zk)  # eq. (12)
    assert np.allclose(M["calA"] @ z + M["calB"] @ dU, np.concatenate(Y), atol=1e-12)
    # and the incremental model matches the double integrator of eqs. (8)-(10)
    A = np.block([[np.eye(3), T * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
    B = np.vstack([0.5 * T * T * np.eye(3), T * np.eye(3)])
    u_prev, x_prev = rng.normal(size=3), rng.normal(size=6)
    x = A @ x_prev + B @ u_prev  # a consistent history
    u = u_prev + dU[:3]
    z1 = M["At"] @ np.r_[x - x_prev, x[:3]] + M["Bt"] @ dU[:3]
    assert np.allclose(z1[6:], (A @ x + B @ u)[:3])
    assert np.allclose(M["TN"][3 * 4:3 * 5] @ dU, dU[:15].reshape(5, 3).sum(0))  # eq. (27)


def test_reference_eqs_33_34():
    y, w = np.zeros(3), np.array([1.0, 0, 0])
    ref = reference(y, w, 3.0, T, N, hold=False)
    assert np.allclose(ref[0], [0.3, 0, 0]) and np.allclose(ref[2], [0.9, 0, 0])
    assert np.allclose(ref[3:], w)  # never past the waypoint
    assert np.allclose(reference(y, w, 3.0, T, N, hold=True), w)


def _random_instance(rng):
    y = rng.uniform(0, 20, size=3)
    z = np.r_[rng.normal(scale=0.05, size=6), y]
    u_prev = rng.uniform(FBOX[0], FBOX[1]) + np.array([0, 0, -9.81])
    ybar = y + np.cumsum(rng.normal(scale=0.4, size=(N, 3)), axis=0)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    th = float(n @ y - rng.uniform(0.5, 2.0))  # vehicle 0.5-2 m outside the face
    planes = (np.broadcast_to(n, (N, 3)), np.full(N, th))  # the paper's one face on every step
    return z, u_prev, ybar, planes




def test_osqp_and_daqp_agree_on_random_feasible_instances():
    rng = np.random.default_rng(1)
    osqp_m = CondensedMPC(MPCConfig(solver="osqp"), T, 1.0, 9.81, *BOX, *FBOX)
    daqp_m = CondensedMPC(MPCConfig(solver="daqp"), T, 1.0, 9.81, *BOX, *FBOX)
    worst = 0.0
    for _ in range(30):
        args = _random_instance(rng)
        sa, sb = osqp_m.solve(*args), daqp_m.solve(*args)
        assert sa.status == sb.status == "optimal"
        worst = max(worst, np.abs(sa.dU[:3] - sb.dU[:3]).max())
        # feasibility of both solutions (optimality: test_qp_solution_satisfies_kkt_conditions)
        for dU, Y in ((sa.dU, sa.Y), (sb.dU, sb.Y)):
            z, u_prev, ybar, (ns, ths) = args
            n, th = ns[0], ths[0]
            assert np.all(Y @ n >= th - 1e-4)  # face, eq. (23)
            U = u_prev + dU.reshape(N, 3).cumsum(0)  # eq. (27)
            assert np.all(U >= FBOX[0] - 9.81 * np.eye(3)[2] - 1e-4)
            assert np.all(U <= FBOX[1] - 9.81 * np.eye(3)[2] + 1e-4)
            assert np.all(Y >= BOX[0] - 1e-4) and np.all(Y <= BOX[1] + 1e-4)
    assert worst < 1e-3  # m/s^2 = N for the 1 kg vehicle


def test_qp_solution_satisfies_kkt_conditions():
    """DAQP's solution checked directly: stationarity with its multipliers, complementarity."""
    import daqp

    rng = np.random.default_rng(2)
    m = CondensedMPC(MPCConfig(solver="daqp"), T, 1.0, 9.81, *BOX, *FBOX)
    z, u_prev, ybar, planes = _random_instance(rng)
    dU = m.solve(z, u_prev, ybar, planes).dU
    face = (planes[0][0], planes[1][0])
    # rebuild the vectors exactly as CondensedMPC does and call DAQP independently (cold)
    q = m._qz @ z - m._qy @ ybar.ravel()
    A = m.hard.A
    Az = m.calA @ z
    lb = np.r_[m.rmin_N - Az, face[1] - Az.reshape(N, 3) @ face[0], m.umin_N - np.tile(u_prev, N)]
    ub = np.r_[m.rmax_N - Az, np.full(N, 1e30), m.umax_N - np.tile(u_prev, N)]
    x, _, flag, info = daqp.solve(m.H, q, A, ub, lb, primal_tol=1e-10)
    lam = np.asarray(info["lam"])
    assert flag == 1
    assert np.abs(m.H @ x + q + A.T @ lam).max() < 1e-8  # stationarity
    r = A @ x
    assert np.all(r >= lb - 1e-8) and np.all(r <= ub + 1e-8)  # primal feasibility
    act = np.abs(lam) > 1e-9
    assert np.all(np.minimum(np.abs(r - lb), np.abs(r - ub))[act] < 1e-7)  # complementarity
    assert np.abs(x - dU).max() < 1e-6


def test_face_selection_rule():
    cube = Polytope.box([0, 0, 0], [1, 1, 1])
    nm, off = cube.normals, cube.offsets  # faces: +x, +y, +z, -x, -y, -z
    r, w = np.array([-0.5, 0.5, 0.5]), np.array([-3.0, 5.0, 0.5])
    assert select_face(r, w, nm, off, cube.distance(r), beta=0.1) == (-1, "beyond_beta")
    f, why = select_face(r, w, nm, off, cube.distance(r), beta=1.0)
    assert why == "qualified" and f == 3  # -x face holds both; +y holds w only
    # two qualifying faces: max margin picks the one with more room for both points
    r2, w2 = np.array([-0.3, 1.8, 0.5]), np.array([-2.0, 1.2, 0.5])
    f2, _ = select_face(r2, w2, nm, off, cube.distance(r2), beta=2.0)
    assert f2 == 3  # -x: min(0.3, 2.0) = 0.3 > +y: min(0.8, 0.2) = 0.2
    f3, _ = select_face(r2, w2, nm, off, cube.distance(r2), beta=2.0, face_rule="nearest")
    assert f3 == 1  # the nearest point lies on +y (0.8 > 0.3)
    # none qualifies: waypoint behind the cube
    r4, w4 = np.array([-0.5, 0.5, 0.5]), np.array([2.0, 0.5, 0.5])
    assert select_face(r4, w4, nm, off, 0.5, beta=1.0) == (3, "no_face")
    assert select_face(r4, w4, nm, off, 0.5, beta=1.0, no_face_rule="ignore") == (-1, "no_face")
    assert select_face(np.full(3, 0.5), w4, nm, off, 0.0, beta=1.0) == (-1, "inside")


def _fly(env, agent, steps=400):
    obs, _ = env.reset(seed=0)
    agent.reset()
    path, infos = [obs[:3]], []
    for _ in range(steps):
        a, _ = agent.predict(obs)
        obs, r, term, trunc, info = env.step(a)
        path.append(obs[:3])
        infos.append(info)
        if term or trunc:
            break
    return np.array(path), infos


@pytest.mark.parametrize("solver", ["osqp", "daqp"])
def test_closed_loop_trajectory_1_reaches_every_waypoint_and_holds(solver):
    env = gym.make("WaypointQuad-v0", obstacle=None)
    agent = MPCAgent.from_env(env, solver=solver)
    path, infos = _fly(env, agent)
    assert infos[-1]["waypoints_reached"] == 4 and infos[-1]["last_waypoint_reached"]
    # Cruise at about v_ref on the long leg w(3) -> w(4). (The corners are slow: the +-1 N
    # horizontal thrust box brakes at 1 m/s^2, so the mean speed over the route is far lower.)
    cruise = [i["speed"] for i in infos if i["waypoint_index"] == 3 and 12 < i["position"][0] < 20]
    assert len(cruise) > 10 and abs(np.median(cruise) - 3.0) < 0.3
    assert np.linalg.norm(path[-50:] - [25, 5, 5], axis=1).max() < 0.5  # holds the last one
    assert agent.counters[0]["optimal"] == len(infos)


def test_normalized_action_env_gets_the_same_flight():
    a_env = gym.make("WaypointQuad-v0", obstacle=None, time_limit_s=5.0)
    b_env = gym.make("WaypointQuad-v0", obstacle=None, time_limit_s=5.0, normalize_actions=True)
    pa, _ = _fly(a_env, MPCAgent.from_env(a_env, solver="daqp"))
    pb, _ = _fly(b_env, MPCAgent.from_env(b_env, solver="daqp"))
    assert np.abs(pa - pb).max() < 1e-6


def test_plan_is_exposed_and_respects_the_face():
    env = gym.make("WaypointQuad-v0", reference_speed=3.0, time_limit_s=12.0)
    agent = MPCAgent.from_env(env, solver="daqp", perception_radius_m=1.0)
    obs, _ = env.reset(seed=0)
    seen = False
    for _ in range(120):
        a, _ = agent.predict(obs)
        p = agent.last_plans[0]
        assert p.Y.shape == (N, 3) and p.Ybar.shape == (N, 3) and np.all(np.isfinite(p.Y))
        if p.face >= 0 and p.status == "optimal":
            seen = True
            m = env.unwrapped.mission.obstacle
            assert np.all(p.Y @ m.normals[p.face] >= m.offsets[p.face] - 1e-6)
        obs, *_ = env.step(a)
    assert seen


def test_evaluate_policy_on_a_vecenv_matches_single_envs():
    kw = dict(time_limit_s=6.0, random_mission=True)
    vec = make_vec_env("WaypointQuad-v0", n_envs=2, seed=10, env_kwargs=kw)
    agent = MPCAgent.from_env(vec, solver="daqp")
    rew_v, len_v = evaluate_policy(agent, vec, n_eval_episodes=2, return_episode_rewards=True)
    singles = []
    for i in range(2):
        env = make_vec_env("WaypointQuad-v0", n_envs=1, seed=10 + i, env_kwargs=kw)
        r, l = evaluate_policy(MPCAgent.from_env(env, solver="daqp"), env, n_eval_episodes=1,
                               return_episode_rewards=True)
        singles.append((r[0], l[0]))
    got = sorted(zip(rew_v, len_v))
    want = sorted(singles)
    assert [l for _, l in got] == [l for _, l in want]
    assert [r for r, _ in got] == pytest.approx([r for r, _ in want], rel=1e-9)


def test_predict_rejects_bad_observations():
    env = gym.make("WaypointQuad-v0")
    agent = MPCAgent.from_env(env, solver="daqp")
    obs, _ = env.reset(seed=0)
    bad = obs.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        agent.predict(bad)
    with pytest.raises(ValueError, match="entries"):
        agent.predict(obs[:-1])


def test_from_env_reads_the_mpc_section_of_the_env_config(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("mpc:\n  horizon: 12\n  perception_radius_m: 0.3\n")
    env = gym.make("WaypointQuad-v0", config=str(p))
    agent = MPCAgent.from_env(env, control_weight=5.0)
    assert (agent.cfg.horizon, agent.cfg.perception_radius_m, agent.cfg.control_weight) == (12, 0.3, 5.0)
    obs, _ = env.reset(seed=0)
    agent.predict(obs)
    assert agent.last_plans[0].Y.shape == (12, 3)
