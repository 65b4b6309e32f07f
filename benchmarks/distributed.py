"""Serial vs local worker processes vs local Ray on 1,000 seeded missions through the MPC (DAQP).

Each variant is the evaluation CLI as a user runs it (a subprocess, timed end to end); the
deterministic outputs must be byte-identical. Ray runs in a loopback-only network namespace
(``experiments.netns``); its start-up cost (``ray.init`` + ``ray.shutdown`` there) is timed apart.

    python -m benchmarks.distributed [--missions 1000] [--out results/benchmarks_distributed.md]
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

from experiments import CONFIGS, netns

ROOT = CONFIGS.parent


def timed(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{cmd} failed: {r.stderr[-1500:]}")
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--missions", type=int, default=1000)
    ap.add_argument("--out", default="results/benchmarks_distributed.md")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="wpd"))
    spec = yaml.safe_load((CONFIGS / "scenarios/sweep_1000.yaml").read_text())
    spec["base_config"] = str(CONFIGS / "paper.yaml")
    spec["seeds"]["count"] = args.missions
    sc = tmp / "sweep.yaml"
    sc.write_text(yaml.safe_dump(spec))
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    base = [sys.executable, "-m", "experiments.evaluate", "--scenarios", str(sc), "--solver", "daqp",
            "--quiet", "--no-figures"]
    rows = []
    t_serial = timed(base + ["--out", str(tmp / "serial")], env)
    rows.append(("serial (default)", 1, t_serial))
    t_w2 = timed(base + ["--out", str(tmp / "w2"), "--workers", "2"], env)
    rows.append(("local processes, --workers 2", 2, t_w2))
    ok, why = netns.available()
    t_ray = t_start = None
    if ok:
        renv = {**env, "RAY_TMPDIR": tempfile.mkdtemp(prefix="r", dir="/tmp")}
        t_start = timed(netns.wrap([sys.executable, "-c", "import ray; ray.init(include_dashboard=False); "
                                    "ray.shutdown()"]), renv)
        t_ray = timed(netns.wrap(base + ["--out", str(tmp / "ray"), "--ray"]), renv)
        rows.append(("local Ray (2 CPUs), --ray", 2, t_ray))
    same = all((tmp / v / f).read_bytes() == (tmp / "serial" / f).read_bytes()
               for v in ("w2",) + (("ray",) if ok else ()) for f in ("episodes.csv", "summary.md"))
    n = args.missions
    lines = ["# Distributed evaluation: serial, local workers, local Ray", "",
             f"Produced by `python -m benchmarks.distributed --missions {n}`: {n} seeded random missions "
             "(seeds 500000+) through the MPC (DAQP), the evaluation CLI timed end to end on this "
             f"{os.cpu_count()}-core machine (interpreter start, imports and numba cache loads included). "
             f"Deterministic outputs byte-identical across the variants: **{'yes' if same else 'NO'}**.", "",
             "| variant | processes | wall [s] | per episode [ms] | speed-up vs serial |", "|---|---|---|---|---|"]
    for name, p, t in rows:
        lines.append(f"| {name} | {p} | {t:.1f} | {1e3 * t / n:.1f} | {t_serial / t:.2f}x |")
    if t_ray is not None and t_start is not None:
        over = (t_ray - t_start) * 2 / n - t_serial / n
        lines += ["", f"Ray start-up (`ray.init` + `ray.shutdown` in the namespace, alone): {t_start:.1f} s. "
                  f"Ray's overhead per episode beyond the serial work, "
                  f"((T_ray - T_start-up) x 2 workers - T_serial) / {n}: {1e3 * over:.1f} ms, "
                  f"{100 * over / (t_serial / n):.1f} % of the serial time per episode."]
    else:
        lines += ["", f"Ray skipped: {why}"]
    text = "\n".join(lines) + "\n"
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
