"""The last unclear messages and silently accepted inputs: each refused in one line naming the
problem, or handled as the convention says; files are trusted only with their fingerprints;
a second run into a claimed output folder is refused."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from experiments.evaluation.agent_spec import make_agent_factory
from experiments.evaluation.evaluate import main as evaluate_main
from wpmpc_gym.config import ConfigError, env_config
from wpmpc_gym.files import LOCK_NAME, FileFormatError, claim_folder, load_yaml_file
from wpmpc_gym.vector_env import WaypointQuadVectorEnv

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "results" / "ppo"


def _err(capsys) -> str:
    return capsys.readouterr().err.strip().splitlines()[-1]


# ------------------------------------------------------------------ files and their messages


def test_a_file_that_is_not_utf8_names_the_file_and_line(tmp_path):
    f = tmp_path / "latin1.yaml"
    f.write_bytes("env:\n  reference_speed_m_s: 3.0  # vitesse r\xe9f\xe9rence\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1.yaml', line 2: not UTF-8"):
        env_config(f)


def test_a_merge_key_may_be_overridden_but_a_key_not_given_twice(tmp_path):
    f = tmp_path / "merge.yaml"
    f.write_text("d: &d {a: 1, b: 2}\nx: {<<: *d, b: 3}\n")
    assert load_yaml_file(f)["x"] == {"a": 1, "b": 3}
    f.write_text("d: &d {a: 1}\ne: &e {a: 5, c: 6}\nx: {<<: [*d, *e], c: 7}\n")
    assert load_yaml_file(f)["x"] == {"a": 1, "c": 7}  # earlier merge sources win, own keys win
    f.write_text("d: &d {a: 1}\nx: {<<: *d, b: 3, b: 4}\n")
    with pytest.raises(FileFormatError, match="duplicate key 'b'"):
        load_yaml_file(f)


def test_scenarios_given_a_folder_say_so(tmp_path, capsys):
    with pytest.raises(SystemExit):
        evaluate_main(["--scenarios", str(tmp_path), "--out", str(tmp_path / "o"), "--quiet"])
    assert "is a folder" in _err(capsys)


def test_a_dangling_out_symlink_is_named(tmp_path, capsys):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "nowhere")
    with pytest.raises(SystemExit):
        evaluate_main(["--scenarios", "ci", "--out", str(link), "--quiet"])
    err = _err(capsys)
    assert "symbolic link" in err and "nowhere" in err


def test_ray_missing_is_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(SystemExit):
        evaluate_main(["--scenarios", "ci", "--out", str(tmp_path / "o"), "--ray", "--quiet"])
    assert _err(capsys).endswith('--ray needs Ray: pip install -e ".[ray]"')


def test_an_obstacle_or_agent_module_raising_on_import_is_named(tmp_path, monkeypatch):
    (tmp_path / "broken_mod.py").write_text("raise RuntimeError('boom at import')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match=r"importing module 'broken_mod' raised RuntimeError: boom at import"):
        env_config(None, obstacle={"kind": "broken_mod:Prism"})
    with pytest.raises(ConfigError, match=r"importing module 'broken_mod' raised RuntimeError"):
        make_agent_factory("broken_mod:make")


# ------------------------------------------------------------------ the batched env's reset options


def test_env_options_are_checked_before_any_env_is_reset():
    env = WaypointQuadVectorEnv(4, random_mission=True)
    env.reset(seed=0)
    before = [m.waypoints.copy() for m in env.missions]
    state = [r.bit_generator.state for r in env._b.rngs]
    ok = {"reference_speed_m_s": 2.0}
    for bad, match in [([ok, ok, {"reference_speed_m_s": -1.0}, ok], "reference_speed_m_s"),
                       ([ok, ok, "fast", ok], r"env_options\[2\] must be a mapping"),
                       ((o for o in [ok] * 4), "must be a list of 4 mappings"),
                       ([ok] * 3, "one entry per env")]:
        with pytest.raises((ValueError, ConfigError), match=match):
            env.reset(seed=5, options={"env_options": bad})
        assert all(np.array_equal(a.waypoints, b) for a, b in zip(env.missions, before))
        assert [r.bit_generator.state for r in env._b.rngs] == state  # no draw, no reseed
    # and a good set resets every env as four single envs reset with the same seeds and options
    opts = [ok, None, ok, None]
    obs, _ = env.reset(seed=5, options={"env_options": opts})
    for i, opt in enumerate(opts):
        o, _ = gym.make("WaypointQuad-v0", random_mission=True).reset(seed=5 + i, options=opt)
        np.testing.assert_array_equal(obs[i], o)


# ------------------------------------------------------------------ learned agents and their files


def _shipped_run(tmp_path: Path) -> Path:
    src = next(p for p in sorted(SHIPPED.glob("seed*")) if (p / "model.zip").is_file())
    dst = tmp_path / src.name
    shutil.copytree(src, dst)
    return dst


def test_a_run_folder_without_run_yaml_and_a_missing_folder_are_named(tmp_path):
    run = _shipped_run(tmp_path)
    (run / "run.yaml").unlink()
    with pytest.raises(ConfigError, match=r"has no run.yaml"):
        make_agent_factory(str(run))
    with pytest.raises(ConfigError, match=r"run.yaml' is missing"):
        make_agent_factory(f"ppo:{run}")
    with pytest.raises(ConfigError, match="no such run folder or model file"):
        make_agent_factory(str(tmp_path / "no" / "such_run"))


def test_another_runs_normalization_or_model_is_refused_by_fingerprint(tmp_path):
    run = _shipped_run(tmp_path)
    make_agent_factory(str(run))  # the shipped files match their fingerprints
    shutil.copy(run / "last_vecnormalize.pkl", run / "vecnormalize.pkl")  # another run's statistics
    with pytest.raises(ConfigError, match=r"vecnormalize.pkl' does not match the fingerprint"):
        make_agent_factory(str(run))
    run2 = _shipped_run(tmp_path / "b")
    text = (run2 / "run.yaml").read_text()
    (run2 / "run.yaml").write_text(text[: text.index("\nfiles:") + 1])
    with pytest.raises(ConfigError, match="records no fingerprints"):
        make_agent_factory(str(run2))
    from experiments.training.fingerprint import main as fp_main

    assert fp_main([str(run2)]) == 0  # vouched for again
    make_agent_factory(str(run2))


def test_predict_on_another_layout_names_the_sizes():
    from agents.learned import LearnedAgent

    run = next(p for p in sorted(SHIPPED.glob("seed*")) if (p / "model.zip").is_file())
    agent = LearnedAgent.load(run)
    paper_obs = gym.make("WaypointQuad-v0").reset(seed=0)[0]
    with pytest.raises(ValueError, match=r"observation of shape \(61,\); this PPO policy reads"):
        agent.predict(paper_obs)


# ------------------------------------------------------------------ silently accepted configs


def test_inner_loop_gains_outside_the_stable_range_are_refused():
    with pytest.raises(ConfigError, match=r"stable range.*Kd > tau Kp = 1e\+04"):
        env_config(None, vehicle={"attitude_kp_1_s2": 1e6, "attitude_kd_1_s": 1e3})
    with pytest.raises(ConfigError, match=r"Kd dt < 2"):
        env_config(None, vehicle={"attitude_kp_1_s2": 1e3, "attitude_kd_1_s": 3e3})
    env_config("fast_inner_loop")  # the shipped fast variant (Kp 400, Kd 40) is inside


def test_a_last_waypoint_without_room_to_hold_is_refused():
    with pytest.raises(ConfigError, match=r"last waypoint .* 0 m from a face .* hold_radius_m=1.0"):
        env_config(None, waypoints_m=[[0, 0, 0], [50, 5, 5]])
    env_config(None, waypoints_m=[[0, 0, 0], [49, 5, 5]])
    env_config(None, waypoints_m=[[-5, 0, 0], [10, 5, 5]])  # only the last needs the room


def test_gymnasium_check_env_passes_without_pygame(monkeypatch):
    code = ("import sys; sys.modules['pygame'] = None\n"
            "import importlib.util as u; real = u.find_spec\n"
            "u.find_spec = lambda n, *a: None if n == 'pygame' else real(n, *a)\n"
            "import gymnasium as gym, wpmpc_gym\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "env = gym.make('WaypointQuad-v0')\n"
            "check_env(env.unwrapped)\n"
            "assert env.unwrapped.metadata['render_modes'] == ['rgb_array']\n"
            "from wpmpc_gym.env import WaypointQuadEnv\n"
            "try:\n    WaypointQuadEnv(render_mode='human')\n"
            "except ValueError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    assert 'needs pygame: pip install -e ".[render]"' in out.stdout


# ------------------------------------------------------------------ concurrent runs


def test_a_claimed_output_folder_refuses_a_second_run_and_a_stale_lock_is_taken_over(tmp_path, capsys):
    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        out.mkdir()
        (out / LOCK_NAME).write_text(json.dumps({"pid": holder.pid, "host": os.uname().nodename,
                                                 "started": "now", "command": "python -m experiments.evaluate"}))
        with pytest.raises(SystemExit):
            evaluate_main(["--scenarios", "ci", "--out", str(out), "--quiet", "--no-figures"])
        assert f"is in use by pid {holder.pid}" in _err(capsys)
    finally:
        holder.kill()
        holder.wait()
    # the holder is gone: its lock is stale, taken over with a line, and released at the end
    with claim_folder(out) as claim:
        assert json.loads(claim.path.read_text())["pid"] == os.getpid()
        with pytest.raises(FileFormatError, match=f"in use by pid {os.getpid()}"):
            claim_folder(out)
    assert "ended without releasing it" in capsys.readouterr().err
    assert not (out / LOCK_NAME).exists()


# ------------------------------------------------------------------ every input parsed once


def _count_reads(monkeypatch, module, name: str) -> list[str]:
    """The file names ``module.name`` (a loader taking a path) is called with, from now on."""
    reads: list[str] = []
    real = getattr(module, name)

    def counting(path):
        reads.append(Path(path).name)
        return real(path)

    monkeypatch.setattr(module, name, counting)
    return reads


def test_one_evaluation_reads_its_scenario_file_once(tmp_path, monkeypatch):
    import wpmpc_gym.files

    reads = _count_reads(monkeypatch, wpmpc_gym.files, "load_yaml_file")
    assert evaluate_main(["--scenarios", "ci", "--out", str(tmp_path / "o"), "--quiet", "--no-figures"]) == 0
    assert reads.count("ci.yaml") == 1, reads


def test_one_evaluation_merges_each_mpc_config_once(tmp_path, monkeypatch):
    import agents.mpc.config as mpc_config

    reads = _count_reads(monkeypatch, mpc_config, "load_yaml")
    monkeypatch.setattr(mpc_config, "_LAYERED", {})
    # one agent per episode (--batch 1): 4 missions on one base file
    assert evaluate_main(["--scenarios", "ci", "--out", str(tmp_path / "o"), "--quiet", "--no-figures",
                          "--batch", "1"]) == 0
    assert len(reads) == 1, reads


@pytest.mark.parametrize("agent", ["mpc", "results/ppo/seed3"])
def test_one_evaluation_parses_its_agent_spec_once(tmp_path, monkeypatch, agent):
    from experiments.evaluation.agent_spec import AgentSpec

    parsed: list[str] = []
    real = AgentSpec.parse.__func__

    def counting(cls, spec):
        if not isinstance(spec, AgentSpec):
            parsed.append(spec)
        return real(cls, spec)

    monkeypatch.setattr(AgentSpec, "parse", classmethod(counting))
    ci = str(ROOT / "configs/scenarios/ci.yaml")
    assert evaluate_main(["--scenarios", ci, "--agent", str(ROOT / agent) if "/" in agent else agent,
                          "--out", str(tmp_path / "o"), "--quiet", "--no-figures"]) == 0
    assert len(parsed) == 1, parsed


def test_an_agent_factory_declares_the_env_conventions_it_needs(tmp_path, monkeypatch):
    (tmp_path / "rl_agents.py").write_text(
        "import numpy as np\n"
        "class Hover:\n"
        "    def __init__(self, env):\n"
        "        self.dim = env.observation_space.shape[-1]\n"
        "    def predict(self, obs, state=None, episode_start=None, deterministic=True):\n"
        "        assert np.shape(obs)[-1] == self.dim\n"
        "        return np.zeros(np.shape(obs)[:-1] + (3,)), None\n"
        "    def reset(self):\n"
        "        pass\n"
        "def make(env):\n"
        "    assert env.unwrapped.config.observation == 'rl' if hasattr(env, 'unwrapped') else True\n"
        "    return Hover(env)\n"
        "make.env_overrides = {'observation': 'rl', 'normalize_actions': True}\n"
        "def bad(env):\n"
        "    return Hover(env)\n"
        "bad.env_overrides = {'time_limit_s': 1.0}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    factory = make_agent_factory("rl_agents:make")
    assert factory.env_overrides == {"observation": "rl", "normalize_actions": True}
    assert evaluate_main(["--scenarios", "ci", "--agent", "rl_agents:make", "--out", str(tmp_path / "o"),
                          "--quiet", "--no-figures"]) == 0
    with pytest.raises(ConfigError, match=r"env_overrides may only declare .*'time_limit_s'"):
        make_agent_factory("rl_agents:bad")


def test_sb3_env_options_are_checked_before_any_env_is_reset():
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    venv = WaypointQuadSB3VecEnv(3, random_mission=True)
    venv.seed(1)
    venv.reset()
    before = [m.waypoints.copy() for m in venv._b.core.missions]
    venv.set_options([{"reference_speed_m_s": 2.0}, {"reference_speed_m_s": -1.0}, {}])
    with pytest.raises(ConfigError, match="reference_speed_m_s"):
        venv.reset()
    assert all(np.array_equal(a.waypoints, b) for a, b in zip(venv._b.core.missions, before))
    venv.set_options([{}, 5, {}])
    with pytest.raises(ValueError, match=r"env_options\[1\] must be a mapping"):
        venv.reset()


def test_a_read_only_checkout_and_home_move_the_kernel_cache_to_the_temporary_folder(tmp_path):
    code = ("import warnings, numba\n"
            "from wpmpc_gym import kernel_cache as kc\n"
            "kc._writable = lambda folder: 'wpmpc_gym-numba' in str(folder)\n"
            "numba.config.CACHE_DIR = ''\n"
            "with warnings.catch_warnings(record=True) as w:\n"
            "    warnings.simplefilter('always')\n"
            "    where = kc.ensure_writable_cache(kc.__file__.rsplit('/', 1)[0])\n"
            "print(where, numba.config.CACHE_DIR == where, [str(x.message) for x in w])\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={**os.environ, "NUMBA_CACHE_DIR": ""})
    assert out.returncode == 0, out.stderr[-2000:]
    assert "wpmpc_gym-numba" in out.stdout and "True" in out.stdout and "read-only" in out.stdout


def test_train_names_a_dangling_out_symlink(tmp_path, capsys):
    from experiments.training.train import main as train_main

    link = tmp_path / "runs"
    link.symlink_to(tmp_path / "gone")
    with pytest.raises(SystemExit):
        train_main(["--config", "configs/ppo/ppo.yaml", "--out", str(link), "--steps", "10"])
    assert "symbolic link" in _err(capsys)
