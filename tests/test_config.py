"""Config loading and every bad input named by its field."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from agents.mpc import MPCConfig
from wpmpc_gym.config import ConfigError, EnvConfig, env_config, load_yaml

ROOT = Path(__file__).resolve().parents[1]


def test_paper_yaml_equals_the_code_defaults():
    # one documented difference: the evaluation keeps float64 spaces, the env defaults to float32
    assert env_config(ROOT / "configs" / "paper.yaml") == EnvConfig().replace(dtype="float64")
    assert MPCConfig.from_dict(load_yaml(ROOT / "configs" / "paper.yaml")["mpc"]) == MPCConfig()


@pytest.mark.parametrize("kwargs, match", [
    ({"waypoints": []}, "waypoints_m"),
    ({"waypoints": [[0, 0, float("nan")]]}, "non-finite"),
    ({"waypoints": [[0, 0, 0], [60, 0, 0]]}, "outside the position box"),
    ({"waypoints": [[0, 0, 0], [10, 2.5, 5]]}, "inside the obstacle"),
    ({"obstacle": {"normals": [[1, 0, 0], [-1, 0, 0]], "offsets": [1, 1]}}, "unbounded"),
    ({"obstacle": {"normals": [[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0]],
                   "offsets": [11, 11, 11, -10]}}, "unbounded"),
    ({"obstacle": {"normals": [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                   "offsets": [10, -11, 1, 1, 1, 1]}}, "empty or flat"),
    ({"obstacle": {"box_min_m": [1, 1, 1], "box_max_m": [0, 2, 2]}}, "empty"),
    ({"detection_radius": 0.0}, "detection_radius_m"),
    ({"reference_speed": -1.0}, "reference_speed_m_s"),
    ({"reference_speed": float("inf")}, "reference_speed_m_s"),
    ({"control_period_s": 0.1005}, "whole number of physics steps"),
    ({"disturbance_force": [0, float("nan"), 0]}, "disturbance_force_n"),
    ({"thrust_min_n": [-1, -1, 0]}, "thrust_min_n"),
    ({"vehicle": {"mass_kg": 0}}, "vehicle.mass_kg"),
    ({"vehicle": {"mass": 1}}, "unknown key"),
    ({"weather": 3}, "unknown key"),
    ({"wind": 3}, "wind must be a mapping"),
])
def test_bad_input_is_named(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        gym.make("WaypointQuad-v0", **kwargs)


def test_bad_config_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("env:\n  reference_speed_m_s: 3\n  speed: 2\n")
    with pytest.raises(ConfigError, match="unknown key.*speed"):
        gym.make("WaypointQuad-v0", config=str(p))
    p.write_text("envv: {}\n")
    with pytest.raises(ConfigError, match="unknown section"):
        gym.make("WaypointQuad-v0", config=str(p))
    with pytest.raises(ConfigError, match="does not exist"):
        gym.make("WaypointQuad-v0", config=str(tmp_path / "nope.yaml"))


def test_bad_mpc_config():
    with pytest.raises(ConfigError, match="mpc.horizon"):
        MPCConfig.from_dict({"horizon": 0})
    with pytest.raises(ConfigError, match="unknown key"):
        MPCConfig.from_dict({"beta": 1.0})


def test_reset_options_are_validated_and_space_keys_refused():
    env = gym.make("WaypointQuad-v0")
    with pytest.raises(ConfigError, match="reference_speed_m_s"):
        env.reset(options={"reference_speed": 0})
    with pytest.raises(ConfigError, match="cannot change"):
        env.reset(options={"normalize_actions": True})
    obs, _ = env.reset(options={"waypoints": [[1, 1, 1], [5, 5, 5]], "obstacle": None})
    assert np.allclose(obs[0:3], [1, 1, 1])


@pytest.mark.parametrize("path", sorted((ROOT / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_config_loads(path):
    cfg = env_config(path)
    MPCConfig.from_dict(load_yaml(path).get("mpc", {}))
    env = gym.make("WaypointQuad-v0", config=str(path))
    env.reset(seed=0)
    assert env.unwrapped.config == cfg


def test_the_mission_option_checks_cover_exactly_sample_missions_keywords():
    """config.py validates mission_options by kind (ranges, probabilities, scales); the lists
    must be sample_mission's keyword arguments, no more, no fewer."""
    import inspect

    from wpmpc_gym import config
    from wpmpc_gym.mission import sample_mission

    known = set(config._MISSION_RANGES + config._MISSION_PROBABILITIES + config._MISSION_SCALES
                + config._MISSION_NAMES)
    params = set(inspect.signature(sample_mission).parameters) - {"rng", "cfg"}
    assert known == params
    assert set(config.mission_option_keys()) == params  # the accepted keys come from the signature
