"""The learned side's world: the paper-like mission family, its exclusions, the RL observation's
history feature and the training-only episode end."""

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from experiments.evaluation.seeds import overlap
from experiments.training.train import TRAIN_SEED_BASE, load_config
from wpmpc_gym.config import EnvConfig
from wpmpc_gym.families import PAPER_TRAJECTORIES, near_paper_cell, sample_paper_like
from wpmpc_gym.mission import Mission, sample_mission
from wpmpc_gym.observation import RL_VELOCITY, RL_VELOCITY_CHANGE
from wpmpc_gym.obstacle import Polytope


def _draws(n, seed=0, **kw):
    cfg = EnvConfig()
    rng = np.random.default_rng(seed)
    opts = dict(speed_m_s=(1.0, 6.0), p_obstacle=0.95, p_disturbance=0.5, max_disturbance_n=0.7)
    opts.update(kw)
    return cfg, [sample_paper_like(rng, cfg, **opts) for _ in range(n)]


def test_the_paper_like_family_has_the_paper_features_and_never_a_paper_cell():
    cfg, draws = _draws(600)
    vertical = axis = on_top = rotated = chamfered = 0
    gaps = []
    for m in draws:
        w = np.array(m["waypoints_m"])
        assert 3 <= len(w) <= 5 and not near_paper_cell(w)
        legs = np.diff(w, axis=0)
        u = legs / np.linalg.norm(legs, axis=1, keepdims=True)
        vertical += int(np.any(np.abs(u[:, 2]) > 0.999))
        axis += int(np.any(np.abs(u[:, :2]).max(axis=1) > 0.999))
        mission = Mission.from_config(cfg.replace(**m))  # a valid mission of the env
        assert np.linalg.norm(m["disturbance_force_n"]) <= 0.7 + 1e-9
        assert 1.0 <= m["reference_speed_m_s"] <= 6.0
        if mission.obstacle is not None:
            d = np.array([mission.obstacle.distance(p) for p in w])
            assert d.min() >= 0.1 - 1e-9
            gaps.append(d.min())
            j = int(np.argmin(d))
            near = mission.obstacle.nearest_point(w[j])
            on_top += int(d[j] < 1.0 and w[j][2] - near[2] > 0.9 * d[j])
            n = mission.obstacle.n_faces
            normals = mission.obstacle.normals
            rotated += int(n == 6 and not np.allclose(np.abs(normals).max(axis=1), 1.0))
            chamfered += int(n == 7)
    # the features are there in useful shares (the docstring's probabilities)
    assert vertical > 100 and axis > 300 and on_top > 30 and rotated > 60 and chamfered > 40
    assert np.mean(np.array(gaps) < 1.0) > 0.25  # waypoints within 1 m of a face


def test_near_paper_cell_detects_the_paper_trajectories_and_their_neighbours():
    for p in PAPER_TRAJECTORIES:
        assert near_paper_cell(p) and near_paper_cell(p + 0.5)
        assert not near_paper_cell(p + 1.5) and not near_paper_cell(p[:3])


def test_the_mix_leaves_the_random_family_of_a_seed_unchanged():
    cfg = EnvConfig()
    a = sample_mission(np.random.default_rng(5), cfg)
    b = sample_mission(np.random.default_rng(5), cfg, p_paper_like=0.0)
    assert a == b
    mixed = [sample_mission(np.random.default_rng(s), cfg, p_paper_like=0.5) for s in range(200)]
    share = np.mean([len(m["waypoints_m"]) >= 3 and not near_paper_cell(np.array(m["waypoints_m"]))
                     for m in mixed])
    assert 0.4 < share <= 1.0


def test_training_seeds_and_validation_stay_out_of_every_evaluation_range():
    for path in ("configs/ppo/ppo.yaml", "configs/sac/sac.yaml"):
        zoo, ours, _ = load_config(path)
        v = ours.validation_seeds
        assert overlap(v["start"], v["count"]) is None
        for seed in range(10):  # the training envs' generators: seed base + sub-env index
            assert overlap(TRAIN_SEED_BASE * (seed + 1), int(zoo["n_envs"])) is None


def test_a_rotated_box_from_the_family_is_a_valid_polytope_with_6_faces():
    _, draws = _draws(200, seed=3)
    specs = [m["obstacle"] for m in draws if m["obstacle"] and "normals" in m["obstacle"]]
    assert specs
    for s in specs:
        p = Polytope.from_spec(s)
        assert p.n_faces in (6, 7) and len(p.vertices) >= 8


def test_the_history_feature_is_the_velocity_change_between_consecutive_observations():
    env = gym.make("WaypointQuad-v0", observation="rl", normalize_actions=True, dtype="float64",
                   random_mission=True)
    obs, _ = env.reset(seed=11)
    assert np.all(obs[RL_VELOCITY_CHANGE] == 0.0)  # at rest at reset
    rng = np.random.default_rng(0)
    for _ in range(30):
        nxt, *_ = env.step(rng.uniform(-0.5, 0.5, 3))
        expected = np.clip(5.0 * (nxt[RL_VELOCITY] - obs[RL_VELOCITY]), -3.0, 3.0)  # RL_VELOCITY is v / 5
        assert np.allclose(nxt[RL_VELOCITY_CHANGE], expected, atol=1e-12)
        obs = nxt


@pytest.mark.parametrize("hold", [None, 2.0])
def test_hold_time_ends_the_episode_after_the_last_waypoint_as_a_truncation(hold):
    env = gym.make("WaypointQuad-v0", obstacle=None, waypoints=[[0, 0, 0], [0, 0, 0.2]], hold_time_s=hold,
                   time_limit_s=10.0)
    env.reset(seed=0)
    steps, done, info = 0, False, {}
    while not done:
        _, _, term, trunc, info = env.step([0.0, 0.0, 9.81])
        steps += 1
        done = term or trunc
    assert not term and trunc and info["last_waypoint_reached"]
    # w(1) is the start (reached at reset); w(2), 0.2 m away, at step 1 (eq. (35) switches once
    # per instant); then the hold: 2 s = 20 steps
    assert steps == (100 if hold is None else 1 + 20)


def test_hold_time_is_validated():
    from wpmpc_gym.config import ConfigError

    with pytest.raises(ConfigError, match="hold_time_s"):
        gym.make("WaypointQuad-v0", hold_time_s=-1.0)
