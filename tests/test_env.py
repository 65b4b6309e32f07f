"""The Gymnasium env: API checks, seeding, eq. (35), actions, observation, render."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import wpmpc_gym  # noqa: F401
from wpmpc_gym import observation as layout
from wpmpc_gym.config import TRAJECTORY_1_M, ConfigError
from wpmpc_gym.mission import switch_waypoints


@pytest.mark.parametrize("kwargs", [{}, {"random_mission": True}, {"normalize_actions": True}])
def test_gymnasium_and_sb3_checkers_pass(kwargs):
    gym_check_env(gym.make("WaypointQuad-v0", **kwargs).unwrapped, skip_render_check=True)
    sb3_check_env(gym.make("WaypointQuad-v0", **kwargs), warn=False)


def test_make_without_import_and_with_kwargs():
    env = gym.make("wpmpc_gym:WaypointQuad-v0", waypoints=[[0, 0, 0], [8, 1, 5]],
                   reference_speed=4.0, obstacle=None, disturbance_force=[0, 0, 0])
    obs, _ = env.reset(seed=0)
    assert obs[layout.OBS_REFERENCE_SPEED] == 4.0 and obs[layout.OBS_HAS_OBSTACLE] == 0
    assert np.allclose(obs[layout.OBS_WAYPOINT], [8, 1, 5])  # start inside the ball of w(1)


def _rollout(seed, **kw):
    env = gym.make("WaypointQuad-v0", **kw)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    out = [obs]
    for _ in range(30):
        obs, *_ = env.step(env.action_space.sample() * 0 + rng.uniform([-1, -1, 8], [1, 1, 12]))
        out.append(obs)
    return np.array(out)


def test_same_seed_same_trajectory_to_the_bit():
    a = _rollout(7, random_mission=True, initial_position_noise_m=0.3)
    b = _rollout(7, random_mission=True, initial_position_noise_m=0.3)
    c = _rollout(8, random_mission=True, initial_position_noise_m=0.3)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_random_missions_are_valid_and_varied():
    env = gym.make("WaypointQuad-v0", random_mission=True)
    speeds, obstacles = [], 0
    for s in range(20):
        obs, _ = env.reset(seed=s)
        m = env.unwrapped.mission
        assert not np.any(m.obstacle.contains(m.waypoints)) if m.obstacle else True
        speeds.append(m.reference_speed)
        obstacles += m.obstacle is not None
    assert len(set(speeds)) == 20 and obstacles >= 12


def test_switching_follows_eq_35():
    w = np.zeros((1, 3, 3))
    w[0] = [[0, 0, 0], [10, 0, 0], [20, 0, 0]]
    idx, last = np.array([1]), np.array([False])
    n, lam = np.array([3]), np.array([0.5])
    assert not switch_waypoints(np.array([[9.49, 0, 0]]), w, n, idx, lam, last)[0] and idx[0] == 1
    assert switch_waypoints(np.array([[9.6, 0.2, 0.0]]), w, n, idx, lam, last)[0] and idx[0] == 2
    # once per instant: inside the ball of w(2) and w(3) at once still switches one step only
    assert idx[0] == 2 and not last[0]
    assert switch_waypoints(np.array([[20.0, 0.4, 0.0]]), w, n, idx, lam, last)[0]
    assert idx[0] == 2 and last[0]  # hold at the last waypoint
    assert not switch_waypoints(np.array([[20.0, 0.0, 0.0]]), w, n, idx, lam, last)[0]


def test_nan_action_raises_and_out_of_box_action_is_clipped():
    env = gym.make("WaypointQuad-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([0.0, np.nan, 9.0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.array([0.0, 9.0]))
    _, _, _, _, info = env.step(np.array([5.0, -5.0, 100.0]))
    assert info["action_clipped"] and np.allclose(info["thrust_commanded_n"], [1, -1, 20])


def test_normalized_actions_map_onto_the_thrust_box():
    env = gym.make("WaypointQuad-v0", normalize_actions=True)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([-1.0, 1.0, 0.0]))
    assert np.allclose(info["thrust_commanded_n"], [-1, 1, 9.81])  # 0 is hover
    _, _, _, _, info = env.step(np.array([0.5, -0.5, -0.5]))
    assert np.allclose(info["thrust_commanded_n"], [0.5, -0.5, 9.81 - 0.5 * (9.81 - 2)])
    _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.5]))
    assert np.allclose(info["thrust_commanded_n"], [0, 0, 9.81 + 0.5 * (20 - 9.81)])


def test_observation_layout():
    env = gym.make("WaypointQuad-v0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (layout.obs_dim(8),) == env.observation_space.shape
    assert np.allclose(obs[layout.OBS_WAYPOINT], TRAJECTORY_1_M[1])
    assert np.allclose(obs[layout.OBS_NEXT_WAYPOINT], TRAJECTORY_1_M[2])
    assert np.allclose(obs[layout.OBS_PREV_THRUST], [0, 0, 9.81])
    faces = obs[layout.OBS_FACES:].reshape(8, 4)
    assert np.allclose(faces[:6, 3], [11.2, 3.3, 5.75, -9.7, -1.8, -4.25])
    assert np.allclose(faces[6:], [0, 0, 0, 1])
    m = env.unwrapped.mission
    assert np.allclose(obs[0:3] + obs[layout.OBS_TO_OBSTACLE], m.obstacle.nearest_point(obs[0:3]))


def test_collision_info_and_termination_option():
    env = gym.make("WaypointQuad-v0", waypoints=[[10.45, 0.5, 5.0], [10.45, 8, 5.0]],
                   terminate_on_collision=True)
    env.reset(seed=0)
    for _ in range(40):
        _, r, term, trunc, info = env.step(np.array([0.0, 1.0, 9.81]))
        if term:
            break
    assert term and info["inside_obstacle"] and info["penetration_m"] > 0 and r < 0
    assert info["clearance_m"] == 0.0


def test_leaving_the_box_terminates():
    env = gym.make("WaypointQuad-v0", waypoints=[[0, 0, 47], [0, 0, 48.5]], obstacle=None)
    env.reset(seed=0)
    for _ in range(50):
        *_, term, trunc, info = env.step(np.array([0.0, 0.0, 20.0]))
        if term:
            break
    assert term and info["out_of_bounds"]


def test_render_rgb_array():
    env = gym.make("WaypointQuad-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.5, 0.1, 10.0]))
    img = env.render()
    assert img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8 and img.std() > 0
    with pytest.raises(ValueError, match="render_mode"):
        wpmpc_gym.WaypointQuadEnv(render_mode="ansi")


def test_reward_rewards_progress_and_punishes_effort():
    env = gym.make("WaypointQuad-v0", obstacle=None)
    env.reset(seed=0)
    toward = np.array([1.0, 0.125, 9.81 + 0.625])  # roughly along w(2) - w(1) = (8, 1, 5)
    rs = [env.step(toward)[1] for _ in range(25)]
    env.reset(seed=0)
    away = np.array([-1.0, -0.125, 9.81 - 0.625])
    ra = [env.step(away)[1] for _ in range(25)]
    # once moving: progress pays towards the waypoint and costs away from it (per step, in
    # steps of route at v_ref = 3 m/s, weight 0.5)
    assert rs[-1] > ra[-1] + 0.5
    assert sum(rs) > sum(ra) + 10.0
    assert rs[0] < -0.5  # at rest: the time cost (0.5) and the speed term (0.2 * 1)


def test_general_polytope_obstacle():
    # a tetrahedron (not a box) given as (Theta, theta), across the path of a vehicle
    theta_m = np.array([[-1.0, 0, 0], [0, -1, 0], [0, 0, -1], [1, 1, 1]])
    offsets = np.array([-4.0, 1.0, -4.0, 9.0])  # x >= 4, y >= -1, z >= 4, x + y + z <= 9
    env = gym.make("WaypointQuad-v0", waypoints=[[0, 0, 4.4], [10, 0, 4.4]], obstacle=(theta_m, offsets))
    obs, _ = env.reset(seed=0)
    assert obs[layout.OBS_HAS_OBSTACLE] == 1
    faces = obs[layout.OBS_FACES:].reshape(8, 4)
    assert np.allclose(np.linalg.norm(faces[:4, :3], axis=1), 1) and np.allclose(faces[4:], [0, 0, 0, 1])
    inside = 0
    for _ in range(60):
        _, _, _, _, info = env.step(np.array([1.0, 0.0, 9.81]))
        inside += info["inside_obstacle_steps"]
    assert inside > 0  # flew straight through it along x at z = 4.4
    with pytest.raises(ConfigError, match="inside the obstacle"):
        gym.make("WaypointQuad-v0", waypoints=[[0, 0, 0], [4.2, 0, 4.2]], obstacle=(theta_m, offsets))


def test_make_by_module_path_in_a_fresh_interpreter():
    """gym.make("wpmpc_gym:WaypointQuad-v0") imports and registers the package by itself."""
    import subprocess
    import sys

    code = ("import gymnasium as gym, sys; assert 'wpmpc_gym' not in sys.modules; "
            "e = gym.make('wpmpc_gym:WaypointQuad-v0'); o, _ = e.reset(seed=0); print(o.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "(61,)"


def test_physics_rate_is_configurable_and_converges():
    """The same flight at 500 Hz, 1 kHz and 2 kHz physics converges as dt shrinks (first order:
    the inner loop and the held rotor wrench are sampled at the physics rate)."""
    ends = []
    for rate in (500.0, 1000.0, 2000.0):
        env = gym.make("WaypointQuad-v0", physics_rate_hz=rate, obstacle=None)
        env.reset(seed=0)
        for _ in range(20):
            obs, *_ = env.step(np.array([0.6, -0.3, 10.5]))
        ends.append(obs[0:3])
    e500, e1000 = np.abs(ends[0] - ends[2]).max(), np.abs(ends[1] - ends[2]).max()
    assert e1000 < 1e-3 and e500 > 2 * e1000  # 2 s of flight: sub-millimetre at 1 kHz


def test_rl_observation_derives_from_what_the_mpc_sees_and_never_the_disturbance():
    from wpmpc_gym.observation import RL_TO_WAYPOINT, RL_VELOCITY

    kw = dict(observation="rl", waypoints=[[0, 0, 0], [8, 1, 5], [8, 5, 5]])
    a = gym.make("WaypointQuad-v0", disturbance_force=[0.4, 0, 0], **kw)
    b = gym.make("WaypointQuad-v0", disturbance_force=[-0.4, 0.3, 0], **kw)
    oa, _ = a.reset(seed=3)
    ob_, _ = b.reset(seed=3)
    assert np.array_equal(oa, ob_)  # same state, different disturbance: same observation
    # the features are the paper observation's quantities, scaled
    from wpmpc_gym.observation import paper_observation

    p = paper_observation(a.unwrapped._core)[0]
    assert np.allclose(oa[RL_TO_WAYPOINT], np.clip((p[layout.OBS_WAYPOINT] - p[0:3]) / 10, -2, 2))
    assert np.allclose(oa[RL_VELOCITY], p[3:6] / 5)
    assert a.observation_space.contains(oa) and a.observation_space.dtype == np.float32


def test_the_compiled_rl_observation_equals_its_numpy_statement():
    """observation._rl_rows (one compiled pass) against tests/reference_observation.py (numpy),
    on 64 vehicles of both mission families flown 120 steps under random thrust: float64 within
    rounding of the summation order, and bit-identical once cast to the float32 the policies see."""
    from reference_observation import rl_observation_reference

    from wpmpc_gym.observation import rl_observation
    from wpmpc_gym.vector_env import WaypointQuadVectorEnv

    venv = WaypointQuadVectorEnv(64, config="paper", random_mission=True, observation="rl",
                                 mission_options={"p_paper_like": 0.5}, initial_position_noise_m=0.2)
    venv.reset(seed=3)
    core = venv._b.core
    rng = np.random.default_rng(3)
    blocked = 0
    for _ in range(120):
        venv.step(rng.uniform(-3, 3, (64, 3)) + [0.0, 0.0, 9.81])
        new = rl_observation(core)
        ref = rl_observation_reference(core)
        np.testing.assert_allclose(new, ref, rtol=0, atol=1e-13)
        assert np.array_equal(new.astype(np.float32), ref.astype(np.float32))
        blocked += int(new[:, layout.RL_LEG_BLOCKED].sum())
    assert blocked > 0  # the obstacle features were exercised, not only zeros


def test_the_rl_hold_reference_vanishes_at_the_last_waypoint():
    """rl@3: in the hold phase the reference velocity is (w(q) - r) / 1 s capped at v_ref, and the
    direction to w(q) shrinks within 1 m of it, so a vehicle at rest near w(q) is told to close the
    gap, not to fly through w(q) at v_ref (rl@2's unit-vector reference); compiled = numpy."""
    from reference_observation import rl_observation_reference

    from wpmpc_gym.observation import RL_LAST_REACHED, RL_VELOCITY_ERROR, RL_WAYPOINT_DIR, rl_observation

    env = gym.make("WaypointQuad-v0", observation="rl", obstacle=None, dtype="float64",
                   waypoints=[[0, 0, 0], [0.3, 0, 0]], reference_speed=3.0, detection_radius=0.5)
    env.reset(seed=0)
    obs, *_ = env.step([0.0, 0.0, 9.81])  # hover: w(2), 0.3 m away, is inside the ball at once
    assert obs[RL_LAST_REACHED] == 1.0
    core = env.unwrapped._core
    r, v, wq = core.state[0, 0:3], core.state[0, 3:6], np.array([0.3, 0, 0])
    assert np.linalg.norm(r) < 0.01 and np.linalg.norm(v) < 0.01
    np.testing.assert_allclose(obs[RL_WAYPOINT_DIR], wq - r, atol=1e-12)  # within 1 m: not a unit vector
    np.testing.assert_allclose(obs[RL_VELOCITY_ERROR], ((wq - r) / 1.0 - v) / 3.0, atol=1e-12)  # about 0.1, not 1
    np.testing.assert_allclose(rl_observation(core),
                               rl_observation_reference(core), rtol=0, atol=1e-13)
    # far from w(q) the hold reference is capped at v_ref and points at it
    far = gym.make("WaypointQuad-v0", observation="rl", obstacle=None, dtype="float64",
                   waypoints=[[0, 0, 0], [0.3, 0, 0]], reference_speed=3.0, detection_radius=0.5)
    far.reset(seed=0)
    for _ in range(30):
        obs, *_ = far.step([-1.0, 0.0, 9.81])  # drift away along -x, still holding
    core = far.unwrapped._core
    r, v, wq = core.state[0, 0:3], core.state[0, 3:6], np.array([0.3, 0, 0])
    d = np.linalg.norm(wq - r)
    assert d > 3.0 and obs[RL_LAST_REACHED] == 1.0
    np.testing.assert_allclose(obs[RL_VELOCITY_ERROR], np.clip((3.0 * (wq - r) / d - v) / 3.0, -3, 3), atol=1e-9)
    np.testing.assert_allclose(rl_observation(core),
                               rl_observation_reference(core), rtol=0, atol=1e-13)
