"""The learned comparator: reward ordering, training smoke test, loading through the evaluation."""

import csv
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCAgent
from experiments.evaluation.agent_spec import make_agent_factory
from experiments.evaluation.runner import fly
from experiments.evaluation.scenarios import Scenario, load_scenarios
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


def _rewards(env, policy, seed, collided=None):
    """The episode's rewards; ``collided`` (a list) gets whether it entered the obstacle."""
    obs, _ = env.reset(seed=seed)
    out, done, hit = [], False, False
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        out.append(float(r))
        hit |= bool(info["inside_obstacle"])
        done = term or trunc
    if collided is not None:
        collided.append(hit)
    return np.array(out)


def _crash_policy(env):
    """Hover plus full horizontal thrust towards the obstacle's nearest point, and the vertical
    thrust to match: flies into the obstacle."""
    from wpmpc_gym.observation import OBS_TO_OBSTACLE

    def act(o):
        d = np.asarray(o[OBS_TO_OBSTACLE], dtype=float)
        u = d / max(np.linalg.norm(d), 1e-9)
        return np.array([u[0], u[1], 9.81 + 5.0 * u[2]])
    return act


def _hold_policy():
    """Freeze: hold the start position (a PD on position plus hover; it leans against a
    disturbance instead of drifting with it)."""
    from wpmpc_gym.observation import OBS_POSITION, OBS_VELOCITY

    start = {}

    def act(o):
        p, v = np.asarray(o[OBS_POSITION], float), np.asarray(o[OBS_VELOCITY], float)
        p0 = start.setdefault("p", p.copy())
        return np.array([0.0, 0.0, 9.81]) + 2.0 * (p0 - p) - 2.0 * v
    return act


def _discounted(r, gamma):
    return float(np.sum(r * gamma ** np.arange(len(r))))


@pytest.mark.slow
def test_reward_orders_flying_the_mission_above_hovering_above_crashing():
    """MPC flight > holding the start position > crashing into the obstacle, and holding > dropping
    out of the box, on
    missions of the training world (the PPO config's env, with its training-only rules), in
    raw returns and in the discounted returns after VecNormalize's scaling and clip (the
    returns the learner sees: each reward divided by the std of the running discounted return
    over all these episodes, clipped to the config's clip_reward)."""
    train = yaml.safe_load((ROOT / "configs/ppo/ppo.yaml").read_text())["WaypointQuad-v0"]
    gamma, clip = float(train["gamma"]), float(train["normalize"]["clip_reward"])
    kw = {k: v for k, v in train["env_kwargs"].items()
          if k not in ("config", "observation", "normalize_actions")}
    env = gym.make("WaypointQuad-v0", config="paper", **kw)
    mpc = MPCAgent.from_env(env, solver="daqp", avoidance="predictive")
    fall = np.array([0.0, 0.0, 2.0])
    runs = []
    for seed in range(300000, 300016):  # outside every training, validation and held-out range
        env.reset(seed=seed)
        if env.unwrapped.mission.obstacle is None:
            continue
        mpc.reset()
        hit: list[bool] = []
        crash = _rewards(env, _crash_policy(env), seed, hit)
        if not hit[0]:
            continue  # the crash policy missed this obstacle: no crash to compare
        runs.append([_rewards(env, lambda o: mpc.predict(o)[0], seed), _rewards(env, _hold_policy(), seed),
                     crash, _rewards(env, lambda o: fall, seed)])
    assert len(runs) >= 5
    # VecNormalize's reward scale: the std of the discounted running return over every step
    disc = []
    for episodes in runs:
        for r in episodes:
            acc = 0.0
            for x in r:
                acc = gamma * acc + x
                disc.append(acc)
    scale = float(np.sqrt(np.var(disc) + 1e-8))
    for k, (fly_, hov, crash, drop) in enumerate(runs):
        raw = [r.sum() for r in (fly_, hov, crash, drop)]
        seen = [_discounted(np.clip(r / scale, -clip, clip), gamma) for r in (fly_, hov, crash, drop)]
        assert raw[0] > raw[1] > raw[2] and raw[1] > raw[3], (k, raw)
        assert seen[0] > seen[1] > seen[2] and seen[1] > seen[3], (k, seen, scale)


def _tiny_config(tmp_path: Path, algo: str = "ppo") -> Path:
    cfg = yaml.safe_load((ROOT / f"configs/{algo}/{algo}.yaml").read_text())
    tiny = {"n_envs": 8, "policy_kwargs": {"net_arch": [16]}}
    tiny.update({"n_steps": 64, "batch_size": 256, "n_epochs": 1} if algo == "ppo"
                else {"learning_starts": 256, "batch_size": 64, "gradient_steps": 1})
    cfg["WaypointQuad-v0"].update(tiny)
    cfg["WaypointQuad-v0"]["env_kwargs"]["config"] = str(ROOT / "configs/paper.yaml")
    cfg["wpmpc"].update(validation_seeds={"start": 200000, "count": 2}, eval_freq_steps=10**9,
                        checkpoint_freq_steps=10**9)
    cfg["wpmpc"].pop("curriculum", None)
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_train_save_reload_through_the_evaluation_and_fly(tmp_path, algo):
    from experiments.training.train import train_seed

    meta = train_seed(str(_tiny_config(tmp_path, algo)), 0, str(tmp_path / "seed0"), total_steps=2048)
    assert meta["env_steps"] >= 2048 and meta["env"]["observation"] == "rl"
    assert meta["algorithm"] == algo.upper() and meta["observation_layout"] == "rl@3"
    run = tmp_path / "seed0"
    for f in ("model.zip", "vecnormalize.pkl", "last_model.zip", "last_vecnormalize.pkl", "run.yaml",
              "progress.csv", "learning_curve.png"):
        assert (run / f).is_file(), f
    last = list(csv.DictReader(open(run / "progress.csv")))[-1]
    assert last["checkpoint"] == "last"
    if algo == "ppo":  # the logged action std is the saved last policy's
        import torch
        from stable_baselines3 import PPO

        log_std = PPO.load(run / "last_model.zip", device="cpu").policy.log_std
        assert float(last["policy_std"]) == pytest.approx(float(torch.exp(log_std.detach()).mean()), abs=1e-3)
    else:
        assert last["policy_std"] == ""
        from experiments.studies.offpolicy import critic_check

        c = critic_check(run, 2)  # the critic against the returns it flew (the study's check)
        assert c["steps"] > 0 and np.isfinite(c["mean_g"]) and -1.0 <= c["correlation"] <= 1.0
    text = (run / "run.yaml").read_text()
    assert "&id" not in text and "*id" not in text  # shared mappings written out, not aliased
    assert yaml.safe_load(text)["env"]["hold_time_s"] == meta["hyperparameters"]["env_kwargs"]["hold_time_s"]
    for spec in (str(run), f"{algo}:{run}", f"{algo}:{run / 'last_model.zip'}"):
        factory = make_agent_factory(spec)  # the algorithm comes from run.yaml
        # the run's conventions, its obstacle slots included (1: every rl@3 run observes one)
        assert factory.env_overrides == {"observation": "rl", "normalize_actions": True, "dtype": "float32",
                                         "observed_obstacles": 1}
    other = "sac" if algo == "ppo" else "ppo"
    with pytest.raises(ConfigError, match=f"is a {algo.upper()} run"):
        make_agent_factory(f"{other}:{run}")
    base, scenarios, _ = load_scenarios(ROOT / "configs/scenarios/ci.yaml")
    ep = fly(base, scenarios[0], make_agent_factory(str(run)))
    assert ep.metrics["steps"] > 0 and np.all(np.isfinite(ep.path))


@pytest.mark.slow
def test_the_update_runs_with_the_configs_torch_threads(tmp_path, monkeypatch):
    """Each update runs on the config's torch thread count, with the batched physics' parallel
    path in the same process (numba's pool shared torch's OpenMP runtime and reset the count at
    every env step before wpmpc_gym.threads gave it its own)."""
    import stable_baselines3
    import torch

    from experiments.training.train import train_seed

    seen: list[int] = []
    original = stable_baselines3.PPO.train

    def train(self):
        seen.append(torch.get_num_threads())
        return original(self)

    monkeypatch.setattr(stable_baselines3.PPO, "train", train)
    from wpmpc_gym.dynamics import PARALLEL_MIN_VEHICLES

    cfg = yaml.safe_load(_tiny_config(tmp_path).read_text())
    # enough vehicles for the physics' parallel path (the one that resets the thread count)
    cfg["WaypointQuad-v0"].update(n_envs=max(64, PARALLEL_MIN_VEHICLES), n_steps=16)
    cfg["wpmpc"]["adapt_torch_threads"] = False  # the configured count itself (no cap to the free cores)
    for threads in (1, 2):
        cfg["wpmpc"]["torch_threads"] = threads
        p = tmp_path / f"threads{threads}.yaml"
        p.write_text(yaml.safe_dump(cfg))
        seen.clear()
        train_seed(str(p), 0, str(tmp_path / f"t{threads}"), total_steps=4096)
        assert seen and set(seen) == {threads}, (threads, seen)


def _privileged_envs(n: int = 4):
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    kw = dict(config=str(ROOT / "configs/paper.yaml"), random_mission=True, observation="rl",
              normalize_actions=True, dtype="float32", mission_options={"max_disturbance_n": 0.7})
    return WaypointQuadSB3VecEnv(n, **kw), WaypointQuadSB3VecEnv(n, privileged=True, **kw)


def test_the_privileged_env_appends_the_disturbance_and_keeps_it_in_terminal_observations():
    from wpmpc_gym.sb3 import PRIVILEGED_DIM

    plain, priv = _privileged_envs()
    for e in (plain, priv):
        e.seed(7)
    o, p = plain.reset(), priv.reset()
    assert priv.observation_space.shape == (o.shape[1] + PRIVILEGED_DIM,) and p.shape == (4, o.shape[1] + 3)
    np.testing.assert_array_equal(p[:, :-3], o)  # the same episodes, the same observation
    f_d = np.array([m.disturbance for m in priv.missions()], dtype=np.float32)
    assert np.abs(f_d).max() > 0
    np.testing.assert_array_equal(p[:, -3:], f_d)
    drop = -np.ones((4, 3), dtype=np.float32)  # minimum thrust: every vehicle leaves the box
    for _ in range(200):
        old = np.array([m.disturbance for m in priv.missions()], dtype=np.float32)
        p, _, done, infos = priv.step(drop)
        if done.any():
            break
    assert done.any()
    for i in np.nonzero(done)[0]:
        np.testing.assert_array_equal(infos[i]["terminal_observation"][-3:], old[i])
        np.testing.assert_array_equal(p[i, -3:], np.float32(priv.missions()[i].disturbance))


def test_the_privileged_critic_policy_hides_the_disturbance_from_the_actor(tmp_path):
    import torch
    from stable_baselines3 import PPO

    from experiments.training.policies import PrivilegedCriticPolicy

    _, priv = _privileged_envs()
    priv.seed(3)
    model = PPO(PrivilegedCriticPolicy, priv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": {"pi": [16], "vf": [16]}})
    model.learn(64)
    obs = torch.as_tensor(priv.reset())
    other = obs.clone()
    other[:, -3:] = torch.as_tensor([[5.0, -7.0, 11.0]])
    pol = model.policy
    with torch.no_grad():
        for a, b in ((pol.get_distribution(obs).distribution.mean, pol.get_distribution(other).distribution.mean),
                     (pol.evaluate_actions(obs, obs[:, :3])[1], pol.evaluate_actions(other, obs[:, :3])[1])):
            torch.testing.assert_close(a, b, rtol=0, atol=0)
        assert (pol.predict_values(obs) - pol.predict_values(other)).abs().max() > 1e-4  # the critic reads f_d
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(loaded.policy, PrivilegedCriticPolicy) and loaded.policy.privileged_dim == 3
    np.testing.assert_array_equal(loaded.predict(obs.numpy(), deterministic=True)[0],
                                  model.predict(other.numpy(), deterministic=True)[0])


@pytest.mark.slow
def test_a_privileged_critic_run_flies_an_env_without_the_disturbance(tmp_path):
    """Trained with wpmpc.privileged_critic (and the std cap), evaluated on the ordinary env (86
    entries for the model's 89): the learned agent fills the critic's entries, which the actor
    never reads (the test above)."""
    from experiments.training.train import train_seed

    cfg = yaml.safe_load(_tiny_config(tmp_path).read_text())
    cfg["wpmpc"].update(privileged_critic=True, max_action_std=0.3)
    p = tmp_path / "priv.yaml"
    p.write_text(yaml.safe_dump(cfg))
    meta = train_seed(str(p), 0, str(tmp_path / "seed0"), total_steps=2048)
    assert meta["wpmpc"]["privileged_critic"] is True
    last = list(csv.DictReader(open(tmp_path / "seed0" / "progress.csv")))[-1]
    assert float(last["policy_std"]) <= 0.3 + 1e-6  # log_std_init -1 (0.37) capped at 0.3
    factory = make_agent_factory(str(tmp_path / "seed0"))
    base, scenarios, _ = load_scenarios(ROOT / "configs/scenarios/ci.yaml")
    ep = fly(base, scenarios[0], factory)
    assert ep.metrics["steps"] > 0 and np.all(np.isfinite(ep.path))
    from agents.learned import LearnedAgent

    agent = LearnedAgent.load(tmp_path / "seed0")
    assert agent.privileged_dim == 3 and agent.model.observation_space.shape == (89,)


def test_a_run_without_observation_normalization_loads_and_reads_raw_observations(tmp_path):
    """norm_obs false (the rl@4 course file): the saved VecNormalize holds no observation
    statistics; the learned agent loads it (it used to recurse in the pickled wrapper's
    attribute lookup) and hands the policy the raw observation."""
    from experiments.training.train import train_seed

    cfg = yaml.safe_load(_tiny_config(tmp_path).read_text())
    cfg["WaypointQuad-v0"]["normalize"]["norm_obs"] = False
    p = tmp_path / "raw.yaml"
    p.write_text(yaml.safe_dump(cfg))
    train_seed(str(p), 0, str(tmp_path / "seed0"), total_steps=1024)
    from agents.learned import LearnedAgent

    agent = LearnedAgent.load(tmp_path / "seed0")
    env = gym.make("WaypointQuad-v0", random_mission=True, observation="rl", normalize_actions=True, dtype="float32")
    obs, _ = env.reset(seed=3)
    assert agent.obs_mean is None and agent.obs_var is None
    raw, _ = agent.model.predict(np.repeat(obs[None], 16, axis=0), deterministic=True)  # its 16-row batch
    got, _ = agent.predict(obs)
    assert np.allclose(got, raw[0], atol=1e-6)


def test_training_config_keys_of_the_std_cap_and_the_privileged_critic_are_checked(tmp_path):
    from experiments.training.train import load_config

    for key, value, match in (("max_action_std", 0.0, "max_action_std must be > 0"),
                              ("privileged_critic", "yes", "privileged_critic must be true or false")):
        cfg = yaml.safe_load(_tiny_config(tmp_path).read_text())
        cfg["wpmpc"][key] = value
        p = tmp_path / f"{key}.yaml"
        p.write_text(yaml.safe_dump(cfg))
        with pytest.raises(ConfigError, match=match):
            load_config(p)
    cfg = yaml.safe_load(_tiny_config(tmp_path, "sac").read_text())
    cfg["wpmpc"]["privileged_critic"] = True
    p = tmp_path / "sac_priv.yaml"
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="PPO's actor-critic only"):
        load_config(p)


def test_a_policy_trained_on_another_layout_version_is_refused_even_at_the_same_size():
    """A run records its observation layout (name@version); a same-size layout change (the
    spaces match) must still be refused."""
    from types import SimpleNamespace

    from agents.learned import LearnedAgent

    env = gym.make("WaypointQuad-v0", observation="rl", normalize_actions=True)
    model = SimpleNamespace(observation_space=env.observation_space, action_space=env.action_space)
    from wpmpc_gym.observation import layout_id

    assert layout_id("rl") == "rl@3"
    LearnedAgent(model, None, None, 10.0, 1e-8, {"observation": "rl"}, "rl@3").for_env(env)
    with pytest.raises(ConfigError, match="observation layout rl@2"):  # 0.4's layout, same size
        LearnedAgent(model, None, None, 10.0, 1e-8, {"observation": "rl"}, "rl@2").for_env(env)
    from agents.learned import run_layout

    with pytest.raises(ConfigError, match="rl@1"):  # runs of <= 0.3 recorded none
        run_layout({"env": {"observation": "rl"}})
    assert run_layout({"env": {}}) is None


def test_a_model_whose_spaces_do_not_match_is_refused(tmp_path):
    run = next((p for p in sorted(SHIPPED.glob("seed*")) if (p / "model.zip").is_file()), None)
    assert run is not None, "results/ppo ships no run"
    learned = make_agent_factory(f"ppo:{run}")
    env = gym.make("WaypointQuad-v0")  # the paper observation, physical actions
    with pytest.raises(ConfigError, match="observation"):
        learned(env, Scenario({}))
    env = gym.make("WaypointQuad-v0", observation="rl", normalize_actions=True, max_obstacle_faces=6)
    with pytest.raises(ConfigError, match="max_obstacle_faces|observation space|observation layout"):
        learned(env, Scenario({}))


def test_a_truncated_model_gives_a_clear_error(tmp_path):
    (tmp_path / "model.zip").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ConfigError, match="cannot load"):
        make_agent_factory(f"ppo:{tmp_path / 'model.zip'}")
    with pytest.raises(ConfigError, match="run.yaml' is missing"):  # a folder is a run folder
        make_agent_factory(f"ppo:{tmp_path}")
    with pytest.raises(ConfigError, match="no model"):
        make_agent_factory(f"ppo:{tmp_path / 'missing'}")


@pytest.mark.slow
def test_the_shipped_model_completes_the_first_leg_of_paper_trajectory_1():
    chosen = SHIPPED / "CHOSEN"
    assert chosen.is_file(), "results/ppo ships no CHOSEN"
    run = SHIPPED / f"seed{int(chosen.read_text().split()[0])}"
    factory = make_agent_factory(f"ppo:{run}")
    base, scenarios, _ = load_scenarios(ROOT / "configs/scenarios/paper_trajectories.yaml")
    sc = next(s for s in scenarios if s.labels == {"trajectory": "traj1", "speed": "3.0",
                                                   "disturbance": "none"})
    ep = fly(base, sc, factory)
    assert ep.metrics["waypoints_reached"] >= 2  # w(1) at the start, then w(2): the first leg
