"""The learned comparator: reward ordering, training smoke test, loading through the evaluation."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent
from experiments.runner import fly, make_agent_factory
from experiments.scenarios import Scenario, load_scenarios
from wpmpc_gym.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "results" / "ppo"


def _return(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, r, term, trunc, _ = env.step(policy(obs))
        total += r
        done = term or trunc
    return total


@pytest.mark.slow
def test_reward_orders_flying_the_mission_above_hovering_above_leaving_the_box():
    """On random missions: the MPC flying them > hovering in place > dropping out of the box."""
    env = gym.make("WaypointQuad-v0", config=str(ROOT / "configs/paper.yaml"), random_mission=True)
    mpc = MPCAgent.from_env(env, solver="daqp", avoidance="predictive")
    hover = np.array([0.0, 0.0, 9.81])
    fall = np.array([0.0, 0.0, 2.0])
    for seed in range(300000, 300006):  # outside every training, validation and held-out range
        mpc.reset()
        r_mpc = _return(env, lambda o: mpc.predict(o)[0], seed)
        r_hover = _return(env, lambda o: hover, seed)
        r_fall = _return(env, lambda o: fall, seed)
        assert r_mpc > r_hover > r_fall, (seed, r_mpc, r_hover, r_fall)


def _tiny_config(tmp_path: Path) -> Path:
    cfg = yaml.safe_load((ROOT / "configs/ppo/ppo.yaml").read_text())
    cfg["WaypointQuad-v0"].update(n_envs=8, n_steps=64, batch_size=256, n_epochs=1,
                                  policy_kwargs={"net_arch": [16]})
    cfg["wpmpc"].update(base_config=str(ROOT / "configs/paper.yaml"),
                        validation_seeds={"start": 200000, "count": 2}, eval_freq_steps=10**9,
                        checkpoint_freq_steps=10**9)
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


@pytest.mark.slow
def test_train_save_reload_through_the_evaluation_and_fly(tmp_path):
    from experiments.train import train_seed

    meta = train_seed(str(_tiny_config(tmp_path)), 0, str(tmp_path / "seed0"), total_steps=2048)
    assert meta["env_steps"] >= 2048 and meta["env"]["observation"] == "rl"
    run = tmp_path / "seed0"
    for f in ("ppo_model.zip", "vecnormalize.pkl", "run.yaml", "progress.csv", "learning_curve.png"):
        assert (run / f).is_file(), f
    factory = make_agent_factory(f"ppo:{run}")
    assert factory.env_overrides == {"observation": "rl", "normalize_actions": True, "dtype": "float32"}
    base, scenarios, _ = load_scenarios(ROOT / "configs/scenarios/ci.yaml")
    ep = fly(base, scenarios[0], factory)
    assert ep.metrics["steps"] > 0 and np.all(np.isfinite(ep.path))


def test_a_model_whose_spaces_do_not_match_is_refused(tmp_path):
    run = next((p for p in sorted(SHIPPED.glob("seed*")) if (p / "ppo_model.zip").is_file()), None)
    if run is None:
        pytest.skip("no shipped PPO run in results/ppo")
    learned = make_agent_factory(f"ppo:{run}")
    env = gym.make("WaypointQuad-v0")  # the paper observation, physical actions
    with pytest.raises(ConfigError, match="observation"):
        learned(env, Scenario({}))
    env = gym.make("WaypointQuad-v0", observation="rl", normalize_actions=True, max_obstacle_faces=6)
    with pytest.raises(ConfigError, match="max_obstacle_faces|observation space|observation layout"):
        learned(env, Scenario({}))


def test_a_truncated_model_gives_a_clear_error(tmp_path):
    (tmp_path / "ppo_model.zip").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ConfigError, match="cannot load"):
        make_agent_factory(f"ppo:{tmp_path}")
    with pytest.raises(ConfigError, match="no model"):
        make_agent_factory(f"ppo:{tmp_path / 'missing'}")


@pytest.mark.slow
def test_the_shipped_model_completes_the_first_leg_of_paper_trajectory_1():
    chosen = SHIPPED / "CHOSEN"
    if not chosen.is_file():
        pytest.skip("no chosen PPO run shipped yet")
    run = SHIPPED / f"seed{int(chosen.read_text().split()[0])}"
    factory = make_agent_factory(f"ppo:{run}")
    base, scenarios, _ = load_scenarios(ROOT / "configs/scenarios/paper_trajectories.yaml")
    sc = next(s for s in scenarios if s.labels == {"trajectory": "traj1", "speed": "3.0",
                                                   "disturbance": "none"})
    ep = fly(base, sc, factory)
    assert ep.metrics["waypoints_reached"] >= 2  # w(1) at the start, then w(2): the first leg
