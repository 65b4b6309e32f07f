"""Run any agent over a named scenario set and write results/: CSV, Markdown summary, figures.

    python -m experiments.evaluate --scenarios configs/scenarios/paper.yaml --out results/paper
    python -m experiments.evaluate --scenarios configs/scenarios/random_heldout.yaml --agent ppo:results/ppo/run
    python -m experiments.evaluate --scenarios ... --agent mypkg.mymodule:make_agent   # make_agent(env)
    python -m experiments.evaluate --scenarios ... --workers 2        # local processes
    python -m experiments.evaluate --scenarios ... --ray [ADDRESS]    # Ray (local or a cluster)
    python -m experiments.evaluate --scenarios ... --batch 1          # one single env per episode

Missions fly ``--batch`` (default 16; 128 for a learned policy) at a time in one batched env, the agent called once per
step on the batch (``experiments.evaluation.runner.fly_batch``); the per-episode metrics equal those of
``--batch 1``, compute times aside.

Writes ``episodes.csv`` and ``summary.md`` (deterministic: byte-identical on every rerun, any
distribution), ``outcome.md`` and figures for the paper grid, and ``timings.csv`` / ``timings.md``
(agent compute per step: machine-dependent, not committed).

Outputs are never lost: without ``--out`` a new run folder ``runs/<scenario set>-<agent>[-k]/`` is
made; a folder that already holds results (the shipped ``results/*`` included) is refused unless
``--overwrite``; the folder is checked (not a file, writable) before any episode flies; every
file is written atomically; and a run with failed episodes is marked partial (the failures listed
in ``summary.md`` and in an ``error`` column of ``episodes.csv``), exit status 1. Bad input is
one line naming the file and field, exit status 2 (``--debug``: the traceback too).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

from wpmpc_gym.config import ConfigError
from wpmpc_gym.files import FileFormatError, claim_folder, write_atomic

from .agent_spec import AGENT_KINDS, AgentSpec
from .cli import INTERRUPTED, interruptible
from .report import aggregate_markdown, summary_markdown, timing_markdown, write_csv
from .runner import BATCH, BATCH_LEARNED, EvaluationError, EvaluationInterrupted, evaluate

RESULT_FILES = ("episodes.csv", "summary.md", "outcome.md")


def write_outputs(episodes: list, out: Path, header: str, figures: bool = True,
                  failed: list[tuple[dict, str]] | None = None, agent: str = "agent",
                  report: bool = True) -> dict:
    """Write every output file of a run into ``out`` (each atomically); returns {kind: path}.
    ``failed``: (labels, error) of the episodes that failed: the run is marked partial."""
    from ..studies.outcome import outcome_markdown

    out.mkdir(parents=True, exist_ok=True)
    files = {"episodes": out / "episodes.csv", "summary": out / "summary.md",
             "timings": out / "timings.csv"}
    write_csv(episodes, files["episodes"], failed=failed)
    write_csv(episodes, files["timings"], timings=True)
    write_atomic(out / "timings.md", timing_markdown(episodes))
    partial = ""
    if failed:
        partial = (f"**Partial result: {len(failed)} episode(s) failed** and are not in the tables "
                   "below (their rows in `episodes.csv` hold only the error):\n\n"
                   + "".join(f"- {err}\n" for _, err in failed) + "\n")
    write_atomic(files["summary"], header + partial + summary_markdown(episodes)
                 + aggregate_markdown(episodes))
    table = outcome_markdown(episodes)
    if table:
        files["outcome"] = out / "outcome.md"
        write_atomic(files["outcome"], table)
    if report and episodes:
        from .html_report import write_report

        title = header.splitlines()[0].lstrip("# ").replace("`", "").strip() if header.strip() else "evaluation"
        files["report"] = write_report(out / "report.html", {agent: episodes}, title)
    if figures:
        from ..studies.plots import paper_figures

        for k, path in enumerate(paper_figures(episodes, out)):
            files[f"figure{k}"] = path
    return files


def _key_values(items: list[str]) -> dict:
    from wpmpc_gym.files import loads

    out = {}
    for kv in items:
        if "=" not in kv:
            raise ValueError(f"--mpc takes KEY=VALUE, got {kv!r}")
        k, v = kv.split("=", 1)
        out[k.strip()] = loads(v, f"--mpc {kv!r}")
    return out


def _repo_relative(path: str) -> str:
    """A path inside the repository as written from its root (so headers do not depend on the
    directory the command ran in)."""
    from .. import CONFIGS

    p = Path(path).resolve()
    try:
        return str(p.relative_to(CONFIGS.parent))
    except ValueError:
        return path


def agent_slug(agent: str | AgentSpec) -> str:
    """A folder-name form of an agent spec: mpc, ppo-seed1, sac-seed0,
    agents.baselines-make_velocity_agent (a bare run folder: its parent and name, ppo-seed1)."""
    parsed = AgentSpec.parse(agent)
    spec, run = parsed.text, parsed.run
    if run is not None:
        kind = spec.split(":", 1)[0] if ":" in spec else Path(run).parent.name
        spec = f"{kind}-" + Path(run).name.replace(".zip", "")
    return "".join(c if c.isalnum() or c in "._-" else "-" for c in spec).strip("-") or "agent"


def default_out(scenarios: str, agent: str | AgentSpec) -> Path:
    """A new run folder ``runs/<scenario set>-<agent>[-k]`` that holds no results yet."""
    base = Path("runs") / f"{Path(scenarios).stem}-{agent_slug(agent)}"
    out, k = base, 1
    while out.exists() and any((out / f).exists() for f in RESULT_FILES):
        k += 1
        out = base.with_name(f"{base.name}-{k}")
    return out


@interruptible("wpmpc-evaluate")
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="wpmpc-evaluate", description=__doc__.split("\n")[0])
    ap.add_argument("--scenarios", default="configs/scenarios/paper.yaml",
                    help="scenario set: a YAML file (configs/scenarios/*.yaml)")
    ap.add_argument("--agent", default=None,
                    help=AGENT_KINDS.replace("'", "") + " (default: the scenario file's agent, else mpc)")
    ap.add_argument("--solver", default=None, choices=["osqp", "daqp"],
                    help="MPC QP backend override")
    ap.add_argument("--mpc", action="append", default=[], metavar="KEY=VALUE",
                    help="MPC override on top of the scenarios' (YAML value), e.g. "
                         "avoidance=predictive; repeatable")
    ap.add_argument("--out", default=None,
                    help="output folder (default: a new runs/<scenario set>-<agent>/)")
    ap.add_argument("--overwrite", action="store_true",
                    help="write into a folder that already holds results")
    ap.add_argument("--debug", action="store_true", help="show tracebacks of bad input")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--workers", type=int, default=1, help="local worker processes (default 1: serial)")
    ap.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                    help="run on Ray: no address starts a local instance; 'auto' or "
                         "ray://host:10001 joins a cluster")
    ap.add_argument("--batch", type=int, default=None,
                    help=f"vehicles per batched env (default {BATCH}, {BATCH_LEARNED} for a learned "
                         "policy; 1: one env per episode)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    if args.batch is not None and args.batch < 1:
        ap.error(f"--batch must be >= 1, got {args.batch}")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if args.workers > cores:
        print(f"wpmpc-evaluate: --workers {args.workers} capped at the {cores} usable cores",
              file=sys.stderr)
        args.workers = cores
    try:
        mpc_overrides = _key_values(args.mpc)
        from .scenarios import scenario_set

        if args.ray is not None:
            import importlib.util

            if importlib.util.find_spec("ray") is None:
                raise ConfigError('--ray needs Ray: pip install -e ".[ray]"')
        sset = scenario_set(args.scenarios)  # the whole file parsed and checked once, before any work
        args.agent = args.agent or sset.agent or "mpc"
        from .agent_spec import cached_agent_factory, check_agent

        args.agent_spec = AgentSpec.parse(args.agent)  # parsed once, passed down as it is
        check_agent(sset, cached_agent_factory(args.agent_spec, args.solver, mpc_overrides))
        out = Path(args.out) if args.out else default_out(args.scenarios, args.agent_spec)
        held = [f for f in RESULT_FILES if (out / f).exists()]
        if held and not args.overwrite:
            raise ConfigError(f"--out {str(out)!r} already holds results ({', '.join(held)}): "
                              "choose another folder or pass --overwrite")
        claim = claim_folder(out)  # a second run into the same --out is refused while this one flies
    except (ConfigError, FileFormatError, ValueError) as exc:
        if args.debug:
            raise
        ap.error(str(exc))  # one line, exit status 2
    with claim:
        return _run(ap, args, sset, out, mpc_overrides)


def _run(ap: argparse.ArgumentParser, args: argparse.Namespace, sset: Any, out: Path,
         mpc_overrides: dict) -> int:
    """Fly the checked scenario set into the claimed ``out`` and write the results."""
    name = Path(args.scenarios).stem
    t0 = time.perf_counter()
    failed: list[str] = []
    fail_rows: list[tuple[dict, str]] = []
    interrupted: EvaluationInterrupted | None = None
    try:
        episodes = evaluate(sset, args.agent_spec, args.solver, progress=not args.quiet,
                            workers=args.workers, use_ray=args.ray is not None,
                            ray_address=args.ray or None, mpc_overrides=mpc_overrides,
                            batch=args.batch)
    except ConfigError as exc:
        if args.debug:
            raise
        ap.error(str(exc))  # one line, exit status 2
    except EvaluationError as exc:
        episodes, failed = exc.episodes, exc.errors
        fail_rows = exc.failed
    except EvaluationInterrupted as exc:  # Ctrl-C: keep what was complete, marked partial
        episodes, failed, interrupted = exc.episodes, exc.errors, exc
        fail_rows = [({}, e) for e in failed]
    if interrupted is not None and not episodes:
        print(f"wpmpc-evaluate: interrupted before any mission was complete (0 of {interrupted.total}); "
              "nothing written", file=sys.stderr)
        return INTERRUPTED
    if not episodes:
        print(f"wpmpc-evaluate: every episode failed; first: {failed[0]}", file=sys.stderr)
        return 1
    agent = args.agent + (f" --solver {args.solver}" if args.solver else "") + "".join(
        f" --mpc {kv}" for kv in args.mpc)
    shown = _repo_relative(args.scenarios)
    header = (f"# Scenario set `{name}`, agent `{args.agent}`"
              f"{' (' + args.solver + ')' if args.solver else ''}\n\n"
              f"Produced by `python -m experiments.evaluate --scenarios {shown} --agent "
              f"{agent}`; metric definitions in `experiments/evaluation/metrics.py`; agent compute times "
              "in `timings.md` (machine-dependent, not committed).\n\n")
    if interrupted is not None:
        header += (f"**Partial: interrupted (Ctrl-C) after {len(episodes) + len(failed)} of "
                   f"{interrupted.total} missions; the missions in flight were dropped.**\n\n")
    files = write_outputs(episodes, out, header, figures=not args.no_figures and interrupted is None,
                          failed=fail_rows if failed else None, agent=args.agent)
    if interrupted is not None:
        print(f"wpmpc-evaluate: interrupted: kept the {len(episodes)} complete missions of {interrupted.total} "
              f"in {out}/ (marked partial)", file=sys.stderr)
        return INTERRUPTED
    print(terminal_summary(episodes))
    print(f"{len(episodes)} episodes in {time.perf_counter() - t0:.1f} s; "
          f"{timing_markdown(episodes).strip()}")
    print(f"wrote {', '.join(p.name for p in files.values())} to {out}/")
    if failed:
        for f in failed:
            print(f"FAILED: {f}", file=sys.stderr)
        return 1
    return 0


def terminal_summary(episodes: list) -> str:
    """The headline figures per group, one row each, for an 80-120 column terminal (the full
    tables with intervals are in summary.md)."""
    from .report import groups, success

    lines = [f"{'group':<44} {'n':>5} {'success':>8} {'collided':>9} {'box exit':>9} {'speed/v':>8}"]
    for name, eps in groups(episodes).items():
        m = [e.metrics for e in eps]
        k = len(m)
        lines.append(f"{name[:44]:<44} {k:>5} {100 * sum(map(success, m)) / k:>7.1f}% "
                     f"{100 * sum(bool(x['collision']) for x in m) / k:>8.1f}% "
                     f"{100 * sum(x['position_box_violations'] > 0 for x in m) / k:>8.1f}% "
                     f"{sorted(x['speed_ratio'] for x in m)[k // 2]:>8.3f}")
    return "\n".join(lines)


def script() -> None:
    """The console script's entry (``pyproject.toml``): :func:`run_command` of ``main``."""
    from ..evaluation.cli import run_command

    run_command(main)


if __name__ == "__main__":
    script()
