"""Run any agent over a named scenario set and write results/: CSV, Markdown summary, figures.

    python -m experiments.evaluate --scenarios configs/scenarios/paper.yaml --out results/paper
    python -m experiments.evaluate --scenarios configs/scenarios/random_heldout.yaml --agent ppo:results/ppo/run
    python -m experiments.evaluate --scenarios ... --agent mypkg.mymodule:make_agent   # make_agent(env)
    python -m experiments.evaluate --scenarios ... --workers 2        # local processes
    python -m experiments.evaluate --scenarios ... --ray [ADDRESS]    # Ray (local or a cluster)
    python -m experiments.evaluate --scenarios ... --batch 1          # one single env per episode

Missions fly ``--batch`` (default 16) at a time in one batched env, the agent called once per
step on the batch (``experiments.runner.fly_batch``); the per-episode metrics equal those of
``--batch 1``, compute times aside.

Writes ``episodes.csv`` and ``summary.md`` (deterministic: byte-identical on every rerun, any
distribution), ``outcome.md`` and figures for the paper grid, and ``timings.csv`` / ``timings.md``
(agent compute per step: machine-dependent, not committed).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from wpmpc_gym.config import ConfigError

from .report import aggregate_markdown, summary_markdown, timing_markdown, write_csv
from .runner import AGENT_KINDS, BATCH, EvaluationError, evaluate


def write_outputs(episodes: list, out: Path, header: str, figures: bool = True) -> dict:
    """Write every output file of a run into ``out``; returns {kind: path}."""
    from .outcome import outcome_markdown

    out.mkdir(parents=True, exist_ok=True)
    files = {"episodes": out / "episodes.csv", "summary": out / "summary.md",
             "timings": out / "timings.csv"}
    write_csv(episodes, files["episodes"])
    write_csv(episodes, files["timings"], timings=True)
    (out / "timings.md").write_text(timing_markdown(episodes))
    files["summary"].write_text(header + summary_markdown(episodes) + aggregate_markdown(episodes))
    table = outcome_markdown(episodes)
    if table:
        files["outcome"] = out / "outcome.md"
        files["outcome"].write_text(table)
    if figures:
        from .plots import paper_figures

        for k, path in enumerate(paper_figures(episodes, out)):
            files[f"figure{k}"] = path
    return files


def _key_values(items: list[str]) -> dict:
    import yaml

    out = {}
    for kv in items:
        if "=" not in kv:
            raise ValueError(f"--mpc takes KEY=VALUE, got {kv!r}")
        k, v = kv.split("=", 1)
        out[k.strip()] = yaml.safe_load(v)
    return out


def _repo_relative(path: str) -> str:
    """A path inside the repository as written from its root (so headers do not depend on the
    directory the command ran in)."""
    from . import CONFIGS

    p = Path(path).resolve()
    try:
        return str(p.relative_to(CONFIGS.parent))
    except ValueError:
        return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wpmpc-evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="configs/scenarios/paper.yaml")
    ap.add_argument("--agent", default="mpc", help=AGENT_KINDS.replace("'", ""))
    ap.add_argument("--solver", default=None, choices=["osqp", "daqp"],
                    help="MPC QP backend override")
    ap.add_argument("--mpc", action="append", default=[], metavar="KEY=VALUE",
                    help="MPC override on top of the scenarios' (YAML value), e.g. "
                         "avoidance=predictive; repeatable")
    ap.add_argument("--out", default=None, help="output folder (default results/<scenario set>)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: serial)")
    ap.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                    help="run on Ray: no address starts a local instance; 'auto' or "
                         "ray://host:10001 joins a cluster")
    ap.add_argument("--batch", type=int, default=BATCH,
                    help=f"vehicles per batched env (default {BATCH}; 1: one env per episode)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    if args.batch < 1:
        ap.error(f"--batch must be >= 1, got {args.batch}")
    try:
        mpc_overrides = _key_values(args.mpc)
    except ValueError as exc:
        ap.error(str(exc))
    name = Path(args.scenarios).stem
    out = Path(args.out or f"results/{name}")
    t0 = time.perf_counter()
    failed: list[str] = []
    try:
        episodes = evaluate(args.scenarios, args.agent, args.solver, progress=not args.quiet,
                            workers=args.workers, use_ray=args.ray is not None,
                            ray_address=args.ray or None, mpc_overrides=mpc_overrides,
                            batch=args.batch)
    except ConfigError as exc:
        ap.error(str(exc))  # one line, exit status 2
    except EvaluationError as exc:
        episodes, failed = exc.episodes, exc.errors
    if not episodes:
        print(f"wpmpc-evaluate: every episode failed; first: {failed[0]}", file=sys.stderr)
        return 1
    agent = args.agent + (f" --solver {args.solver}" if args.solver else "") + "".join(
        f" --mpc {kv}" for kv in args.mpc)
    shown = _repo_relative(args.scenarios)
    header = (f"# Scenario set `{name}`, agent `{args.agent}`"
              f"{' (' + args.solver + ')' if args.solver else ''}\n\n"
              f"Produced by `python -m experiments.evaluate --scenarios {shown} --agent "
              f"{agent}`; metric definitions in `experiments/metrics.py`; agent compute times "
              "in `timings.md` (machine-dependent, not committed).\n\n")
    files = write_outputs(episodes, out, header, figures=not args.no_figures)
    print(aggregate_markdown(episodes))
    print(f"{len(episodes)} episodes in {time.perf_counter() - t0:.1f} s; "
          f"{timing_markdown(episodes).strip()}")
    print(f"wrote {', '.join(p.name for p in files.values())} to {out}/")
    if failed:
        for f in failed:
            print(f"FAILED: {f}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
