"""Threads in the user paths: the package's defaults against the other settings, idle and beside a busy core.

    python -m benchmarks.threads                      # about 25 minutes; writes results/benchmarks_threads.md
    python -m benchmarks.threads --quick --out /tmp/t.md   # a smoke run (a few paths, short work)

Each path (an SB3 PPO script as a user writes it, the project's trainer, the batched env alone,
the evaluation CLI) runs in a fresh child process under each setting: the defaults (nothing set:
what a user gets), ``NUMBA_NUM_THREADS=1``, ``OMP_WAIT_POLICY=PASSIVE`` (both OpenMP runtimes),
``torch.set_num_threads(1)`` in the script (where torch runs), and ``WPMPC_GYM_THREADS=off``
(numba's own threading, as before ``wpmpc_gym.threads``). Each is measured with the machine idle
and with one core held by a busy process (a Python ``while True`` loop), settings alternated
within each repeat; the table gives medians and each path's defaults against its best setting
in the same load. A path's rate is timed in the child after a warm-up (compile and the first
rollout), so imports and compilation are not in it (the CLI's is the whole command's wall time).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym.files import write_atomic

#: setting name -> environment variables of the child (``WPMPC_BENCH_TORCH1`` makes the child
#: call ``torch.set_num_threads(1)`` after importing torch, as a user's script would)
SETTINGS: dict[str, dict[str, str]] = {
    "defaults": {},
    "numba 1 thread": {"NUMBA_NUM_THREADS": "1"},
    "OMP passive": {"OMP_WAIT_POLICY": "PASSIVE"},
    "torch 1 thread": {"WPMPC_BENCH_TORCH1": "1"},
    "package threads off": {"WPMPC_GYM_THREADS": "off"},
}
#: paths without torch: its setting does not apply (CartPole: without wpmpc code, so the
#: package's own switch does not apply either)
NO_TORCH = {"batched env 16", "batched env 256", "evaluate --workers 2 (MPC)"}
RL_KW = {"observation": "rl", "normalize_actions": True, "random_mission": True}


def _torch() -> None:
    import torch

    if os.environ.get("WPMPC_BENCH_TORCH1"):
        torch.set_num_threads(1)


def _ppo(make_venv: Callable, n_steps: int, steps: int) -> float:
    _torch()
    from stable_baselines3 import PPO

    venv = make_venv()
    model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=256, n_epochs=2, seed=0, device="cpu")
    model.learn(n_steps * venv.num_envs)  # warm-up: compile, first rollout and update
    t = time.perf_counter()
    model.learn(steps)
    dt = time.perf_counter() - t
    venv.close()
    return steps / dt


def _gym_envs(n: int) -> list[Callable]:
    import gymnasium as gym

    import wpmpc_gym  # noqa: F401

    return [lambda: gym.make("WaypointQuad-v0", **RL_KW) for _ in range(n)]


def _sb3_vec(n: int) -> Callable:
    def make():
        from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

        return WaypointQuadSB3VecEnv(n, **RL_KW)
    return make


def _cartpole() -> object:
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env("CartPole-v1", n_envs=16)


def _batched(n: int, seconds: float) -> float:
    import numpy as np

    from wpmpc_gym.vector_env import WaypointQuadVectorEnv

    env = WaypointQuadVectorEnv(n, **RL_KW)
    env.reset(seed=0)
    a = np.zeros((n, 3), np.float32)
    for _ in range(5):
        env.step(a)
    k, t = 0, time.perf_counter()
    while time.perf_counter() - t < seconds:
        env.step(a)
        k += 1
    return k * n * 0.1 / (time.perf_counter() - t)  # simulated s per wall s


def _trainer(seconds: float) -> float:
    _torch()
    from experiments.training.train import train_seed

    torch1 = bool(os.environ.get("WPMPC_BENCH_TORCH1"))
    with tempfile.TemporaryDirectory() as d:
        meta = train_seed("configs/ppo/ppo.yaml", 99, os.path.join(d, "s"), budget_min=seconds / 60,
                          torch_threads=1 if torch1 else None)
    return float(meta["env_steps_per_s"])


def _evaluate(quick: bool) -> float:
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "experiments.evaluation.evaluate", "--scenarios",
               "ci" if quick else "random_fresh_300", "--agent", "mpc", "--workers", "2",
               "--no-figures", "--quiet", "--out", os.path.join(d, "out")]
        t = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return 1.0 / (time.perf_counter() - t)  # runs per second (the table shows seconds)


def paths(quick: bool) -> dict[str, Callable[[], float]]:
    """Path name -> a function measuring its rate in this process (higher is faster)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    s = 2 if quick else 1
    return {
        "SB3 PPO, 1 gym.make env": lambda: _ppo(lambda: DummyVecEnv(_gym_envs(1)), 512, 4096 // s),
        "SB3 PPO, DummyVecEnv(4)": lambda: _ppo(lambda: DummyVecEnv(_gym_envs(4)), 256, 8192 // s),
        "SB3 PPO, SubprocVecEnv(2)": lambda: _ppo(lambda: SubprocVecEnv(_gym_envs(2)), 512, 8192 // s),
        "SB3 PPO, WaypointQuadSB3VecEnv(16)": lambda: _ppo(_sb3_vec(16), 64, 32768 // s),
        "SB3 PPO, WaypointQuadSB3VecEnv(256)": lambda: _ppo(_sb3_vec(256), 16, 131072 // s),
        "trainer (configs/ppo/ppo.yaml)": lambda: _trainer(12.0 if quick else 40.0),
        # the control: torch's threads alone, no wpmpc code in the process
        "SB3 PPO, CartPole-v1 x 16 (no wpmpc code)": lambda: _ppo(_cartpole, 256, 32768 // s),
        "batched env 16": lambda: _batched(16, 1.0 if quick else 3.0),
        "batched env 256": lambda: _batched(256, 1.0 if quick else 3.0),
        "evaluate --workers 2 (MPC)": lambda: _evaluate(quick),
    }


UNITS = {"batched env 16": "simulated s / wall s", "batched env 256": "simulated s / wall s",
         "evaluate --workers 2 (MPC)": "s per run (random_fresh_300)",
         "trainer (configs/ppo/ppo.yaml)": "env steps / s"}


def _child(path: str, quick: bool) -> None:
    print(json.dumps({"rate": paths(quick)[path]()}))


def _measure(path: str, setting: str, quick: bool) -> float | None:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_NUM_THREADS", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "WPMPC_GYM_THREADS",
                        "OMP_NUM_THREADS", "WPMPC_BENCH_TORCH1")}
    env.update(SETTINGS[setting])
    args = [sys.executable, "-m", "benchmarks.threads", "--child", path] + (["--quick"] if quick else [])
    out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=900)
    if out.returncode != 0:
        print(f"  {path} / {setting}: failed: {out.stderr.strip().splitlines()[-1:]}", flush=True)
        return None
    return float(json.loads(out.stdout.strip().splitlines()[-1])["rate"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="a few paths, short work (a smoke run)")
    ap.add_argument("--repeats", type=int, default=2, help="alternating repeats per load (>= 1)")
    ap.add_argument("--only", action="append", default=[], help="run only paths containing this text")
    add_report_arguments(ap, "results/benchmarks_threads.md")
    if argv is None and "--child" in sys.argv:
        a = ap.parse_args(sys.argv[1:])
        _child(a.child, a.quick)
        return 0
    args = parse_report_args(ap, argv)
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    names = list(paths(args.quick))
    if args.quick:
        names = ["SB3 PPO, WaypointQuadSB3VecEnv(16)", "batched env 16", "batched env 256"]
    if args.only:
        names = [n for n in names if any(o in n for o in args.only)]
    results: dict[tuple[str, str, str], list[float]] = {}
    t0 = time.perf_counter()
    for load in ("idle", "one core busy"):
        busy = None
        if load != "idle":
            busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
            time.sleep(0.5)
        try:
            for rep in range(args.repeats):
                for path in names:
                    order = [s for s in SETTINGS if not (path in NO_TORCH and s == "torch 1 thread")
                             and not ("CartPole" in path and s in ("numba 1 thread", "package threads off"))]
                    if rep % 2:
                        order.reverse()
                    for setting in order:
                        r = _measure(path, setting, args.quick)
                        if r is not None:
                            results.setdefault((load, path, setting), []).append(r)
                    print(f"[{time.perf_counter() - t0:5.0f} s] {load}, repeat {rep + 1}: {path}", flush=True)
        finally:
            if busy is not None:
                busy.kill()
                busy.wait()
    text = report(results, names, args)
    print(text)
    write_atomic(args.out, text)
    return 0


def _fmt(path: str, rate: float) -> str:
    if path.startswith("evaluate"):
        return f"{1.0 / rate:.1f} s"
    return f"{rate:,.0f}"


def report(results: dict, names: list[str], args: argparse.Namespace) -> str:
    cmd = "python -m benchmarks.threads" + (" --quick" if args.quick else "") + \
        (f" --repeats {args.repeats}" if args.repeats != 2 else "")
    lines = ["# Threads in the user paths", "",
             f"`{cmd}` on {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}: "
             f"medians of {args.repeats} alternating repeats, each setting in a fresh process. Rates: SB3 "
             "paths and the trainer in env steps per wall second (after a warm-up), the batched env in "
             "simulated s per wall s, the CLI in wall seconds of the whole command (lower is better). "
             "'one core busy': a Python busy loop holds one of the cores throughout. "
             "Ratio: the defaults against the best setting of that row.", ""]
    settings = list(SETTINGS)
    lines += ["| load | path | " + " | ".join(settings) + " | defaults / best |",
              "|---|---|" + "---|" * len(settings) + "---|"]
    for load in ("idle", "one core busy"):
        for path in names:
            med = {s: statistics.median(v) for (ld, p, s), v in results.items() if ld == load and p == path}
            if not med:
                continue
            best = max(med.values())
            cells = [_fmt(path, med[s]) if s in med else "n/a" for s in settings]
            ratio = med.get("defaults", float("nan")) / best
            lines.append(f"| {load} | {path} | " + " | ".join(cells) + f" | {ratio:.2f} |")
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
