"""The shipped hyperparameter files train unchanged in RL Zoo (rl_zoo3.train)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_rl_zoo_trains_2000_steps_from_the_shipped_file(algo, tmp_path):
    pytest.importorskip("rl_zoo3")
    conf = ROOT / "configs" / algo / f"{algo}.yaml"
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", "WaypointQuad-v0",
           "--gym-packages", "wpmpc_gym", "-conf", str(conf), "-n", "2000", "--seed", "0",
           "--log-folder", str(tmp_path), "--eval-freq", "-1", "--device", "cpu", "--verbose", "0",
           "--n-eval-envs", "1"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    saved = list((tmp_path / algo).glob("WaypointQuad-v0_*/WaypointQuad-v0.zip"))
    assert len(saved) == 1, out.stdout[-2000:]
    # RL Zoo kept our normalization and env kwargs
    run = saved[0].parent
    assert (run / "WaypointQuad-v0" / "vecnormalize.pkl").is_file()
    args = (run / "WaypointQuad-v0" / "config.yml").read_text()
    assert "p_paper_like" in args
    # PPO's reward normalization; SAC's fixed reward scale and discounted termination charge
    if algo == "ppo":
        assert "clip_reward" in args
    else:
        assert "termination_discount" in args and "norm_reward: false" in args
