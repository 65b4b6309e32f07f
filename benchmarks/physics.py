"""Physics benchmark: integrator accuracy and order, kernel and env throughput, each measured
against the 0.2 kernel side by side in the same run, and the peer simulators where installed.
Prints and writes results/benchmarks_physics.md.

    python -m benchmarks.physics                # about two minutes
    python -m benchmarks.physics --quick        # a few seconds, for CI
    python -m benchmarks.physics --baseline-ref e188fcf   # today's env vs that commit's (git)

Sections:
1. Accuracy: open-loop rotor commands changing every 10 ms for 0.5 s (the motors never settle),
   position error against a step of dt/32 at dt = 1, 0.5, 0.25 ms; observed order log2 of the
   error ratio. The 0.2 kernel (``benchmarks/legacy_kernel.py``) beside today's.
2. Kernel: ``dynamics.advance`` alone, 100 physics steps (one control period) per call, against
   the 0.2 kernel on the same inputs.
3. Env through the public APIs (``gym.make`` with its default wrappers, ``gym.make_vec`` with
   the vector entry point), today's checkout and, with ``--baseline-ref``, the env of that git
   commit run in a subprocess from a temporary worktree in the same run.
4. Peers (not dependencies of the project; measured where importable): crazyflow's gymnasium
   vector env and RotorPy's batched ``QuadrotorEnv``, each at its own default rates (stated).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from experiments.evaluation.cli import add_report_arguments, parse_report_args
from wpmpc_gym.files import write_atomic

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "e188fcf"  # wpmpc-gym 0.2.0 plus review mends, before the kernel work


def _median_time(fn, repeats: int) -> float:
    fn()
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


# ---------------------------------------------------------------- 1. accuracy
def accuracy(seconds: float = 0.5) -> dict[str, list[float]]:
    from benchmarks import legacy_kernel
    from wpmpc_gym import dynamics
    from wpmpc_gym.config import VehicleConfig
    from wpmpc_gym.vehicle import hover_rotor_speed, param_vector

    v = VehicleConfig()
    p = param_vector(v)
    w_h = hover_rotor_speed(v)
    commands = w_h * (1 + np.random.default_rng(0).uniform(-0.1, 0.1, (int(round(seconds / 0.01)), 4)))

    def run(advance, dt):
        s = dynamics.hover_state(1, np.zeros(3), w_h)
        for c in commands:
            advance(s, c[None, :], np.zeros((1, 3)), p, int(round(0.01 / dt)), dt)
        return s[0, :3]

    out = {}
    def today(s, c, fd, p, n_sub, dt):
        dynamics.advance_open_loop(dynamics.vehicles(s, p), c, fd, n_sub, dt)

    for name, adv in (("0.2 kernel", legacy_kernel.advance_open_loop), ("today", today)):
        ref = run(adv, 1e-3 / 32)
        out[name] = [float(np.linalg.norm(run(adv, dt) - ref)) for dt in (1e-3, 5e-4, 2.5e-4)]
    return out


# ---------------------------------------------------------------- 2. kernel
KERNELS = ("0.2 kernel", "126e0c9 kernel", "today", "today, own masses")


def _kernel_calls(n: int) -> dict:
    """One control step of n vehicles for each of ``KERNELS``, as argument-free callables."""
    from benchmarks import legacy_kernel, shared_params_kernel
    from wpmpc_gym import dynamics
    from wpmpc_gym.config import VehicleConfig
    from wpmpc_gym.obstacle import Polytope
    from wpmpc_gym.records import World, empty_obstacles
    from wpmpc_gym.vehicle import P_MASS, hover_rotor_speed, param_vector

    v = VehicleConfig()
    p = param_vector(v)
    normals_1, offsets_1 = Polytope.box([9, 1, 1], [10, 2, 2]).padded(8)
    cmd, fd = np.tile([0.2, 0.1, 9.9], (n, 1)), np.zeros((n, 3))
    normals, offsets, nf = np.tile(normals_1, (n, 1, 1)), np.tile(offsets_1, (n, 1)), np.full(n, 6)
    lo, hi, rec = np.full(3, -1e3), np.full(3, 1e3), np.zeros((n, 5))
    obstacles = empty_obstacles(n, 1, 8)
    obstacles.normals[:, 0], obstacles.offsets[:, 0], obstacles.n_faces[:, 0] = normals, offsets, nf
    world = World(1e-3, 100, lo, hi)
    masses = np.tile(p, (n, 1))
    masses[:, P_MASS] *= np.linspace(0.8, 1.2, n)
    s_old, s_shared, s_today, s_own = (dynamics.hover_state(n, np.zeros(3), hover_rotor_speed(v))
                                       for _ in range(4))
    veh, own = dynamics.vehicles(s_today, p), dynamics.vehicles(s_own, masses)
    return {
        "0.2 kernel": lambda: legacy_kernel.advance(s_old, cmd, fd, p, 100, 1e-3, normals, offsets,
                                                    nf, lo, hi, rec),
        "126e0c9 kernel": lambda: shared_params_kernel.advance(s_shared, cmd, fd, p, 100, 1e-3, normals,
                                                               offsets, nf, lo, hi, rec),
        "today": lambda: dynamics.advance(veh, cmd, fd, obstacles, world, rec),
        "today, own masses": lambda: dynamics.advance(own, cmd, fd, obstacles, world, rec),
    }


def kernel_rates(ns: tuple[int, ...], repeats: int) -> list[tuple[int, dict[str, float]]]:
    """Vehicle-steps/s per batch size of: the 0.2 kernel, the shared-parameter kernel of
    126e0c9 (``benchmarks/shared_params_kernel.py``), today's per-vehicle kernel with identical
    parameters and with a different mass per vehicle. Timed in interleaved rounds (one call of
    each per round), medians over ``repeats`` rounds, so that drift hits all alike."""
    rows = []
    for n in ns:
        calls = _kernel_calls(n)
        times: dict[str, list[float]] = {k: [] for k in KERNELS}
        for f in calls.values():  # compile and warm up
            f(), f()
        for _ in range(repeats):
            for k in KERNELS:
                t0 = time.perf_counter()
                calls[k]()
                times[k].append(time.perf_counter() - t0)
        rows.append((n, {k: n * 100 / float(np.median(t)) for k, t in times.items()}))
    return rows


def obstacle_set_rates(n: int, k: int, repeats: int) -> dict[str, float]:
    """Today's kernel at n vehicles with one obstacle and with ``k`` obstacles each (vehicle-
    steps/s), and the batched env's control steps/s (``QuadBatch.step``: the kernel plus the
    nearest point of every obstacle and the observation's slots) with one and with k, each pair
    interleaved in rounds."""
    from wpmpc_gym import dynamics
    from wpmpc_gym.config import env_config
    from wpmpc_gym.core import QuadBatch
    from wpmpc_gym.mission import Mission
    from wpmpc_gym.records import World, empty_obstacles
    from wpmpc_gym.vehicle import hover_rotor_speed, param_vector

    boxes = [{"box_min_m": [3.0 + 2.5 * i, 3.0 + (i % 3), 2.0 + (i % 2)],
              "box_max_m": [4.0 + 2.5 * i, 4.0 + (i % 3), 3.0 + (i % 2)]} for i in range(k)]
    cfgs = {1: env_config(), k: env_config(obstacles=boxes, max_obstacles=k)}
    calls = {}
    for kk, cfg in cfgs.items():
        shapes = cfg.obstacle_shapes
        obstacles = empty_obstacles(n, kk, 8)
        for o, s in enumerate(shapes):
            obstacles.normals[:, o], obstacles.offsets[:, o] = s.padded(8)
            obstacles.n_faces[:, o] = s.n_faces
        s0 = dynamics.hover_state(n, np.random.default_rng(0).uniform(0, 5, (n, 3)), hover_rotor_speed(cfg.vehicle))
        veh = dynamics.vehicles(s0, param_vector(cfg.vehicle))
        cmd, fd, rec = np.tile([0.2, 0.1, 9.9], (n, 1)), np.zeros((n, 3)), np.zeros((n, 5))
        world = World(1e-3, 100, np.full(3, -1e3), np.full(3, 1e3))
        calls[f"kernel {kk}"] = (lambda veh=veh, cmd=cmd, fd=fd, o=obstacles, w=world, r=rec:
                                 dynamics.advance(veh, cmd, fd, o, w, r))
        core = QuadBatch(cfg.replace(position_min_m=(-1e3,) * 3, position_max_m=(1e3,) * 3), n)
        mission = Mission.from_config(cfg)
        for i in range(n):
            core.reset_vehicle(i, mission, np.zeros(3))
        calls[f"env {kk}"] = lambda core=core, cmd=cmd: core.step(cmd)
    times: dict[str, list[float]] = {key: [] for key in calls}
    for f in calls.values():
        f(), f()
    for _ in range(repeats):
        for key, f in calls.items():
            t0 = time.perf_counter()
            f()
            times[key].append(time.perf_counter() - t0)
    rate = {key: n / float(np.median(t)) for key, t in times.items()}  # control steps of vehicles / s
    return {"k": k, "n": n, **rate}


# ---------------------------------------------------------------- 3. env
ENV_SCRIPT = r"""
import json, sys, time
import numpy as np, gymnasium as gym
import wpmpc_gym  # noqa: F401
seconds = float(sys.argv[1]); ns = [int(x) for x in sys.argv[2].split(",")]

def rate(step, seconds):
    for _ in range(3):
        step()
    rates = []
    for _ in range(5):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 5:
            step(); n += 1
        rates.append(n / (time.perf_counter() - t0))
    return float(np.median(rates))

env = gym.make("WaypointQuad-v0"); env.reset(seed=0); a = np.array([0.2, 0.1, 9.9])
def single():
    *_, te, tr, _ = env.step(a)
    if te or tr:
        env.reset()
out = {"single": rate(single, seconds)}
for n in ns:
    venv = gym.make_vec("WaypointQuad-v0", num_envs=n, vectorization_mode="vector_entry_point")
    venv.reset(seed=0); an = np.tile(a, (n, 1))
    out[str(n)] = n * rate(lambda: venv.step(an), seconds)
print(json.dumps(out))
"""


def env_rates(seconds: float, ns: tuple[int, ...], checkout: Path) -> dict[str, float]:
    """Control steps per second through the public APIs, measured in a fresh interpreter that
    imports the package from ``checkout`` (today's tree or a baseline worktree)."""
    env = dict(os.environ, PYTHONPATH=str(checkout), NUMBA_CACHE_DIR=str(checkout / ".numba_cache"))
    res = subprocess.run([sys.executable, "-c", ENV_SCRIPT, str(seconds), ",".join(map(str, ns))],
                         cwd=checkout, env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def baseline_worktree(ref: str, where: Path) -> Path | None:
    """A detached worktree of ``ref`` in ``where``, or None without git or that commit."""
    try:
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(where), ref],
                       check=True, capture_output=True)
    except (OSError, subprocess.CalledProcessError):
        return None
    return where


# ---------------------------------------------------------------- 4. peers
CRAZYFLOW_SCRIPT = r"""
import json, sys, time
import numpy as np, gymnasium as gym
import crazyflow  # noqa: F401
from importlib.metadata import version
n, seconds = int(sys.argv[1]), float(sys.argv[2])
venv = gym.make_vec("DroneReachPos-v0", num_envs=n, freq=100)
venv.reset(seed=0)
a = np.zeros(venv.action_space.shape, dtype=np.float32)
venv.step(a); venv.step(a)
k, t0 = 0, time.perf_counter()
while time.perf_counter() - t0 < seconds:
    venv.step(a); k += 1
rate = k / (time.perf_counter() - t0)
print(json.dumps({"name": f"crazyflow {version('crazyflow')}, DroneReachPos-v0 (JAX)",
                  "rates": f"100 Hz env, {venv.unwrapped.sim.freq} Hz sim", "sim": n * rate / 100}))
"""

ROTORPY_SCRIPT = r"""
import json, sys, time
import numpy as np, torch
from importlib.metadata import version
from rotorpy.learning.quadrotor_environments import QuadrotorEnv
from rotorpy.vehicles.crazyflie_params import quad_params
n, seconds = int(sys.argv[1]), float(sys.argv[2])
init = {"x": torch.zeros(n, 3).double(), "v": torch.zeros(n, 3).double(),
        "q": torch.tensor([0, 0, 0, 1.0]).repeat(n, 1).double(), "w": torch.zeros(n, 3).double(),
        "wind": torch.zeros(n, 3).double(), "rotor_speeds": torch.full((n, 4), 1788.53).double()}
env = QuadrotorEnv(n, initial_states=init, control_mode="cmd_motor_speeds", quad_params=quad_params)
env.reset()
a = np.zeros((n, 4))
env.step(a); env.step(a)
k, t0 = 0, time.perf_counter()
while time.perf_counter() - t0 < seconds:
    env.step(a); k += 1
rate = k / (time.perf_counter() - t0)
print(json.dumps({"name": f"RotorPy {version('rotorpy')}, batched QuadrotorEnv (torch, RK4)",
                  "rates": f"{env.sim_rate} Hz", "sim": n * rate / env.sim_rate}))
"""


def peer_rates(n: int, seconds: float) -> list[tuple[str, str, float]]:
    """(peer, its rates, simulated s per wall s at n vehicles), each in a fresh interpreter
    (crazyflow needs SCIPY_ARRAY_API=1 before scipy is imported); a peer that is not installed
    or fails is reported with its error."""
    rows = []
    for name, script in (("crazyflow", CRAZYFLOW_SCRIPT), ("RotorPy", ROTORPY_SCRIPT)):
        env = dict(os.environ, SCIPY_ARRAY_API="1")
        res = subprocess.run([sys.executable, "-c", script, str(n), str(seconds)], env=env,
                             capture_output=True, text=True)
        if res.returncode == 0:
            r = json.loads(res.stdout.strip().splitlines()[-1])
            rows.append((r["name"], r["rates"], r["sim"]))
        else:
            last = (res.stderr.strip().splitlines() or ["?"])[-1]
            rows.append((name, f"not measured: {last}"[:140], float("nan")))
    return rows


# ---------------------------------------------------------------- report
def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short timings, for CI")
    ap.add_argument("--baseline-ref", default=DEFAULT_BASELINE,
                    help=f"git commit of the env to compare against (default {DEFAULT_BASELINE}); "
                         "'none' to skip")
    ap.add_argument("--no-peers", action="store_true", help="skip crazyflow and RotorPy")
    add_report_arguments(ap, "results/benchmarks_physics.md")
    args = parse_report_args(ap, argv)
    from wpmpc_gym import dynamics

    sec = 0.5 if args.quick else 3.0
    repeats = 5 if args.quick else 30
    ns = (1, 16, 256)
    acc = accuracy(0.1 if args.quick else 0.5)
    kern = kernel_rates(ns, repeats)
    sets = obstacle_set_rates(256, 8, repeats)
    today = env_rates(sec, ns, ROOT)
    base = None
    tmp = None
    if args.baseline_ref != "none":
        tmp = tempfile.TemporaryDirectory()
        wt = baseline_worktree(args.baseline_ref, Path(tmp.name) / "baseline")
        if wt is not None:
            try:
                base = env_rates(sec, ns, wt)
            finally:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)],
                               capture_output=True)
    peers = [] if args.no_peers else peer_rates(256, sec)

    import numba

    lines = [
        "# Physics benchmark",
        "",
        f"Produced by `python -m benchmarks.physics{' --quick' if args.quick else ''}` on "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"Python {platform.python_version()}, numba {numba.__version__} "
        f"({numba.get_num_threads()} threads), {time.strftime('%Y-%m-%d')}. One control step = "
        "100 physics steps of 1 ms (RK4, full 6-DOF, inner loop, motors); simulated s per wall s "
        "is summed over the vehicles.",
        "",
        "## 1. Integrator accuracy through motor transients",
        "",
        "Open-loop rotor commands changing every 10 ms (hover +-10 %), position error against "
        "dt/32 after the case's duration.",
        "",
        "| kernel | error at 1 ms [m] | 0.5 ms [m] | 0.25 ms [m] | observed order |",
        "|---|---|---|---|---|",
    ]
    for name, e in acc.items():
        orders = [np.log2(e[i] / e[i + 1]) for i in range(2)]
        lines.append(f"| {name} | {e[0]:.3g} | {e[1]:.3g} | {e[2]:.3g} | "
                     f"{orders[0]:.2f}, {orders[1]:.2f} |")
    lines += [
        "",
        "## 2. Kernel alone (`dynamics.advance`, one control step per call)",
        "",
        f"Blocks of {dynamics.BLOCK} vehicles vectorized across vehicles; numba threads from "
        f"{dynamics.PARALLEL_MIN_VEHICLES} vehicles.",
        "",
        "Today's kernel reads each vehicle's parameters per SIMD lane (one batch may fly different "
        "vehicles); the 126e0c9 kernel (`benchmarks/shared_params_kernel.py`) held one parameter "
        "vector shared by the batch in registers. `own masses`: today's with masses 0.8-1.2 kg "
        "spread over the batch. Interleaved rounds, medians.",
        "",
        "| vehicles | 0.2 kernel [vehicle-steps/s] | 126e0c9 kernel | today | today, own masses | "
        "today / 0.2 | today / 126e0c9 | today, simulated s / wall s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for n, r in kern:
        new = r["today"]
        lines.append(f"| {n} | {r['0.2 kernel']:,.0f} | {r['126e0c9 kernel']:,.0f} | {new:,.0f} | "
                     f"{r['today, own masses']:,.0f} | **{new / r['0.2 kernel']:.1f}x** | "
                     f"**{new / r['126e0c9 kernel']:.2f}x** | {new / 1000:,.0f} |")
    k = sets["k"]
    lines += [
        "",
        f"### Obstacle sets: {sets['n']} vehicles, one obstacle and {k} each",
        "",
        "Today's kernel (collision checked at every physics step against every obstacle within "
        "the period's reach, `dynamics.py`) and the batched core's control step (`QuadBatch.step`: "
        "the kernel plus the nearest point of every obstacle, the reward and the observation's "
        "slots), each pair interleaved in rounds; "
        "vehicle control steps per second.",
        "",
        f"| path | 1 obstacle | {k} obstacles | ratio |",
        "|---|---|---|---|",
        f"| kernel | {sets['kernel 1']:,.0f} | {sets[f'kernel {k}']:,.0f} | "
        f"**{sets[f'kernel {k}'] / sets['kernel 1']:.2f}x** |",
        f"| batched core step | {sets['env 1']:,.0f} | {sets[f'env {k}']:,.0f} | "
        f"**{sets[f'env {k}'] / sets['env 1']:.2f}x** |",
    ]
    lines += [
        "",
        "## 3. Env through the public APIs",
        "",
        "Control steps per second (simulated s per wall s in brackets): `gym.make` with its "
        "default wrappers, one constant action, autoreset; `gym.make_vec(..., "
        "vectorization_mode=\"vector_entry_point\")`. Each measured in a fresh interpreter.",
        "",
    ]
    head = "| env | today |" + (f" baseline `{args.baseline_ref}` | ratio |" if base else "")
    lines += [head, "|---|---|" + ("---|---|" if base else "")]
    for key, label in [("single", "single env, gym.make")] + [(str(n), f"VectorEnv, {n} vehicles") for n in ns]:
        row = f"| {label} | {today[key]:,.0f} ({today[key] / 10:,.0f}) |"
        if base:
            row += f" {base[key]:,.0f} ({base[key] / 10:,.0f}) | **{today[key] / base[key]:.1f}x** |"
        lines.append(row)
    if not base and args.baseline_ref != "none":
        lines += ["", f"(baseline `{args.baseline_ref}` not measured: no git checkout with that commit)"]
    if peers:
        lines += [
            "",
            "## 4. Peers at 256 vehicles, same run",
            "",
            "Not dependencies of this project: installed by hand (`pip install crazyflow "
            "'rotorpy[batched]'`) where measured. Each at its own default rates, zero actions; "
            "simulated s per wall s summed over the vehicles. This env's row is section 3's.",
            "",
            "| simulator | rates | simulated s / wall s |",
            "|---|---|---|",
            f"| wpmpc-gym (this) | 10 Hz env, 1 kHz RK4 | {today['256'] / 10:,.0f} |",
        ]
        for name, rates, sim in peers:
            lines.append(f"| {name} | {rates} | {sim:,.0f} |")
    text = "\n".join(lines) + "\n"
    print(text)
    write_atomic(args.out, text)
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
