"""Per-episode vs batched evaluation, serial vs local workers vs local Ray, side by side.

Each variant is the evaluation CLI as a user runs it (a subprocess, timed end to end, interpreter
start and imports included), on seeded random missions (seeds 500000+); the deterministic
outputs of every variant of an agent must be byte-identical. Ray runs in a loopback-only network
namespace (``experiments.studies.netns``); its start-up cost (``ray.init`` + ``ray.shutdown`` there) is
timed apart.

    python -m benchmarks.distributed                    # 1,000 missions for the headline rows
    python -m benchmarks.distributed --missions 100     # quicker
    python -m benchmarks.distributed --help

Rows: the MPC (DAQP, predictive mode) per episode and batched, serial, ``--workers 2`` and Ray;
the learned agent (the chosen PPO run) per episode and batched, serial and ``--workers 2``; and
the ratio batched / per-episode for the MPC's other settings (paper rule, OSQP) and for the
obstacle-blind velocity tracker (whose own compute is negligible: what batching buys the env and
the runner) on a quarter of the missions.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from experiments import CONFIGS
from experiments.evaluation.cli import add_report_arguments, parse_report_args
from experiments.studies import netns
from wpmpc_gym.files import write_atomic

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{cmd} failed: {r.stderr[-1500:]}")
    return time.perf_counter() - t0


def sweep_file(tmp: Path, missions: int) -> Path:
    spec = yaml.safe_load((CONFIGS / "scenarios/sweep_1000.yaml").read_text())
    spec["base_config"] = str(CONFIGS / "paper.yaml")
    spec["seeds"]["count"] = missions
    path = tmp / f"sweep_{missions}.yaml"
    path.write_text(yaml.safe_dump(spec))
    return path


def chosen_run() -> Path | None:
    f = ROOT / "results/ppo/CHOSEN"
    if not f.is_file():
        return None
    run = ROOT / "results/ppo" / f"seed{f.read_text().split()[0]}"
    return run if (run / "model.zip").is_file() else None


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--missions", type=int, default=1000, help="missions of the headline rows")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray rows")
    add_report_arguments(ap, "results/benchmarks_distributed.md")
    args = parse_report_args(ap, argv)
    if args.missions < 4:
        ap.error(f"--missions must be >= 4, got {args.missions}")
    tmp = Path(tempfile.mkdtemp(prefix="wpd"))
    n = args.missions
    sc, sc_small = sweep_file(tmp, n), sweep_file(tmp, max(4, n // 4))
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}

    def cli(scen: Path, out: str, *extra: str) -> list[str]:
        return [sys.executable, "-m", "experiments.evaluation.evaluate", "--scenarios", str(scen), "--quiet",
                "--no-figures", "--overwrite", "--out", str(tmp / out), *extra]

    rows: list[tuple[str, str, int, float, int]] = []  # agent, variant, processes, wall, missions
    same: dict[str, bool] = {}

    def run(agent: str, variant: str, procs: int, cmd: list[str], out: str, missions: int, ref: str):
        t = timed(cmd, env)
        rows.append((agent, variant, procs, t, missions))
        if out != ref:
            same[agent] = same.get(agent, True) and all(
                (tmp / out / f).read_bytes() == (tmp / ref / f).read_bytes()
                for f in ("episodes.csv", "summary.md"))
        print(f"{agent}: {variant}: {t:.1f} s", flush=True)

    mpc = ("--solver", "daqp", "--mpc", "avoidance=predictive")
    label = "MPC, DAQP, predictive mode"
    run(label, "per episode, serial", 1, cli(sc, "m1", *mpc, "--batch", "1"), "m1", n, "m1")
    run(label, "batched, serial", 1, cli(sc, "mb", *mpc), "mb", n, "m1")
    run(label, "batched, --workers 2", 2, cli(sc, "mw", *mpc, "--workers", "2"), "mw", n, "m1")
    t_start = None
    ok, why = netns.available()
    if ok and not args.no_ray:
        renv = {**env, "RAY_TMPDIR": tempfile.mkdtemp(prefix="r", dir="/tmp")}
        t_start = timed(netns.wrap([sys.executable, "-c", "import ray; ray.init(include_dashboard=False); "
                                    "ray.shutdown()"]), renv)
        t = timed(netns.wrap(cli(sc, "mr", *mpc, "--ray")), renv)
        rows.append((label, "batched, --ray (local, 2 CPUs)", 2, t, n))
        same[label] = same[label] and all((tmp / "mr" / f).read_bytes() == (tmp / "m1" / f).read_bytes()
                                          for f in ("episodes.csv", "summary.md"))
    run_dir = chosen_run()
    if run_dir is not None:
        lab = f"learned ({run_dir.relative_to(ROOT)})"
        ppo = ("--agent", f"ppo:{run_dir}")
        run(lab, "per episode, serial", 1, cli(sc, "p1", *ppo, "--batch", "1"), "p1", n, "p1")
        run(lab, "batched, serial", 1, cli(sc, "pb", *ppo, "--batch", "128"), "pb", n, "p1")
        run(lab, "batched, --workers 2", 2, cli(sc, "pw", *ppo, "--batch", "128", "--workers", "2"),
            "pw", n, "p1")
    k = max(4, n // 4)
    for name, extra in (("velocity tracking (no optimisation: the env and runner alone)", ("--agent", "velocity")),
                        ("MPC, DAQP, paper rule", ("--solver", "daqp")),
                        ("MPC, OSQP, paper rule", ("--solver", "osqp")),
                        ("MPC, OSQP, predictive mode", ("--solver", "osqp", "--mpc", "avoidance=predictive"))):
        slug = "".join(c for c in name if c.isalnum())
        run(name, "per episode, serial", 1, cli(sc_small, slug + "1", *extra, "--batch", "1"),
            slug + "1", k, slug + "1")
        run(name, "batched, serial", 1, cli(sc_small, slug + "b", *extra), slug + "b", k, slug + "1")

    base = {a: t for a, v, _, t, _ in rows if v == "per episode, serial"}
    lines = ["# Evaluation speed: per episode vs batched, serial vs workers vs Ray", "",
             f"Produced by `python -m benchmarks.distributed --missions {n}` on this "
             f"{os.cpu_count()}-core machine: seeded random missions (seeds 500000+), the evaluation "
             "CLI timed end to end (interpreter start, imports and numba cache loads included). "
             "Batched: 16 vehicles per batched env for the MPC, 128 for the learned agent (the defaults). "
             "Deterministic outputs byte-identical across each agent's variants: "
             + ", ".join(f"{a}: **{'yes' if v else 'NO'}**" for a, v in same.items()) + ".", "",
             "| agent | variant | processes | missions | wall [s] | per episode [ms] | vs per episode, serial |",
             "|---|---|---|---|---|---|---|"]
    for a, v, p, t, m in rows:
        lines.append(f"| {a} | {v} | {p} | {m} | {t:.1f} | {1e3 * t / m:.1f} | {base[a] / t:.2f}x |")
    if t_start is not None:
        t_ray = next(t for a, v, _, t, _ in rows if v.startswith("batched, --ray"))
        t_ser = next(t for a, v, _, t, _ in rows if a == label and v == "batched, serial")
        over = (t_ray - t_start) * 2 / n - t_ser / n
        t_w = next(t for a, v, _, t, _ in rows if a == label and v == "batched, --workers 2")
        lines += ["", f"Ray start-up (`ray.init` + `ray.shutdown` in the namespace, alone): {t_start:.1f} s. "
                  "Ray's overhead per episode beyond the serial batched work, "
                  f"((T_ray - T_start-up) x 2 workers - T_serial) / {n}: {1e3 * over:.1f} ms, "
                  f"{100 * over / (t_ser / n):.1f} % of the serial time per episode (this counts the "
                  "interpreter start, imports and output writing of one run twice, and the start-up "
                  "of the two worker processes, which local workers pay too). Ray against local "
                  f"workers, the same two processes: (T_ray - T_start-up - T_workers) / T_workers = "
                  f"{100 * (t_ray - t_start - t_w) / t_w:.1f} %."]
    elif not args.no_ray:
        lines += ["", f"Ray skipped: {why}"]
    text = "\n".join(lines) + "\n"
    write_atomic(args.out, text)
    print(text)


if __name__ == "__main__":
    main()
