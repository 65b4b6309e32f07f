"""A regular (non-editable) install finds the shipped configs and scenario sets by name from any
directory: the wheel carries them as package data."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_a_wheel_installed_elsewhere_finds_the_shipped_configs_by_name(tmp_path):
    wheels = tmp_path / "wheels"
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(wheels), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    wheel = next(wheels.glob("wpmpc_gym-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for f in ("wpmpc_gym/configs/paper.yaml", "wpmpc_gym/configs/scenarios/ci.yaml",
              "wpmpc_gym/configs/ppo/ppo.yaml", "wpmpc_gym/configs/sac/sac.yaml",
              "experiments/evaluation/report_page.html", "experiments/evaluation/vendor/plotly-gl3d.min.js"):
        assert f in names, f
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site),
                        str(wheel)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}  # the installed copy, not this checkout
    code = ("import gymnasium as gym, wpmpc_gym\n"
            "env = gym.make('WaypointQuad-v0', config='paper')\n"
            "obs, _ = env.reset(seed=0)\n"
            "print(wpmpc_gym.__file__, obs.dtype, env.unwrapped.config.dtype)\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=elsewhere, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.startswith(str(site)) and "float64" in r.stdout  # paper.yaml sets float64
    r = subprocess.run([sys.executable, "-m", "experiments.evaluate", "--scenarios", "ci", "--solver", "daqp",
                        "--out", "out", "--no-figures", "--quiet"], cwd=elsewhere, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (elsewhere / "out" / "episodes.csv").is_file()
