"""Bad input is refused before any work with one line naming the file and field; outputs are
never overwritten silently; entry points' --help runs nothing. One test per class of case."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from experiments.evaluation.evaluate import main as evaluate_main
from experiments.evaluation.scenarios import load_scenarios
from experiments.training.train import main as train_main
from wpmpc_gym.config import ConfigError, env_config

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "configs/paper.yaml"


def _err(capsys) -> str:
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_yaml_files_refuse_duplicate_keys_and_read_yaml_1_2_numbers(tmp_path):
    f = tmp_path / "dup.yaml"
    f.write_text("env:\n  reference_speed_m_s: 3.0\n  reference_speed_m_s: 4.0\n")
    with pytest.raises(ConfigError, match=r"dup.yaml.*line 3.*duplicate key 'reference_speed_m_s'"):
        env_config(f)
    g = tmp_path / "num.yaml"
    g.write_text("env:\n  detection_radius_m: 5e-1\n  time_limit_s: 2e1\n")
    cfg = env_config(g)  # YAML 1.1 would read both as strings
    assert cfg.detection_radius_m == 0.5 and cfg.time_limit_s == 20.0
    with pytest.raises(ConfigError, match="config must be a path"):
        gym.make("WaypointQuad-v0", config=123)


@pytest.mark.parametrize("seeds, match", [
    ("{start: 0, count: 0}", r"seeds.count must be an int >= 1"),
    ("{start: -5, count: 3}", r"seeds.start must be an int >= 0"),
    ("{start: a, count: 3}", r"seeds.start must be an int >= 0, got 'a'"),
    ("{start: 1.5, count: 3}", r"seeds.start must be an int >= 0, got 1.5"),
    ("[1, 2, 2]", r"lists \[2\] more than once"),
    ("[1, true]", r"no bools"),
])
def test_scenario_seed_specs_are_checked(tmp_path, seeds, match):
    f = tmp_path / "s.yaml"
    f.write_text(f"seeds: {seeds}\naxes:\n  a:\n    - {{label: x}}\n")
    with pytest.raises(ConfigError, match=match):
        load_scenarios(f)


def test_scenario_axes_are_checked(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text("axes:\n  mission: {from: missing.yaml}\n")
    with pytest.raises(ConfigError, match="refers to 'missing.yaml', which does not exist"):
        load_scenarios(f)
    f.write_text("axes:\n  a:\n    - {label: x, env: [1, 2]}\n")
    with pytest.raises(ConfigError, match=r"item 'x': env must be a mapping"):
        load_scenarios(f)


@pytest.mark.parametrize("kwargs, match", [
    ({"reference_speed": 1e6}, "beyond the plausible 50"),
    ({"thrust_max_n": [1, 1, 1e9]}, "more than the four rotors give"),
    ({"obstacle": {"box_min_m": [True, True, True], "box_max_m": [2, 2, 2]}}, "must hold numbers"),
    ({"obstacle": {"box_min_m": [10, 10, 10], "box_max_m": [10 + 1e-12, 11, 11]}}, "thinner than 1 mm"),
    ({"time_limit_s": 1e300}, "beyond the plausible 86400"),
    ({"obstacle": {"normals": np.vstack([np.eye(3), -np.eye(3)]).tolist(),
                   "offsets": [1e300, 1, 1, 1, 1, 1]}}, "beyond the plausible"),
    ({"obstacle": "cube"}, "cannot read 'cube'"),
])
def test_physically_meaningless_values_are_refused_by_the_config(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        env_config(**kwargs)


def test_an_mpc_cannot_be_built_from_a_config_the_env_refuses():
    from agents.mpc import MPCAgent, MPCConfig

    with pytest.raises(ConfigError, match="cannot read 'cube'"):
        MPCAgent(env_config(obstacle="cube"))
    with pytest.raises(ConfigError, match=r"horizon must be an int in \[1, 200\]"):
        MPCConfig(horizon=10 ** 6).validate()
    with pytest.raises(ValueError, match="more than 65536 vehicles"):
        gym.make_vec("WaypointQuad-v0", num_envs=10 ** 6, vectorization_mode="vector_entry_point")


def test_stepping_an_ended_episode_raises_reset_needed():
    env = gym.make("WaypointQuad-v0", time_limit_s=0.2)
    env.reset(seed=0)
    for _ in range(2):
        *_, term, trunc, _ = env.step(np.array([0.0, 0.0, 9.81]))
    assert trunc
    with pytest.raises(gym.error.ResetNeeded, match="episode has ended"):
        env.step(np.array([0.0, 0.0, 9.81]))
    env.reset()
    env.step(np.array([0.0, 0.0, 9.81]))  # a reset clears it


def _scenario(tmp_path):
    f = tmp_path / "one.yaml"
    f.write_text(f"base_config: {PAPER}\naxes:\n  m:\n    - {{label: short, env: {{time_limit_s: 0.5}}}}\n")
    return f


def test_evaluation_outputs_are_never_overwritten_silently(tmp_path, capsys, monkeypatch):
    sc = _scenario(tmp_path)
    out = tmp_path / "out"
    assert evaluate_main(["--scenarios", str(sc), "--out", str(out), "--quiet", "--no-figures"]) == 0
    before = (out / "episodes.csv").read_bytes()
    with pytest.raises(SystemExit) as e:
        evaluate_main(["--scenarios", str(sc), "--out", str(out), "--quiet", "--no-figures"])
    assert e.value.code == 2 and "already holds results" in _err(capsys)
    assert (out / "episodes.csv").read_bytes() == before
    assert evaluate_main(["--scenarios", str(sc), "--out", str(out), "--quiet", "--no-figures",
                          "--overwrite"]) == 0
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    with pytest.raises(SystemExit):
        evaluate_main(["--scenarios", str(sc), "--out", str(a_file), "--quiet"])
    assert "is a file, not a folder" in _err(capsys)
    monkeypatch.chdir(tmp_path)  # the default output: a new run folder, never an old one
    for k in ("", "-2"):
        assert evaluate_main(["--scenarios", str(sc), "--quiet", "--no-figures"]) == 0
        assert (tmp_path / f"runs/one-mpc{k}" / "episodes.csv").is_file()


def test_an_agent_factory_must_return_something_with_predict(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        evaluate_main(["--scenarios", str(_scenario(tmp_path)), "--out", str(tmp_path / "o"),
                       "--agent", "os:getcwd", "--quiet"])
    assert e.value.code == 2
    assert "an agent factory takes the env and returns an object with predict()" in _err(capsys)


def test_the_readme_training_command_leaves_a_shipped_run_untouched(tmp_path, capsys):
    shipped = ROOT / "results/ppo/seed1"
    if not shipped.is_dir():
        pytest.skip("no shipped run")
    copy = tmp_path / "ppo"
    shutil.copytree(shipped, copy / "seed1")
    snapshot = {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    with pytest.raises(SystemExit) as e:
        train_main(["--config", "configs/ppo/ppo.yaml", "--seeds", "1", "--out", str(copy)])
    assert e.value.code == 2 and "already holds a run" in _err(capsys)
    assert snapshot == {p: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    for bad, match in ((["--seeds", "-1"], "--seeds must be distinct ints >= 0"),
                       (["--budget-min", "-1"], "--budget-min must be > 0"),
                       (["--steps", "0"], "--steps must be >= 1"),
                       (["--choose", "--out", str(tmp_path / "none")], "is not a folder of runs")):
        with pytest.raises(SystemExit):
            train_main(bad + ([] if "--out" in bad else ["--out", str(tmp_path / "new")]))
        assert match in _err(capsys)


#: the commands users type (the experiments ones are the aliases of experiments/*.py)
ENTRY_POINTS = ["experiments.evaluate", "experiments.train", "experiments.compare",
                "experiments.adversarial", "experiments.cube_placement", "experiments.diff_results",
                "experiments.netns", "experiments.hold", "experiments.learning_speed",
                "experiments.fingerprint", "experiments.videos", "experiments.tune",
                "experiments.studies.courses",
                "benchmarks.run", "benchmarks.physics", "benchmarks.avoidance",
                "benchmarks.distributed", "benchmarks.inner_loop", "benchmarks.mpc_accuracy",
                "benchmarks.reliability", "benchmarks.render", "benchmarks.training", "benchmarks.pipelined"]


@pytest.mark.slow
def test_help_of_every_entry_point_runs_nothing():
    def tree():
        r = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain"], capture_output=True, text=True)
        return r.stdout if r.returncode == 0 else None

    before = tree()
    for mod in ENTRY_POINTS:
        r = subprocess.run([sys.executable, "-m", mod, "--help"], cwd=ROOT, capture_output=True,
                           text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
        assert r.returncode == 0 and "usage" in r.stdout.lower(), (mod, r.stderr[-500:])
    assert tree() == before  # nothing written


def test_atomic_writes_get_the_usual_file_permissions(tmp_path):
    from wpmpc_gym.files import write_atomic

    umask = os.umask(0o022)
    try:
        p = write_atomic(tmp_path / "r.md", "x")
    finally:
        os.umask(umask)
    assert p.stat().st_mode & 0o777 == 0o644
