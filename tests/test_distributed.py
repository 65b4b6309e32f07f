"""Serial, local worker processes and local Ray give the same files; a failing worker is reported."""

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from experiments.evaluation.evaluate import main
from experiments.studies import netns

ROOT = Path(__file__).resolve().parents[1]
CI = str(ROOT / "configs/scenarios/ci.yaml")
FILES = ("episodes.csv", "summary.md", "outcome.md", "figure2_traj1_none_paper_gains.png")


def ray_in_netns(args: list[str]) -> tuple[list[str], dict, Path]:
    """A command line run with a local Ray instance in a loopback-only namespace: (the wrapped
    command, its environment, Ray's log folder); skips where Ray or namespaces are unavailable."""
    pytest.importorskip("ray", reason='ray not installed (pip install -e ".[ray]")')
    ok, why = netns.available()
    if not ok:
        pytest.skip(why)
    logs = Path(tempfile.mkdtemp(prefix="r", dir="/tmp"))  # AF_UNIX paths are short (107 bytes)
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_TMPDIR": str(logs)}
    return netns.wrap([sys.executable, *args]), env, logs


def _same(a: Path, b: Path) -> None:
    for f in FILES:
        assert (a / f).read_bytes() == (b / f).read_bytes(), f


@pytest.mark.slow
def test_workers_give_the_serial_results_byte_for_byte(tmp_path):
    assert main(["--scenarios", CI, "--out", str(tmp_path / "w2"), "--workers", "2", "--quiet"]) == 0
    _same(tmp_path / "w2", ROOT / "results/ci")  # the committed serial run


@pytest.mark.slow
def test_local_ray_in_a_loopback_namespace_gives_the_serial_results(tmp_path):
    cmd, env, logs = ray_in_netns(["-m", "experiments.evaluation.evaluate", "--scenarios", CI, "--out",
                                   str(tmp_path / "ray"), "--ray", "--quiet"])
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    _same(tmp_path / "ray", ROOT / "results/ci")
    assert any(logs.rglob("*.log")), "no Ray logs found"
    assert netns.foreign_addresses(logs) == set()  # Ray used 127.0.0.1 throughout


class _FailingAgent:
    """Velocity tracking that raises on the mission with v_ref = 4 m/s (read from its
    observation row): a failure inside a batch, which the runner must pin on that mission."""

    def __init__(self, env):
        from agents.baselines import VelocityTrackingAgent

        self.inner = VelocityTrackingAgent(env)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        from wpmpc_gym.observation import OBS_REFERENCE_SPEED

        if np.any(np.atleast_2d(obs)[:, OBS_REFERENCE_SPEED] == 4.0):
            raise RuntimeError("injected failure")
        return self.inner.predict(obs, state, episode_start, deterministic)


def failing_agent(env):
    """The factory of ``_FailingAgent``, for the test below."""
    return _FailingAgent(env)


@pytest.mark.slow
def test_a_failing_worker_names_its_scenario_and_the_finished_episodes_are_written(tmp_path, capsys):
    sc = tmp_path / "three.yaml"
    sc.write_text(f"base_config: {ROOT / 'configs/paper.yaml'}\naxes:\n  speed:\n"
                  + "".join(f"    - {{label: '{v}', env: {{reference_speed_m_s: {v}, time_limit_s: 3.0}}}}\n"
                            for v in (3.0, 4.0, 5.0)))
    code = main(["--scenarios", str(sc), "--out", str(tmp_path / "out"), "--workers", "2", "--quiet",
                 "--agent", "test_distributed:failing_agent", "--no-figures"])
    assert code == 1
    err = capsys.readouterr().err
    assert "FAILED: scenario '4.0' (seed 0): RuntimeError: injected failure" in err
    rows = (tmp_path / "out" / "episodes.csv").read_text().splitlines()
    # the run is marked partial: the finished episodes, then the failed one with its error
    assert rows[0].endswith(",error") and len(rows) == 4
    assert rows[1].startswith("3.0") and rows[2].startswith("5.0") and rows[1].endswith(",")
    # the error names where it was raised, across the worker boundary
    assert rows[3].startswith("4.0,") and "injected failure [raised at test_distributed.py:" in rows[3]
    assert rows[3].endswith(" in predict]")
    assert "Partial result: 1 episode(s) failed" in (tmp_path / "out" / "summary.md").read_text()
