"""Gradient steps per second of the off-policy learners on this machine, same nets, same batch.

Each variant runs in its own process (its own torch or XLA thread setting, nothing shared): an
off-policy model on the SAC training env (8 batched envs, rl@3, normalized actions), its replay
buffer filled with 4,096 random transitions, then ``model.train(gradient_steps, batch_size=256)``
timed after a warm-up call (JAX's jit compile, torch's first allocations). Nets: 256 x 256 for the
actor and each critic (and SB3's SAC with the shipped file's 128 x 128); SB3's defaults
otherwise (CrossQ: its batch renormalization, no target net). Variants: SB3's SAC with 1 and 2
torch threads, sb3-contrib's TQC and CrossQ (2 threads),
SBX's SAC, TQC and CrossQ (JAX on the CPU, 1 and 2 XLA threads). Repeats interleave the variants so
that the machine's drift hits all alike; the table gives the median per variant and its ratio to
SB3 SAC with 2 threads measured in the same run.

    python -m benchmarks.offpolicy_updates [--repeats 3] [--steps 300] [--out results/benchmarks_offpolicy.md]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time

#: (label, library, algorithm, threads, hidden width of the two layers)
VARIANTS = (
    ("SB3 SAC, torch 1 thread", "sb3", "SAC", 1, 256),
    ("SB3 SAC, torch 2 threads", "sb3", "SAC", 2, 256),
    ("sb3-contrib TQC, torch 2 threads", "sb3_contrib", "TQC", 2, 256),
    ("sb3-contrib CrossQ, torch 2 threads", "sb3_contrib", "CrossQ", 2, 256),
    ("SBX SAC, JAX 1 thread", "sbx", "SAC", 1, 256),
    ("SBX SAC, JAX 2 threads", "sbx", "SAC", 2, 256),
    ("SBX TQC, JAX 2 threads", "sbx", "TQC", 2, 256),
    ("SBX CrossQ, JAX 2 threads", "sbx", "CrossQ", 2, 256),
    # the shipped SAC file's nets (configs/sac/sac.yaml), beside the 256 x 256 reference
    ("SB3 SAC, torch 1 thread, 128 x 128 nets", "sb3", "SAC", 1, 128),
    ("SB3 SAC, torch 2 threads, 128 x 128 nets", "sb3", "SAC", 2, 128),
)
BASELINE = "SB3 SAC, torch 2 threads"
BATCH = 256
NET = [256, 256]


def _one(lib: str, algo: str, threads: int, steps: int, width: int = 256) -> float:
    """Gradient steps per second of one variant (runs in a fresh process)."""
    import numpy as np

    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    if lib == "sbx":
        import sbx

        cls = getattr(sbx, algo)
    else:
        import torch

        torch.set_num_threads(threads)
        if lib == "sb3":
            import stable_baselines3 as mod
        else:
            import sb3_contrib as mod
        cls = getattr(mod, algo)
    env = WaypointQuadSB3VecEnv(8, config="paper", random_mission=True, observation="rl",
                                normalize_actions=True, dtype="float32")
    kwargs = {"net_arch": {"pi": [width] * 2, "qf": [width] * 2}}
    model = cls("MlpPolicy", env, batch_size=BATCH, buffer_size=100_000, learning_starts=10**9,
                train_freq=1, gradient_steps=1, policy_kwargs=kwargs, seed=0, verbose=0)
    model.learn(total_timesteps=4096)  # learning_starts not reached: random actions fill the buffer
    assert model.replay_buffer.size() >= 4096 // 8
    model.train(gradient_steps=20, batch_size=BATCH)  # warm-up: jit, first allocations
    t0 = time.perf_counter()
    model.train(gradient_steps=steps, batch_size=BATCH)
    dt = time.perf_counter() - t0
    del np
    return steps / dt


def _ceiling(steps: int) -> dict:
    """The FLOPs of one SB3 SAC gradient step (torch's FlopCounterMode: every matmul of the
    critic, target and actor passes, forward and backward) and the float32 matmul rate this
    machine sustains at the nets' size (a batch of 256 through 256 x 256 layers, 2 threads)."""
    import torch
    from stable_baselines3 import SAC
    from torch.utils.flop_counter import FlopCounterMode

    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    torch.set_num_threads(2)
    env = WaypointQuadSB3VecEnv(8, config="paper", random_mission=True, observation="rl",
                                normalize_actions=True, dtype="float32")
    model = SAC("MlpPolicy", env, batch_size=BATCH, learning_starts=10**9,
                policy_kwargs={"net_arch": {"pi": NET, "qf": NET}}, seed=0, verbose=0)
    model.learn(total_timesteps=4096)
    with FlopCounterMode(display=False) as fc:
        model.train(gradient_steps=1, batch_size=BATCH)
    a, b = torch.randn(BATCH, 256), torch.randn(256, 256)
    for _ in range(50):
        a @ b
    n = 2000
    t0 = time.perf_counter()
    for _ in range(n):
        a @ b
    rate = 2.0 * BATCH * 256 * 256 * n / (time.perf_counter() - t0)
    return {"flops": float(fc.get_total_flops()), "rate": rate}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=300, help="timed gradient steps per measurement")
    ap.add_argument("--out", default="results/benchmarks_offpolicy.md")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # lib:algo:threads, in a worker process
    args = ap.parse_args(argv)
    if args.one == "ceiling":
        print(json.dumps(_ceiling(args.steps)))
        return
    if args.one:
        lib, algo, threads, width = args.one.split(":")
        print(json.dumps({"rate": _one(lib, algo, int(threads), args.steps, int(width))}))
        return
    rates: dict[str, list[float]] = {v[0]: [] for v in VARIANTS}
    for rep in range(args.repeats):
        for label, lib, algo, threads, width in VARIANTS:
            env = dict(os.environ)
            if lib == "sbx":  # XLA's CPU thread pools: one or both cores
                env["XLA_FLAGS"] = (f"--xla_cpu_multi_thread_eigen={'true' if threads > 1 else 'false'} "
                                    f"intra_op_parallelism_threads={threads}")
                env["JAX_PLATFORMS"] = "cpu"
            out = subprocess.run([sys.executable, "-m", "benchmarks.offpolicy_updates", "--steps",
                                  str(args.steps), "--one", f"{lib}:{algo}:{threads}:{width}"],
                                 capture_output=True, text=True, env=env, check=False)
            if out.returncode != 0:
                raise RuntimeError(f"{label} failed:\n{out.stderr[-2000:]}")
            rate = json.loads(out.stdout.strip().splitlines()[-1])["rate"]
            rates[label].append(rate)
            print(f"repeat {rep}: {label}: {rate:.0f} gradient steps/s", flush=True)
    import numpy as np

    out = subprocess.run([sys.executable, "-m", "benchmarks.offpolicy_updates", "--one", "ceiling"],
                         capture_output=True, text=True, check=True)
    ceil = json.loads(out.stdout.strip().splitlines()[-1])
    base = float(np.median(rates[BASELINE]))
    lines = ["# Off-policy gradient steps per second (batch 256, 256 x 256 nets unless named)", "",
             f"Produced by `python -m benchmarks.offpolicy_updates --repeats {args.repeats} --steps "
             f"{args.steps}` on {platform.machine()} ({os.cpu_count()} cores), nothing else running: "
             "each variant in its own process, its replay buffer filled with random transitions of the "
             "SAC training env, then `model.train` timed after a warm-up; repeats interleaved. "
             "Machine-dependent; the ratios to SB3 SAC with 2 torch threads (same run) are the result.", "",
             "| variant | gradient steps / s (median) | min | max | ratio to SB3 SAC, 2 threads |",
             "|---|---|---|---|---|"]
    for label, *_ in VARIANTS:
        r = np.array(rates[label])
        lines.append(f"| {label} | {np.median(r):.0f} | {r.min():.0f} | {r.max():.0f} | "
                     f"{np.median(r) / base:.2f} |")
    best = max(float(np.median(rates[v[0]])) for v in VARIANTS if v[4] == 256)
    lines += ["", f"The arithmetic: one SAC gradient step at these sizes is {ceil['flops'] / 1e9:.2f} GFLOP "
              "(torch's FlopCounterMode over SB3's `train` step: critics, targets and actor, forward and "
              f"backward); this machine multiplies float32 matrices of the nets' size at "
              f"{ceil['rate'] / 1e9:.0f} GFLOP/s with 2 threads, so the matrix products alone bound the rate "
              f"at about {ceil['rate'] / ceil['flops']:.0f} gradient steps per second; the best variant "
              f"reaches {best:.0f} ({best * ceil['flops'] / ceil['rate']:.0%} of that bound): the rest is "
              "the libraries' per-step overhead (small kernels, the optimizers, replay sampling)."]
    text = "\n".join(lines) + "\n"
    from wpmpc_gym.files import write_atomic

    write_atomic(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
