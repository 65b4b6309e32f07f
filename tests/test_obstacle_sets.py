"""Several obstacles per mission: config forms and refusals, collision and clearance over all of
them, the paper observation's slots (nearest first), the batched env per vehicle, and the
compiled clearance against a plain reference."""

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from wpmpc_gym import observation as ob
from wpmpc_gym.config import ConfigError, EnvConfig, env_config
from wpmpc_gym.core import observe_obstacles, obstacle_workspace
from wpmpc_gym.observation import OBS_FACES, OBS_HAS_OBSTACLE, OBS_TO_OBSTACLE, obs_dim, obstacle_slot
from wpmpc_gym.obstacle import Polytope

A = {"box_min_m": [9.7, 1.8, 4.25], "box_max_m": [11.2, 3.3, 5.75]}  # the paper's cube 1
B = {"box_min_m": [3.0, -1.0, 1.0], "box_max_m": [4.0, 0.0, 2.0]}
C = {"kind": "hull", "vertices_m": [[14, 4, 4], [15, 4, 4], [14, 6, 4], [14.5, 5, 6.5]]}


def test_one_obstacle_form_or_the_other():
    cfg = env_config(obstacles=[A, B], max_obstacles=2)
    assert cfg.obstacle is None and len(cfg.obstacle_shapes) == 2
    assert env_config("paper", obstacles=[B], max_obstacles=2).obstacle is None  # the file's cube cleared
    back = cfg.replace(obstacle=A)  # a later layer's form replaces the other
    assert back.obstacles is None and len(back.obstacle_shapes) == 1
    assert cfg.replace(obstacles=[B]).obstacle_shape == Polytope.box(B["box_min_m"], B["box_max_m"])
    assert env_config(obstacles=[]).obstacle_shapes == ()
    for bad, match in (({"obstacle": A, "obstacles": [B]}, "not both"),
                       ({"obstacles": [A, B]}, "more than max_obstacles=1"),
                       ({"obstacles": [A, None], "max_obstacles": 2}, r"obstacles\[1\] is null"),
                       ({"obstacles": [A, {"box_min_m": [1, 1]}], "max_obstacles": 2}, r"obstacles\[1\]"),
                       ({"obstacles": A}, "must be a list"),
                       ({"max_obstacles": 0}, "max_obstacles must be an int >= 1"),
                       ({"observed_obstacles": 0}, "observed_obstacles must be an int >= 1")):
        with pytest.raises(ConfigError, match=match):
            env_config(**bad)
    with pytest.raises(ConfigError, match="pass obstacle=None"):
        EnvConfig(obstacles=[A]).validate()
    with pytest.raises(ConfigError, match="waypoint 2 .* inside obstacle 1"):
        gym.make("WaypointQuad-v0", max_obstacles=2, obstacles=[A, {"box_min_m": [7, 4, 4], "box_max_m": [9, 6, 6]}]
                 ).reset(seed=0)


def test_slots_past_the_missions_obstacles_stay_empty():
    """observed_obstacles > max_obstacles (a course-trained policy on a one-obstacle mission):
    slot 0 is the one obstacle's, entry for entry as with one slot, the further slots empty."""
    one = gym.make("WaypointQuad-v0", random_mission=True, observation="rl")
    four = gym.make("WaypointQuad-v0", random_mission=True, observation="rl", observed_obstacles=4)
    o1, _ = one.reset(seed=4)
    o4, _ = four.reset(seed=4)
    F = one.unwrapped.config.max_obstacle_faces
    rng = np.random.default_rng(0)
    for _ in range(30):
        assert np.array_equal(o4[:len(o1)], o1)
        assert o4[ob.rl_any_leg_blocked(F)] == o1[ob.RL_LEG_BLOCKED]  # the one obstacle is all of them
        assert not np.any(o4[ob.rl_slot(1, F):])
        a = rng.uniform(-1, 1, 3)
        o1, *_ = one.step(a)
        o4, *_ = four.step(a)


def test_the_default_env_keeps_its_spaces():
    env = gym.make("WaypointQuad-v0")
    assert env.observation_space.shape == (obs_dim(8),) == (61,)
    assert obstacle_slot(0, 8) == (OBS_TO_OBSTACLE.start, OBS_HAS_OBSTACLE, OBS_FACES)


def _fly(env, action, steps):
    infos = []
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(action)
        infos.append(info)
        if term or trunc:
            break
    return obs, infos


def test_the_second_obstacle_is_hit_and_named_and_can_end_the_episode():
    # the route starts at the origin; B lies on the way of a push along +x at z ~ 1.5
    kw = dict(max_obstacles=2, obstacles=[A, B], waypoints_m=[[0, -0.5, 1.5], [20, -0.5, 1.5]])
    env = gym.make("WaypointQuad-v0", **kw)
    env.reset(seed=0)
    _, infos = _fly(env, np.array([1.0, 0.0, 9.81]), 60)
    hit = [i for i in infos if i["inside_obstacle"]]
    assert hit and all(i["obstacle_hit"] == 1 for i in hit)
    assert all(i["nearest_obstacle"] == 1 for i in infos[:10])  # B is the nearer one at the start
    assert any(i["clearance_m"] == 0.0 for i in hit)  # inside at the end of a step: clearance 0
    stop = gym.make("WaypointQuad-v0", terminate_on_collision=True, **kw)
    stop.reset(seed=0)
    _, infos = _fly(stop, np.array([1.0, 0.0, 9.81]), 60)
    assert infos[-1]["inside_obstacle"] and sum(i["inside_obstacle"] for i in infos) == 1  # ended there


def test_the_paper_slots_hold_the_nearest_obstacles_first():
    env = gym.make("WaypointQuad-v0", max_obstacles=3, observed_obstacles=3, obstacles=[A, B, C],
                   dtype="float64")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (obs_dim(8, "paper", 3),) == (29 + 32 + 2 * 36,)
    shapes = env.unwrapped.mission.obstacles
    r = obs[:3]
    dist = [s.distance(r) for s in shapes]
    for s, k in enumerate(np.argsort(dist)):
        to, has, faces = obstacle_slot(s, 8)
        assert obs[has] == 1.0
        np.testing.assert_allclose(np.linalg.norm(obs[to:to + 3]), dist[k], atol=1e-9)
        rows = obs[faces:faces + 32].reshape(8, 4)
        normals, offsets = shapes[k].padded(8)
        np.testing.assert_array_equal(rows[:, :3], normals)
        np.testing.assert_array_equal(rows[:, 3], offsets)
    two = gym.make("WaypointQuad-v0", max_obstacles=3, observed_obstacles=3, obstacles=[B])
    obs, _ = two.reset(seed=0)
    for s in (1, 2):  # slots without an obstacle: zeros and padding rows
        to, has, faces = obstacle_slot(s, 8)
        assert obs[has] == 0.0 and not obs[to:to + 3].any()
        rows = obs[faces:faces + 32].reshape(8, 4)
        assert not rows[:, :3].any() and np.all(rows[:, 3] == 1.0)
    assert two.observation_space.contains(obs)


def test_the_batched_env_flies_several_obstacles_as_the_single_env_does():
    kw = dict(max_obstacles=3, observed_obstacles=2, obstacles=[A, B, C], random_mission=False)
    n = 3
    venv = gym.make_vec("WaypointQuad-v0", num_envs=n, vectorization_mode="vector_entry_point", **kw)
    singles = [gym.make("WaypointQuad-v0", **kw) for _ in range(n)]
    per_env = [None, {"obstacles": [C, A]}, {"obstacle": B}]
    obs, _ = venv.reset(seed=[1, 2, 3], options={"env_options": per_env})
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=i + 1, options=per_env[i])
        assert np.array_equal(o, obs[i])
    rng = np.random.default_rng(0)
    for _ in range(40):
        a = rng.uniform([-1, -1, 8], [1, 1, 12], (n, 3)).astype(np.float32)
        obs, r, term, trunc, info = venv.step(a)
        for i, env in enumerate(singles):
            o, r1, t1, tr1, info1 = env.step(a[i])
            assert np.array_equal(o, obs[i]) and r1 == r[i]
            assert info1["nearest_obstacle"] == info["nearest_obstacle"][i]
            assert info1["clearance_m"] == info["clearance_m"][i]


def test_the_compiled_clearance_equals_a_plain_reference_for_several_obstacles():
    rng = np.random.default_rng(11)
    shapes = [Polytope.box(A["box_min_m"], A["box_max_m"]), Polytope.box(B["box_min_m"], B["box_max_m"]),
              wpmpc_gym.obstacle.parse_obstacle(C)]
    K, F = 4, 8  # one empty slot
    normals, offsets, nf = np.zeros((K, F, 3)), np.ones((K, F)), np.zeros(K, np.int64)
    for k, s in enumerate(shapes):
        normals[k], offsets[k] = s.padded(F)
        nf[k] = s.n_faces
    row = np.zeros(obs_dim(F, "paper", K))
    to = np.zeros(3)
    for r in rng.uniform([0, -3, 0], [17, 7, 8], (300, 3)):
        nearest, clearance = observe_obstacles(row, r[0], r[1], r[2], normals, offsets, nf, K, to,
                                               obstacle_workspace(K))
        dist = [s.distance(r) for s in shapes]
        assert nearest == int(np.argmin(dist))
        np.testing.assert_allclose(clearance, min(dist), atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(to), min(dist), atol=1e-9)
        if clearance > 0:  # outside every obstacle: r + to lies on the nearest one's surface
            assert abs(shapes[nearest].signed_distance(r + to)) < 1e-9
        # one slot wanted: only the obstacles whose face bound may beat the nearest are projected
        one = np.zeros(obs_dim(F, "paper", 1))
        assert observe_obstacles(one, r[0], r[1], r[2], normals, offsets, nf, 1, to,
                                 obstacle_workspace(K)) == (nearest, clearance)


def test_a_turned_box_is_the_box_turned_about_z():
    from wpmpc_gym.obstacle import TurnedBox, parse_obstacle

    c, h = np.array([10.0, 5.0, 3.0]), np.array([1.0, 0.5, 0.25])
    t = TurnedBox(c, h, 30.0)
    a = np.radians(30.0)
    rot = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    corners = c + np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h @ rot.T
    np.testing.assert_allclose(np.sort(t.vertices, axis=0), np.sort(corners, axis=0), atol=1e-9)
    assert t.contains(c) and not t.contains(c + rot @ np.array([1.05, 0, 0]))
    assert t.contains(c + rot @ np.array([0.95, 0.45, 0.2]))
    again = parse_obstacle(t.to_config())
    assert isinstance(again, TurnedBox) and again == t
    rng = np.random.default_rng(0)
    yaws = [TurnedBox.sample(rng, c, h).params[2] for _ in range(50)]
    assert 20.0 <= min(yaws) and max(yaws) <= 60.0
    for bad, match in (({"half_m": [1, 0, 1]}, "half_m must be > 0"), ({"yaw_deg": "30"}, "yaw_deg"),
                       ({"centre_m": [1, 2]}, "3-vectors")):
        spec = {"kind": "turned_box", "centre_m": [0, 0, 0], "half_m": [1, 1, 1], "yaw_deg": 10.0, **bad}
        with pytest.raises(ConfigError, match=match):
            parse_obstacle(spec)


def test_rl4_observes_the_m_nearest_and_the_leg_blocked_flag_over_all():
    """rl@4 (rl with observed_obstacles M > 1): the compiled rows equal the numpy statement
    (tests/reference_observation.py) on 32 vehicles flying medium courses under random thrust;
    its first entries are rl@3's for the nearest obstacle, bit for bit, RL_ANY_LEG_BLOCKED is over
    every obstacle of the set (never below the nearest's own flag), and M = 1 keeps rl@3 (the
    layout shipped policies record)."""
    from reference_observation import rl_observation_reference

    from wpmpc_gym.observation import RL_FACES, RL_LEG_BLOCKED, layout_id, rl_any_leg_blocked, rl_observation, rl_slot
    from wpmpc_gym.vector_env import WaypointQuadVectorEnv

    assert (layout_id("rl"), layout_id("rl", 4), layout_id("paper", 4)) == ("rl@3", "rl@4", "paper@1")
    M, F = 4, 8
    kw = dict(config="paper", course_difficulty="medium", max_obstacles=6, observation="rl", dtype="float64")
    venv = WaypointQuadVectorEnv(32, observed_obstacles=M, **kw)
    one = WaypointQuadVectorEnv(32, **kw)
    assert venv.single_observation_space.shape == (RL_FACES + 5 * F + 1 + (M - 1) * 8,)
    o4, _ = venv.reset(seed=5)
    o1, _ = one.reset(seed=5)
    core = venv._b.core
    rng = np.random.default_rng(5)
    seen_slot3 = blocked = 0
    for _ in range(80):
        u = rng.uniform(-3, 3, (32, 3)) + [0.0, 0.0, 9.81]
        o4, *_ = venv.step(u)
        o1, *_ = one.step(u)
        new = rl_observation(core)
        np.testing.assert_allclose(new, rl_observation_reference(core), rtol=0, atol=1e-13)
        assert venv.single_observation_space.contains(o4[0])
        np.testing.assert_array_equal(o4[:, :RL_FACES + 5 * F], o1)  # the nearest's: rl@3's
        assert np.all(o4[:, rl_any_leg_blocked(F)] >= o1[:, RL_LEG_BLOCKED])
        seen_slot3 += int(new[:, rl_slot(3, F)].sum())
        blocked += int((new[:, rl_any_leg_blocked(F)] > new[:, RL_LEG_BLOCKED]).sum())
    assert seen_slot3 > 0 and blocked > 0  # the far slots and the set-wide flag were exercised
