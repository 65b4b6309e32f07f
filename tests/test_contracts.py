"""Contracts: the env has no side effects, the spec's example runs, the MPC is an SB3
PolicyPredictor (this file is type-checked by mypy in CI), the info keys are the documented ones."""

import doctest
import subprocess
import sys

import gymnasium as gym
import numpy as np
from stable_baselines3.common.type_aliases import PolicyPredictor

import wpmpc_gym
from agents.mpc import MPCAgent
from wpmpc_gym.info import INFO_KEYS, SINGLE_ENV_KEYS


def test_make_vec_imports_neither_sb3_nor_torch():
    code = ("import gymnasium as gym, sys, wpmpc_gym\n"
            "v = gym.make_vec('WaypointQuad-v0', num_envs=2, vectorization_mode='vector_entry_point')\n"
            "v.reset(seed=0)\n"
            "print(any(m.split('.')[0] in ('torch', 'stable_baselines3') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_config_is_data_at_the_bottom_importing_no_module_built_on_it() -> None:
    import ast
    from pathlib import Path

    src = Path(wpmpc_gym.__file__).with_name("config.py").read_text()
    imported = {n.module for n in ast.walk(ast.parse(src)) if isinstance(n, ast.ImportFrom) and n.level == 1}
    assert imported <= {"files"}, imported  # files.py imports nothing of the package
    fsrc = Path(wpmpc_gym.__file__).with_name("files.py").read_text()
    assert not [n for n in ast.walk(ast.parse(fsrc)) if isinstance(n, ast.ImportFrom) and n.level >= 1]
    # and the checks that need the layers above still run
    import pytest

    with pytest.raises(wpmpc_gym.ConfigError, match="mission_options"):
        wpmpc_gym.EnvConfig(mission_options={"no_such_key": 1}).validate()
    with pytest.raises(wpmpc_gym.ConfigError, match="obstacle"):
        wpmpc_gym.env_config(obstacle={"kind": "no_such_kind"})


def test_render_leaves_the_callers_matplotlib_backend_alone() -> None:
    code = ("import matplotlib; matplotlib.use('svg')\n"
            "import gymnasium as gym, wpmpc_gym\n"
            "env = gym.make('WaypointQuad-v0', render_mode='rgb_array'); env.reset(seed=0)\n"
            "img = env.render(); print(img.shape, matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == "svg" and "(600, 800, 3)" in out.stdout


def test_the_env_spec_example_runs() -> None:
    import wpmpc_gym.env as env_module

    result = doctest.testmod(env_module, verbose=False)
    assert result.attempted >= 4 and result.failed == 0


def test_mpc_agent_is_a_policy_predictor() -> None:
    env = gym.make("WaypointQuad-v0")
    predictor: PolicyPredictor = MPCAgent.from_env(env, solver="daqp")  # mypy checks this line
    obs, _ = env.reset(seed=0)
    action, state = predictor.predict(obs, None, np.array([True]), True)
    assert action.shape == (3,) and state is None


def test_info_keys_are_the_documented_table() -> None:
    env = gym.make("WaypointQuad-v0")
    env.reset(seed=0)
    *_, info = env.step(np.array([0.0, 0.0, 9.81]))
    assert set(info) == set(INFO_KEYS) | set(SINGLE_ENV_KEYS)


def test_the_package_version_is_the_one_pyproject_declares() -> None:
    import tomllib
    from pathlib import Path

    meta = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert wpmpc_gym.__version__ == meta["project"]["version"]
