"""Ctrl-C: every path stops at once with one line and exit status 130, keeping what was complete
(marked partial); an interrupted OSQP solve is never a result; training keeps a resumable
checkpoint and says so in run.yaml."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

import wpmpc_gym  # noqa: F401
from experiments.evaluation.cli import INTERRUPTED
from experiments.evaluation.evaluate import main as evaluate_main

ROOT = Path(__file__).resolve().parents[1]

SET = """base_config: {paper}
agent: velocity
seeds: {{start: 0, count: {n}}}
axes:
  mission:
    - label: short
      env: {{random_mission: true, time_limit_s: {t}}}
"""


def _set(tmp_path: Path, n: int, t: float) -> Path:
    f = tmp_path / "set.yaml"
    f.write_text(SET.format(paper=ROOT / "configs/paper.yaml", n=n, t=t))
    return f


class _CtrlCAfter:
    """An agent (the velocity tracker's conventions) that presses Ctrl-C at its k-th call."""

    calls = 0
    at = 10**9

    def __init__(self, env):
        from agents.baselines import make_velocity_agent

        self.inner = make_velocity_agent(env)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        type(self).calls += 1
        if type(self).calls >= type(self).at:
            raise KeyboardInterrupt
        return self.inner.predict(obs, state, episode_start, deterministic)


def ctrl_c_agent(env):
    return _CtrlCAfter(env)


def test_serial_evaluation_keeps_the_complete_missions_marked_partial(tmp_path, capsys, monkeypatch):
    monkeypatch.syspath_prepend(str(Path(__file__).parent))
    _CtrlCAfter.calls, _CtrlCAfter.at = 0, 45  # 2 slots, 20 steps per mission: 4 complete by then
    out = tmp_path / "out"
    code = evaluate_main(["--scenarios", str(_set(tmp_path, 8, 2.0)), "--agent", "test_interrupt:ctrl_c_agent",
                          "--batch", "2", "--out", str(out), "--quiet", "--no-figures"])
    assert code == INTERRUPTED
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"wpmpc-evaluate: interrupted: kept the 4 complete missions of 8 in {out}/ (marked partial)"
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert len(rows) == 4
    assert "Partial: interrupted (Ctrl-C) after 4 of 8 missions" in (out / "summary.md").read_text()
    assert not (out / ".wpmpc.lock").exists()  # the claim is released


def test_an_interrupted_osqp_solve_is_an_interrupt_not_a_result(monkeypatch):
    import gymnasium as gym

    from agents.mpc import MPCAgent

    env = gym.make("WaypointQuad-v0")
    obs, _ = env.reset(seed=0)
    agent = MPCAgent.from_env(env, solver="osqp")
    agent.predict(obs)
    backend = next(v for v in _walk(agent) if hasattr(v, "_osqp"))
    real = backend._osqp

    class Interrupted:  # OSQP after catching SIGINT itself: status "interrupted", an iterate
        def update(self, **kw):
            real.update(**kw)

        def solve(self, **kw):
            res = real.solve(**kw)
            return SimpleNamespace(x=res.x, info=SimpleNamespace(status="interrupted", iter=res.info.iter))

    monkeypatch.setattr(backend, "_osqp", Interrupted())
    with pytest.raises(KeyboardInterrupt):
        agent.predict(obs)


def _walk(obj, depth=0, seen=None):
    """Every object reachable through attributes (to find the OSQP solver inside the agent)."""
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 4:
        return
    seen.add(id(obj))
    yield obj
    children = list(obj) if isinstance(obj, (list, tuple)) else list(getattr(obj, "__dict__", {}).values())
    for v in children:
        if isinstance(v, (int, float, str, bytes, np.ndarray)) or v is None:
            continue
        yield from _walk(v, depth + 1, seen)


def _worker_evaluation(tmp_path) -> subprocess.Popen:
    """``experiments.evaluate`` of 400 long MPC missions on two workers, in a session of its own."""
    f = _set(tmp_path, 400, 40.0)
    return subprocess.Popen([sys.executable, "-m", "experiments.evaluate", "--scenarios", str(f), "--agent", "mpc",
                             "--workers", "2", "--out", str(tmp_path / "out"), "--quiet", "--no-figures"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env={**os.environ, "PYTHONFAULTHANDLER": "1"})


def _communicate_or_dump(proc: subprocess.Popen, timeout: float) -> str:
    """The driver's stderr once it exits; if it has not exited within ``timeout``, SIGABRT makes
    its fault handler (``PYTHONFAULTHANDLER``) print every thread's stack, and the test fails with
    them: where the exit waits (it hung so twice in CI, never reproduced alone)."""
    try:
        return proc.communicate(timeout=timeout)[1]
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGABRT)
        err = proc.communicate(timeout=10)[1]
        pytest.fail(f"the driver did not exit within {timeout} s; its threads at SIGABRT:\n{err[-8000:]}")


@pytest.mark.slow
def test_ctrl_c_stops_a_worker_evaluation_at_once(tmp_path):
    proc = _worker_evaluation(tmp_path)
    time.sleep(12)  # the workers are flying
    t0 = time.perf_counter()
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    try:
        err = _communicate_or_dump(proc, 30)
    finally:
        if proc.poll() is None:
            proc.kill()
    took = time.perf_counter() - t0
    assert proc.returncode == INTERRUPTED, err[-2000:]
    assert took < 8, took
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("wpmpc-evaluate: interrupted")


def test_an_interrupted_commands_exit_is_bounded_when_something_holds_it():
    """run_command (every interruptible command's script entry): after an interrupted run, an exit
    held by a thread that never ends (as the interpreter's exit joins the worker pool's) still
    ends the process, with the interrupt's status, a few seconds later."""
    code = ("import threading, time\n"
            "from experiments.evaluation.cli import INTERRUPTED, run_command\n"
            "threading.Thread(target=time.sleep, args=(600,)).start()  # not a daemon: the exit joins it\n"
            "run_command(lambda: INTERRUPTED)\n")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, timeout=120, capture_output=True, text=True)
    assert r.returncode == INTERRUPTED, r.stderr
    assert time.perf_counter() - t0 < 30


@pytest.mark.slow
def test_sigterm_stops_a_worker_evaluation_and_its_workers(tmp_path):
    """``kill <pid>`` of the driver alone (SIGTERM, not the process group): the driver stops as on
    Ctrl-C, and the spawned workers it started stop with it (they used to fly on, orphaned)."""
    proc = _worker_evaluation(tmp_path)
    workers: list[int] = []
    try:
        for _ in range(120):  # the workers are flying once the driver has children
            time.sleep(0.25)
            workers = _children(proc.pid)
            if len(workers) >= 2:
                break
        assert len(workers) >= 2, "the driver never started its workers"
        time.sleep(3)
        os.kill(proc.pid, signal.SIGTERM)
        err = _communicate_or_dump(proc, 30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == INTERRUPTED, err[-2000:]
    assert "Traceback" not in err
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(p) for p in workers):
        time.sleep(0.2)
    assert not any(_alive(p) for p in workers), "workers outlived the driver"


def _children(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (from /proc)."""
    kids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                kids.append(int(d.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has stopped


def test_training_keeps_a_resumable_checkpoint_and_resumes(tmp_path):
    from test_ppo import _tiny_config

    from experiments.training.train import Trainer, load_config, train_seed

    cfg = _tiny_config(tmp_path)
    zoo, ours, path = load_config(cfg)
    ours = ours.replace(eval_freq_steps=1024)
    seen = []

    def press_ctrl_c(steps, res):
        seen.append(steps)
        if steps >= 1024:
            raise KeyboardInterrupt

    run = tmp_path / "seed0"
    with pytest.raises(KeyboardInterrupt):
        Trainer(zoo, ours, path, 0, run, None, 4096, on_validation=press_ctrl_c).run()
    meta = yaml.safe_load((run / "run.yaml").read_text())
    rec = meta["interrupted"]
    assert rec["env_steps"] >= 1024 and rec["model"] == "interrupted_model.zip"
    assert (run / "interrupted_model.zip").is_file() and (run / "interrupted_vecnormalize.pkl").is_file()
    assert "--resume" in rec["resume"] and set(meta["files"]) >= {"interrupted_model.zip", "model.zip"}
    from experiments.training.train import choose

    with pytest.raises(Exception, match="no finished runs"):
        choose(tmp_path)  # an interrupted run is not chosen
    cfg.write_text(cfg.read_text().replace("eval_freq_steps: 1000000000", "eval_freq_steps: 1024"))
    done = train_seed(str(cfg), 0, str(run), total_steps=4096, resume=True)
    assert done["resumed_at_steps"] == rec["env_steps"] and done["env_steps"] >= 4096
    assert "interrupted" not in yaml.safe_load((run / "run.yaml").read_text())
    steps = [int(r["env_steps"]) for r in csv.DictReader(open(run / "progress.csv"))]
    assert steps == sorted(steps) and steps[-1] >= 4096 and rec["env_steps"] in steps  # one file, in order


@pytest.mark.slow
def test_ctrl_c_stops_a_ray_evaluation(tmp_path):
    from test_distributed import ray_in_netns

    cmd, env, _ = ray_in_netns(["-m", "experiments.evaluation.evaluate", "--scenarios", str(_set(tmp_path, 400, 40.0)),
                                "--agent", "mpc", "--out", str(tmp_path / "out"), "--ray", "--quiet", "--no-figures"])
    import threading

    # SIGINT's default action in the child: a shell's background job (nohup ... &) inherits SIG_IGN,
    # with which Python installs no KeyboardInterrupt handler and the Ctrl-C below would be lost
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines: list[str] = []
    started = threading.Event()

    def read() -> None:  # stderr as it comes: Ray says when it has started
        assert proc.stderr is not None
        for line in proc.stderr:
            lines.append(line)
            if "Started a local Ray instance" in line:
                started.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    # Ray started (its first start in a fresh clone can take longer than a fixed wait, and a
    # SIGINT during its start-up is Ray's to swallow), then tasks flying
    assert started.wait(timeout=120), "".join(lines)[-2000:]
    time.sleep(8)
    t0 = time.perf_counter()
    os.kill(proc.pid, signal.SIGINT)  # the driver (unshare and sh exec it): Ray's own daemons are Ray's
    try:
        proc.wait(timeout=60)
        reader.join(timeout=10)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    took = time.perf_counter() - t0
    err = "".join(lines)
    assert proc.returncode == INTERRUPTED, err[-2000:]
    assert took < 30, took
    assert err.strip().splitlines()[-1].startswith("wpmpc-evaluate: interrupted")
