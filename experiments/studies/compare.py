"""Learned vs MPC: every agent on the same held-out missions and paper trajectories, one table.

    python -m experiments.compare --workers 2 --videos 4   # writes results/comparison.md and results/comparison/

Agents: the MPC with the paper's rule at beta = 0.5 and 1.0 m and with the predictive avoidance
mode (OSQP, the solver the project started with); the learned agents of ``results/ppo`` and
``results/sac`` (each: the seed chosen on validation missions, from ``CHOSEN``, and, for PPO,
the same seed's last policy and the chosen seed under the safety filter, ``filtered:<run>``;
every trained seed on every set for the spread across seeds); and the obstacle-blind velocity
tracker, alone and under the filter (``agents.SafetyFilter``; its interventions per set in a
section of their own). Missions, none used for training, selection or tuning: the
held-out random sets ``random_heldout`` (seeds 100000-100099) and ``random_untouched``
(100100-100299); the fresh random range ``random_fresh_300`` (800000-800299); the held-out
paper-like missions ``paper_like_heldout`` (810000-810299, the learned agents' training
family); the paper's trajectories (``paper_trajectories``, 12 cells); and the adversarial
overshoot family's untuned range (``adversarial_test``, 200 missions). Each figure has a 95 %
bootstrap interval over missions. The spread across training seeds is rliable's interquartile
mean (IQM) and mean with 95 % stratified-bootstrap intervals, with seeds as runs and blocks of
10 consecutive missions as tasks (the score of a task: its success rate; IQM over single 0/1
outcomes would mean nothing).

``--videos K`` also writes, under ``<out>/videos/``, side-by-side videos of the K held-out
missions where the agents' outcomes differ most, and a failure gallery per agent; every run
writes ``<out>/report.html`` (the 300 held-out missions, every agent, explorable in a browser).

``--only <agent folder>`` (repeatable; the folder names under ``<out>``, e.g.
``ppo__seed_3__under_the_safety_filter``) flies only those headline agents again and writes the
table with their rows replaced: every other row, the seed-spread sections and the videos'
list are kept from the ``comparison.md`` there (their agents were not flown), the robustness
and course sections are read again, and ``report.html``, the paper figure and the videos are
left as they were (they need every agent's trajectories). The table's header names the agents
re-flown. For a change that touches one agent (the safety filter's defaults, say) without
flying the other agents' 10^4 missions again.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import numpy as np

from ..evaluation.agent_spec import AgentSpec
from ..evaluation.cli import interruptible
from ..evaluation.evaluate import write_outputs
from ..evaluation.report import AGGREGATES, bootstrap_ci, success
from ..evaluation.runner import Episode, evaluate

HELDOUT = ("configs/scenarios/random_heldout.yaml", "configs/scenarios/random_untouched.yaml")
FRESH = "configs/scenarios/random_fresh_300.yaml"
PAPER_LIKE = "configs/scenarios/paper_like_heldout.yaml"
PAPER = "configs/scenarios/paper_trajectories.yaml"
ADVERSARIAL = "configs/scenarios/adversarial_test.yaml"  # the untuned range (experiments.studies.adversarial)
#: (key, files) of the mission sets, in the table's order.
SETS: list[tuple[str, tuple[str, ...]]] = [("heldout", HELDOUT), ("fresh", (FRESH,)),
                                           ("paper_like", (PAPER_LIKE,)), ("paper", (PAPER,)),
                                           ("adversarial", (ADVERSARIAL,))]
#: Missions per rliable task (consecutive seeds of a set).
TASK_BLOCK = 10
#: A learned algorithm's chosen seed is a row of the headline tables only if its run learned the
#: task (best validation success at least this; run.yaml): a learner that did not is reported
#: across its seeds in its own section (issue 34: "keep SAC out of the headline table").
HEADLINE_MIN_VALIDATION = 0.9

#: (label, agent spec, MPC overrides)
MPC_AGENTS: list[tuple[str, str, dict]] = [
    ("MPC, paper rule, beta = 0.5 m", "mpc", {"perception_radius_m": 0.5}),
    ("MPC, paper rule, beta = 1.0 m", "mpc", {"perception_radius_m": 1.0}),
    ("MPC, predictive avoidance", "mpc", {"avoidance": "predictive"}),
]
VELOCITY: tuple[str, str, dict] = ("velocity tracking (obstacle-blind)",
                                   "agents.baselines:make_velocity_agent", {})
FILTERED_VELOCITY = "velocity tracking under the safety filter"

#: The comparison's columns: rows of the aggregate table (report.AGGREGATES), then compute time.
COMPARED = ("success", "collided", "left the box", "cross-track RMS", "speed / v_ref",
            "time to last wp", "overshoot")
COLUMNS = [(a.short, a.fn, a.stat, a.unit) for s in COMPARED for a in AGGREGATES if a.short == s] + [
    ("compute / step", lambda m: m["compute_median_ms"], "median", "ms")]


#: Progress bars of the runs (off with --quiet).
PROGRESS = {"on": True}


def slug(label: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in label.lower()).strip("_")


def fingerprint(agent: str | AgentSpec, mpc: dict, scenario_file: str) -> str:
    """What produced a set of episodes: the package version, the agent spec and overrides, the
    scenario file's bytes and, for a learned agent, its model's bytes (sha256)."""
    import hashlib

    import wpmpc_gym

    from .. import resolve_path
    from ..evaluation.episode_cache import code_fingerprint
    h = hashlib.sha256()
    spec = AgentSpec.parse(agent)
    h.update(repr((wpmpc_gym.__version__, code_fingerprint(), spec.text, sorted(mpc.items()))).encode())
    h.update(resolve_path(scenario_file, "scenarios").read_bytes())
    if spec.run is not None:
        p = Path(spec.run)
        for f in ([p] if p.is_file() else [p / "model.zip", p / "vecnormalize.pkl", p / "run.yaml"]):
            if f.is_file():
                h.update(f.read_bytes())
    return h.hexdigest()


def run_agent(label: str, spec: str | AgentSpec, mpc: dict, scenario_file: str, out: Path,
              workers: int, reuse: bool = False) -> list[Episode]:
    """Fly one agent over a scenario set (or, with ``reuse``, rebuild the episodes a previous run
    of this script kept in ``out``, ``experiments.evaluation.episode_cache``, if its fingerprint says they
    came from the same code, agent, overrides, scenario file and model), and write its outputs."""
    from ..evaluation import episode_cache
    from ..evaluation.agent_spec import cached_agent_factory

    fp = fingerprint(spec, mpc, scenario_file)
    header = f"# `{Path(scenario_file).stem}`, {label}\n\nProduced by `python -m experiments.compare`.\n\n"
    if reuse:
        eps, why = episode_cache.load(out, fp, scenario_file, cached_agent_factory(spec, None, mpc))
        if eps is not None:
            print(f"  {label} on {Path(scenario_file).stem}: {len(eps)} episodes (reused)", flush=True)
            # the files are rendered again from the episodes (the report's code may have changed)
            write_outputs(eps, out, header, figures=False, agent=label, report=False)
            return eps
        print(f"  {label} on {Path(scenario_file).stem}: not reused, {why}: flying them again", flush=True)
    eps = evaluate(scenario_file, spec, progress=PROGRESS["on"], workers=workers, mpc_overrides=mpc)
    write_outputs(eps, out, header, figures=False, agent=label, report=False)
    episode_cache.save(out, fp, eps, scenario_file)
    print(f"  {label} on {Path(scenario_file).stem}: {len(eps)} episodes", flush=True)
    return eps


def row(label: str, episodes: list[Episode]) -> str:
    cells = []
    for _, fn, stat, unit in COLUMNS:
        est, lo, hi = bootstrap_ci(np.array([fn(e.metrics) for e in episodes]), stat)
        f = ".1f" if unit in ("%", "s") else ".3f"
        cells.append(f"{est:{f}} [{lo:{f}}, {hi:{f}}]")
    return f"| {label} | {len(episodes)} | " + " | ".join(cells) + " |"


def table(rows: list[str]) -> list[str]:
    head = "| agent | missions | " + " | ".join(
        f"{n}{' [' + u + ']' if u else ''}" for n, _, _, u in COLUMNS) + " |"
    return [head, "|---|---|" + "---|" * len(COLUMNS), *rows]


FILTER_HEADING = "## The safety filter's interventions"
FILTER_HEADER = ("| agent | set | missions | steps changed [%] | steps flown by the MPC (stall rule) [%] "
                 "| missions with a change [%] | mean change [N] | largest change [N] "
                 "| no certified plan / 1,000 steps |")


def kept_sections(path: Path) -> dict[str, list[str]]:
    """Each ``## `` section of an earlier ``comparison.md``: heading -> its lines, the heading
    first (``--only``)."""
    out: dict[str, list[str]] = {}
    heading = None
    for line in path.read_text().splitlines():
        if line.startswith("## "):
            heading = line
            out[heading] = []
        if heading is not None:
            out[heading].append(line)
    return out


def kept_rows(kept: dict[str, list[str]], heading: str, prefix: str) -> list[str]:
    """The table rows under ``heading`` of the earlier file that start with ``prefix``."""
    return [r for r in kept.get(heading, []) if r.startswith(prefix)]


def kept_row(kept: dict[str, list[str]], heading: str, label: str) -> str:
    """The earlier file's row of ``label`` under ``heading`` (``--only``)."""
    found = kept_rows(kept, heading, f"| {label} |")
    if not found:
        raise SystemExit(f"wpmpc-compare: --only: the earlier comparison.md has no row {label!r} under "
                         f"{heading!r}: fly the whole comparison")
    return found[0]


#: (key, title) of the comparison's sets, in the table's order (for the filter's section)
SET_TITLES = {"heldout": "held-out random", "fresh": "fresh random", "paper_like": "paper-like",
              "paper": "paper's 12 cells", "adversarial": "adversarial"}


def filter_section(results: dict[str, dict[str, list[Episode]]], kept: dict[str, list[str]] | None = None,
                   labels: list[str] | None = None) -> list[str]:
    """The safety filter's diagnostics per set (``agents.SafetyFilter``): steps it changed (of
    all steps), missions it changed any step of, the mean and largest thrust change of a
    changed step, steps without a plan keeping the rows (the softened fallback) per 1,000.
    ``kept`` (``--only``): the earlier file's rows of this section, used, in ``labels``' order,
    for the agents ``results`` does not hold."""
    rows = []
    for key, runs in results.items():
        for label in labels or list(runs):
            if "safety filter" not in label:
                continue
            if label not in runs:
                old = kept_rows(kept or {}, FILTER_HEADING, f"| {label} | {SET_TITLES.get(key, key)} |")
                if any(r.count("|") != FILTER_HEADER.count("|") for r in old):
                    raise SystemExit(f"wpmpc-compare: --only: the earlier rows of {label!r} in the filter's "
                                     "section have other columns than this code writes: fly that agent too")
                rows += old
                continue
            eps = runs[label]
            m = [e.metrics for e in eps]
            steps = sum(x["steps"] for x in m)
            changed = sum(x["filter_intervention_steps"] for x in m)
            dev = sum(x["filter_deviation_mean_n"] * x["steps"] for x in m)
            took = sum(x.get("filter_takeover_steps", 0) for x in m)
            rows.append(f"| {label} | {SET_TITLES.get(key, key)} | {len(m)} | {100.0 * changed / steps:.2f} | "
                        f"{100.0 * took / steps:.2f} | "
                        f"{100.0 * np.mean([x['filter_intervention_steps'] > 0 for x in m]):.1f} | "
                        f"{dev / changed if changed else 0.0:.2f} | "
                        f"{max(x['filter_deviation_max_n'] for x in m):.2f} | "
                        f"{1000.0 * sum(x['filter_infeasible_steps'] for x in m) / steps:.1f} |")
    if not rows:
        return []
    from agents.safety_filter import FilterConfig
    from wpmpc_gym.config import EnvConfig

    fc = FilterConfig()  # the defaults the filtered agents fly with (and the default T)
    return [FILTER_HEADING, "",
            "`agents.SafetyFilter` (`--agent filtered:<agent>`): each step the agent's action is applied "
            "unchanged when it passes the braking guard (after it, the vehicle could stop short of every "
            "active obstacle at half the box's braking) and a plan starting with it keeps the predictive "
            "MPC's rows (its design model, the boxes, a separating plane per step for every obstacle, "
            f"the braking-aware terminal rows); otherwise the nearest input that does (for {fc.handover_steps} "
            "steps after a change, or when the guard refuses: the last plan's next input); with no such "
            f"plan, the MPC's softened QP; after {fc.stall_refusals} refusals on one waypoint (the stall "
            "rule), the MPC's own steps until the waypoint changes (at most "
            f"{fc.stall_takeover_steps * EnvConfig().control_period_s:g} s"
            + (f"; once the last waypoint is reached, until {fc.stall_hold_handback_steps} proposals in a "
               "row would pass" if fc.stall_hold_handback_steps > 0 else "") + "). "
            "Changed steps over all steps, and of them the steps the stall rule gave to the MPC; the "
            "thrust change of a changed step, N; steps with no plan keeping the rows per 1,000 steps.", "",
            FILTER_HEADER, "|---|---|---|---|---|---|---|---|---|", *rows, ""]


def seed_spread(algorithm: str, per_seed: dict[int, dict[str, list[Episode]]]) -> list[str]:
    """Success across training seeds of one algorithm: per seed and set, and rliable's IQM and
    mean over seeds (runs) x blocks of TASK_BLOCK missions (tasks), with 95 % intervals."""
    def has(k: str) -> bool:
        return all(k in v for v in per_seed.values())

    sets = [k for k in ("heldout", "fresh", "paper_like") if has(k)]
    # the paper's cells and the adversarial family per seed too (too few missions, or one
    # family, for rliable's tasks: counts and rates only)
    extra = [k for k in ("paper", "adversarial") if has(k)]
    lines = [f"| {algorithm} seed | " + " | ".join(f"success on {k} [%]" for k in sets)
             + " | collided on heldout + fresh [%] |"
             + "".join(" paper cells flown |" if k == "paper" else " collided on adversarial [%] |"
                       for k in extra), "|---|" + "---|" * (len(sets) + 1 + len(extra))]
    for s_, runs in sorted(per_seed.items()):
        both = runs["heldout"] + runs["fresh"]
        cells = []
        for k in extra:
            if k == "paper":
                cells.append(f"{sum(success(e.metrics) for e in runs[k])} of {len(runs[k])}")
            else:
                cells.append(f"{100 * np.mean([bool(e.metrics['collision']) for e in runs[k]]):.1f}")
        lines.append(f"| {s_} | " + " | ".join(f"{100 * np.mean([success(e.metrics) for e in runs[k]]):.1f}"
                                              for k in sets)
                     + f" | {100 * np.mean([bool(e.metrics['collision']) for e in both]):.1f} |"
                     + "".join(f" {c} |" for c in cells))
    try:
        from rliable import library as rly
        from rliable import metrics as rmetrics
    except ImportError as exc:
        return lines + ["", f'rliable unavailable ({exc}; pip install -e ".[rl]")']
    lines += ["", f"| {algorithm}, all seeds (rliable, 95 % stratified bootstrap) | IQM success [%] "
              "| mean success [%] |", "|---|---|---|"]
    for k in sets:
        mat = []
        for _, runs in sorted(per_seed.items()):
            v = np.array([success(e.metrics) for e in runs[k]], dtype=float)
            n = len(v) // TASK_BLOCK * TASK_BLOCK
            mat.append(v[:n].reshape(-1, TASK_BLOCK).mean(axis=1))
        scores = {algorithm: np.vstack(mat)}  # (runs, tasks)
        np.random.seed(0)  # rliable's bootstrap (arch) also draws from numpy's global generator
        pt, ci = rly.get_interval_estimates(
            scores, lambda x: np.array([rmetrics.aggregate_iqm(x), rmetrics.aggregate_mean(x)]), reps=2000,
            random_state=np.random.RandomState(0))  # a fixed resampling: the table is reproducible
        p, c = pt[algorithm], ci[algorithm]
        lines.append(f"| {k} ({len(per_seed)} seeds x {scores[algorithm].shape[1]} tasks) | "
                     f"{100 * p[0]:.1f} [{100 * c[0, 0]:.1f}, {100 * c[1, 0]:.1f}] | "
                     f"{100 * p[1]:.1f} [{100 * c[0, 1]:.1f}, {100 * c[1, 1]:.1f}] |")
    return lines


def most_different(runs: dict[str, list[Episode]], k: int) -> list[int]:
    """Indices of the k missions where the agents' outcomes differ most: most distinct outcomes,
    then the largest spread of success among agents, then the order of the set."""
    from ..evaluation.html_report import outcome

    n = min(len(v) for v in runs.values())
    def score(i: int) -> tuple[int, float, int]:
        outs = [outcome(v[i].metrics) for v in runs.values()]
        succ = np.array([o == "success" for o in outs], dtype=float)
        return (len(set(outs)), float(min(succ.mean(), 1 - succ.mean())), -i)
    return sorted(range(n), key=score, reverse=True)[:k]


def write_videos(runs: dict[str, list[Episode]], specs: dict[str, tuple[str, dict]], k: int,
                 out: Path) -> list[Path]:
    """Side-by-side videos of the k missions that differ most, and a failure gallery per agent."""
    from ..evaluation.agent_spec import make_agent_factory
    from ..evaluation.html_report import outcome
    from ..evaluation.scenarios import load_scenarios
    from .videos import failure_gallery, record, side_by_side, write_video

    written = []
    bases = {sf: load_scenarios(sf)[0] for sf in HELDOUT}
    set_of = []  # the scenario file of each held-out episode, in order
    for sf in HELDOUT:
        set_of += [sf] * len(load_scenarios(sf)[1])
    for i in most_different(runs, k):
        sc = next(iter(runs.values()))[i].scenario
        panels = {}
        for label, (spec, mpc) in specs.items():
            factory = make_agent_factory(spec, mpc_overrides=mpc or None)
            scm = sc if not mpc else type(sc)(sc.labels, sc.seed, sc.env, sc.vehicle, {**sc.mpc, **mpc})
            frames, ep = record(bases[set_of[i]], scm, factory)
            panels[f"{label}: {outcome(ep.metrics)}"] = frames
        written.append(write_video(side_by_side(panels), out / "videos" / f"mission_seed{sc.seed}.mp4"))
    for label, eps in runs.items():
        g = failure_gallery(eps, out / "videos" / f"failures_{slug(label)}.png", label)
        if g is not None:
            written.append(g)
    # an earlier run's videos and galleries that this run did not write (other missions, an
    # agent that has no failure now) would be listed nowhere and describe other agents
    for old in [*(out / "videos").glob("mission_seed*.mp4"), *(out / "videos").glob("failures_*.png")]:
        if old not in written:
            old.unlink()
    return written


def remove_stale_agents(out: Path, written: set[str]) -> list[Path]:
    """Delete the agent folders of ``out`` that an earlier run wrote and this one did not (a
    seed no longer chosen, a retired agent): their summaries would describe agents the table
    does not. Only folders holding this script's episodes (``episodes.json``, or the ``episodes.pkl``
    of <= 0.5) are touched."""
    removed = []
    for d in sorted(out.iterdir()) if out.is_dir() else []:
        if d.is_dir() and d.name not in written and (any(d.rglob("episodes.json")) or any(d.rglob("episodes.pkl"))):
            shutil.rmtree(d)
            removed.append(d)
    return removed


def paper_figure(runs: dict[str, list[Episode]], path: Path) -> None:
    """Paths of the agents on the paper's trajectories, no disturbance (X-Y for trajectory 1,
    X-Z for trajectory 2), one row per speed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from wpmpc_gym.render import obstacle_outline

    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    fig = Figure(figsize=(11, 9), dpi=100)
    FigureCanvasAgg(fig)
    axs = fig.subplots(3, 2, squeeze=False)
    for c, (traj, plane) in enumerate((("traj1", (0, 1)), ("traj2", (0, 2)))):
        for r, v in enumerate(("3.0", "4.0", "5.0")):
            ax = axs[r, c]
            drawn = False
            for k, (label, eps) in enumerate(runs.items()):
                for e in eps:
                    lab = e.scenario.labels
                    if lab["trajectory"] != traj or lab["speed"] != v or lab["disturbance"] != "none":
                        continue
                    if not drawn:
                        w = e.mission.waypoints
                        for obstacle in e.mission.obstacles:
                            hull = obstacle_outline(obstacle.vertices, plane)
                            ax.fill(hull[:, 0], hull[:, 1], color="red", alpha=0.4)
                        ax.plot(w[:, plane[0]], w[:, plane[1]], "k--", lw=0.8)
                        ax.plot(w[:, plane[0]], w[:, plane[1]], "k*", ms=8)
                        drawn = True
                    hit = " (collides)" if e.metrics["collision"] else ""
                    ax.plot(e.path[:, plane[0]], e.path[:, plane[1]], color=colors[k % 5], lw=1.2,
                            label=label + hit)
            ax.set_title(f"{traj}, v̄ = {v} m/s", fontsize=9)
            ax.set_xlabel("X_G [m]")
            ax.set_ylabel(("Y_G" if c == 0 else "Z_G") + " [m]")
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path)


def chosen_seed(runs_dir: Path) -> int | None:
    f = runs_dir / "CHOSEN"
    return int(f.read_text().split()[0]) if f.is_file() else None


def learned_the_task(run: Path) -> bool:
    """The run's best validation success reached HEADLINE_MIN_VALIDATION (its run.yaml)."""
    from ..training.train import read_run

    return float(read_run(run / "run.yaml")["best_validation_success"]) >= HEADLINE_MIN_VALIDATION


def trained_seeds(runs_dir: Path) -> list[int]:
    return sorted(int(p.name[4:]) for p in runs_dir.glob("seed*") if (p / "run.yaml").is_file()
                  and (p / "model.zip").is_file())


@interruptible("wpmpc-compare")
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=1, help="local worker processes")
    ap.add_argument("--ppo", default="results/ppo", help="folder of the PPO runs (seed*/)")
    ap.add_argument("--sac", default="results/sac", help="folder of the SAC runs (seed*/)")
    ap.add_argument("--robustness", default="results/robustness",
                    help="the robustness grid's agent folders (read, not flown: experiments.studies.robustness)")
    ap.add_argument("--courses", default="results/courses",
                    help="the course study's agent folders (read, not flown: experiments.studies.courses)")
    ap.add_argument("--out", default="results/comparison",
                    help="folder of the per-agent results; the table goes beside it (<out>.md)")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace earlier results in --out (the shipped results/comparison included)")
    ap.add_argument("--reuse", action="store_true",
                    help="rebuild from the episodes a previous run kept (episodes.json/.npz) instead of flying them")
    ap.add_argument("--videos", type=int, default=0, metavar="K",
                    help="side-by-side videos of the K held-out missions that differ most, and failure galleries")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument("--only", action="append", default=None, metavar="AGENT_FOLDER",
                    help="fly only this headline agent (its folder under --out) and keep every other row "
                         "of the comparison.md there (module docstring)")
    args = ap.parse_args(argv)
    PROGRESS["on"] = not args.quiet
    out = Path(args.out)
    from wpmpc_gym.files import FileFormatError, claim_folder

    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    if args.videos < 0:
        ap.error(f"--videos must be >= 0, got {args.videos}")
    table_file = out.parent / "comparison.md"
    if args.only and not table_file.is_file():
        ap.error(f"--only keeps the other rows of {str(table_file)!r}, which does not exist: fly the whole comparison")
    if args.only and args.videos:
        ap.error("--only leaves the videos as they were: drop --videos")
    if (any(out.rglob("episodes.csv")) or table_file.exists()) and not (args.overwrite or args.reuse):
        ap.error(f"{str(out)!r} already holds results: pass --overwrite to replace them (or "
                 "--reuse to rebuild the table from their episodes), or --out elsewhere")
    try:
        claim = claim_folder(out)  # a second run into the same --out is refused
    except FileFormatError as exc:
        ap.error(str(exc))
    with claim:
        return _compare(args, out, table_file)


def _compare(args: argparse.Namespace, out: Path, table_file: Path) -> int:
    """Fly every agent over every set into the claimed ``out`` and write the table."""
    agents = [*MPC_AGENTS]
    learned: dict[str, tuple[Path, list[int], int | None]] = {}
    headless: list[str] = []  # algorithms whose chosen run did not learn the task
    for algo, folder in (("PPO", Path(args.ppo)), ("SAC", Path(args.sac))):
        seeds, chosen = trained_seeds(folder), chosen_seed(folder)
        learned[algo] = (folder, seeds, chosen)
        if chosen is not None and not learned_the_task(folder / f"seed{chosen}"):
            headless.append(algo)
        elif chosen is not None:
            agents.append((f"{algo} (seed {chosen}, chosen on validation)", str(folder / f"seed{chosen}"), {}))
            if algo == "PPO":
                last = folder / f"seed{chosen}" / "last_model.zip"
                agents.append((f"PPO (seed {chosen}, last policy)", f"ppo:{last}", {}))
                agents.append((f"PPO (seed {chosen}) under the safety filter",
                               f"filtered:{folder / f'seed{chosen}'}", {}))
    agents.append(VELOCITY)
    agents.append((FILTERED_VELOCITY, "filtered:velocity", {}))
    only = set(args.only or [])
    kept: dict[str, list[str]] = {}
    if only:
        known = {slug(label): label for label, _, _ in agents}
        bad = sorted(only - set(known))
        if bad:
            raise SystemExit(f"wpmpc-compare: --only {bad}: not a headline agent's folder; known: {sorted(known)}")
        chosen_runs = sorted(known[o] for o in only if "chosen on validation" in known[o])
        if chosen_runs:  # its episodes are a row of the seed spread too
            raise SystemExit(f"wpmpc-compare: --only {chosen_runs}: a chosen run is in the seed spread as "
                             "well: fly the whole comparison")
        kept = kept_sections(table_file)
    results: dict[str, dict[str, list[Episode]]] = {key: {} for key, _ in SETS}
    for label, text, mpc in agents:
        if only and slug(label) not in only:
            continue
        spec = AgentSpec.parse(text)  # parsed once per agent, passed down as it is
        for key, files in SETS:
            eps: list[Episode] = []
            for sf in files:
                eps += run_agent(label, spec, mpc, sf, out / slug(label) / Path(sf).stem, args.workers, args.reuse)
            results[key][label] = eps
    if only:
        return _write_table(args, out, table_file, agents, results, {}, learned, headless, kept)
    agent_folders = {slug(label) for label, _, _ in agents}
    spread: dict[str, dict[int, dict[str, list[Episode]]]] = {}
    for algo, (folder, seeds, chosen) in learned.items():
        for s_ in seeds:
            shown = f"{algo} (seed {s_}, chosen on validation)" if s_ == chosen and algo not in headless else None
            runs: dict[str, list[Episode]] = {}
            if shown is None:
                agent_folders.add(f"{algo.lower()}_seed{s_}")
            for key, _ in SETS:
                if shown is not None:
                    runs[key] = results[key][shown]
                    continue
                runs[key] = []
                for sf in dict(SETS)[key]:
                    runs[key] += run_agent(f"{algo} seed {s_}", str(folder / f"seed{s_}"), {}, sf,
                                           out / f"{algo.lower()}_seed{s_}" / Path(sf).stem, args.workers,
                                           args.reuse)
            spread.setdefault(algo, {})[s_] = runs
    remove_stale_agents(out, agent_folders)
    paper_figure({k: v for k, v in results["paper"].items() if not k.startswith("velocity") and "last" not in k},
                 out / "paper_trajectories.png")
    from ..evaluation.html_report import write_report

    write_report(out / "report.html", results["heldout"], "Learned vs MPC: the 300 held-out missions")
    return _write_table(args, out, table_file, agents, results, spread, learned, headless, kept)


def _write_table(args: argparse.Namespace, out: Path, table_file: Path, agents: list[tuple[str, str, dict]],
                 results: dict[str, dict[str, list[Episode]]],
                 spread: dict[str, dict[int, dict[str, list[Episode]]]],
                 learned: dict[str, tuple[Path, list[int], int | None]], headless: list[str],
                 kept: dict[str, list[str]]) -> int:
    """``comparison.md`` from the agents' episodes (``results``); with ``--only``, the agents
    ``results`` does not hold keep their rows of the earlier file (``kept``)."""
    labels = [label for label, _, _ in agents]
    flown = [label for label in labels if label in results["heldout"]]
    n_adv = len(next(iter(results["adversarial"].values())))
    headings = {
        "heldout": "## Held-out random missions (seeds 100000-100299, 300 missions)",
        "fresh": "## A fresh random range (seeds 800000-800299, 300 missions, fixed before the 0.4 agents "
                 "were trained)",
        "paper_like": "## Held-out paper-like missions (seeds 810000-810299, 300 missions; the learned agents' "
                      "training family)",
        "paper": "## The paper's trajectories (v̄ = 3, 4, 5 m/s; no disturbance and f_d = (0.5, 0, 0) N; "
                 "paper gains; 12 cells)",
        "adversarial": f"## The adversarial overshoot family, untuned range ({n_adv} missions)"}

    def rows(key: str) -> list[str]:
        return table([row(k, results[key][k]) if k in results[key] else kept_row(kept, headings[key], k)
                      for k in labels])

    only_note = ([f"Rows re-flown by `python -m experiments.compare --only` (the others, the seed spread and "
                  f"`comparison/report.html` from the run before): {', '.join(flown)}.", ""] if kept else [])
    lines = ["# Learned vs MPC: the comparison", "",
             "Produced by `python -m experiments.compare` (see its docstring). Each cell: estimate "
             "[95 % bootstrap interval over missions]; rates are means, the rest medians. Success: "
             "every waypoint reached and no collision. Compute per step is wall time on the machine "
             "that ran it (2-core x86_64 here; +-30 % between runs), the only machine-dependent column. "
             "Explore every held-out mission and agent in `comparison/report.html`.", "", *only_note,
             headings["heldout"], "", *rows("heldout"), "",
             headings["fresh"], "", *rows("fresh"), "",
             headings["paper_like"], "", *rows("paper_like"), "",
             headings["paper"], "", *rows("paper"), "",
             "Per-cell results: `results/comparison/<agent>/paper_trajectories/summary.md`; paths "
             "without disturbance: `results/comparison/paper_trajectories.png`.", "",
             headings["adversarial"], "",
             "Cubes on the overshoot bulge of a corner or past the final waypoint, where the "
             "obstacle-blind flight enters them, every straight leg clear by >= 0.3 m "
             "(`python -m experiments.adversarial`, `configs/scenarios/adversarial_test.yaml`; never "
             "tuned on). Overshoot: the largest distance flown past a waypoint along its leg.", "",
             *rows("adversarial"), ""]
    lines += filter_section(results, kept, labels)
    from .robustness import summary_section

    lines += summary_section(Path(args.robustness))
    from .courses import summary_section as courses_section

    lines += courses_section(Path(args.courses))
    for h, section in kept.items():  # --only: the seed spread and the videos' list of the run before
        if h.endswith("across training seeds") or h.startswith("## Videos and failure galleries"):
            lines += section
    for algo, per_seed in spread.items():
        if per_seed:
            note = ([f"Not in the tables above: its chosen run (seed {learned[algo][2]}) did not learn the task "
                     f"(best validation success below {HEADLINE_MIN_VALIDATION:.0%}; "
                     f"`{learned[algo][0]}/README.md` says what was tried).", ""]
                    if algo in headless else [])
            lines += [f"## {algo} across training seeds", "", *note, *seed_spread(algo, per_seed), ""]
    if args.videos:
        specs = {label: (spec, mpc) for label, spec, mpc in agents
                 if label in ("MPC, predictive avoidance", "MPC, paper rule, beta = 0.5 m") or "chosen" in label}
        written = write_videos({k: results["heldout"][k] for k in specs}, specs, args.videos, out)
        lines += ["## Videos and failure galleries", "",
                  f"`python -m experiments.compare --videos {args.videos}`: side by side, the held-out missions "
                  "where the agents' outcomes differ most; per agent, a grid of its failed held-out missions.", "",
                  *[f"- [`{p.relative_to(out.parent)}`]({p.relative_to(out.parent)})" for p in written], ""]
    from wpmpc_gym.files import write_atomic

    write_atomic(table_file, "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
