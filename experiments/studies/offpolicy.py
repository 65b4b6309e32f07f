"""The off-policy learner against PPO: validation success per env step and per wall minute.

    python -m experiments.studies.offpolicy [--sac results/sac] [--ppo results/ppo] [--target 0.9]

Reads every ``seed*/progress.csv`` of the two run folders (written by ``experiments.train``:
validation success on the same 256 validation missions, against env steps and wall minutes)
and writes ``<sac>/learning.md`` (one row per run: env steps and wall minutes to the first
validation at ``--target`` or above, best validation and when; the ratio of the medians of
env steps to the target, SAC over PPO: the issue's sample-efficiency figure) and
``<sac>/learning.png`` (success against env steps, log scale, and against wall minutes).
A run that never reaches the target counts as its last env step in neither median: the table
says "never" and the ratio is given over the runs that did, with their count.

    python -m experiments.studies.offpolicy --critic results/sac/seed0 [--missions 64]

checks the critic (the issue's diagnostic of the earlier setup, whose critic did not learn the
value: correlation about -0.1): the run's policy flies ``--missions`` missions of the training
env (its env section, training rules and reward: terminate on collision, the 5 s hold, the
scaled reward), seeds from the validation range; at every step the critics' min Q(s, a) is set
against the discounted return the episode actually collected from that step on (gamma the
run's), over the steps whose return is known: episodes that terminated, or steps at least 250
control steps before a truncation (gamma^250 < 1 %). Prints their correlation and the mean of
Q - G (soft Q includes the entropy bonus the deterministic flight does not collect).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from wpmpc_gym.config import ConfigError


def curve(run: Path) -> dict:
    """A run's validation curve: env steps, wall minutes, success (arrays), from progress.csv."""
    path = run / "progress.csv"
    if not path.is_file():
        raise ConfigError(f"{str(run)!r} has no progress.csv (not a training run folder)")
    rows = list(csv.DictReader(open(path)))
    if not rows:
        raise ConfigError(f"{str(path)!r} has no validation rows")
    return {k: np.array([float(r[c]) for r in rows])
            for k, c in (("steps", "env_steps"), ("wall", "wall_min"), ("success", "success"))}


def first_at(c: dict, target: float) -> tuple[float, float] | None:
    """(env steps, wall minutes) of the first validation at ``target`` or above, else None."""
    hit = np.nonzero(c["success"] >= target)[0]
    return None if hit.size == 0 else (float(c["steps"][hit[0]]), float(c["wall"][hit[0]]))


def runs_of(folder: Path) -> list[Path]:
    runs = sorted(folder.glob("seed*/progress.csv"), key=lambda p: int(p.parent.name[4:]))
    if not runs:
        raise ConfigError(f"no seed*/progress.csv in {str(folder)!r}")
    return [p.parent for p in runs]


def report(sac: Path, ppo: Path, target: float) -> str:
    groups = {"SAC": runs_of(sac), "PPO": runs_of(ppo)}
    lines = ["# The off-policy learner against PPO: validation success per env step and per wall minute", "",
             f"Produced by `python -m experiments.studies.offpolicy --sac {sac} --ppo {ppo} --target {target:g}` "
             "from the runs' `progress.csv` (the 256 validation missions, seeds 200000-200255, after every "
             "`eval_freq_steps`: 50,000 env steps for SAC, 1 M for PPO, so PPO's first crossing is known to 1 M).", "",
             f"| run | env steps | wall [min] | first >= {target:.0%} [M env steps] | at [min] | "
             "best validation | at [M env steps] |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    firsts: dict[str, list[float]] = {"SAC": [], "PPO": []}
    for name, runs in groups.items():
        for run in runs:
            c = curve(run)
            f = first_at(c, target)
            if f is not None:
                firsts[name].append(f[0])
            b = int(np.argmax(c["success"]))
            lines.append(f"| {name} {run.name} | {c['steps'][-1] / 1e6:.2f} M | {c['wall'][-1]:.1f} | "
                         + (f"{f[0] / 1e6:.2f} | {f[1]:.1f}" if f else "never | -")
                         + f" | {c['success'][b]:.1%} | {c['steps'][b] / 1e6:.2f} |")
    lines.append("")
    if firsts["SAC"] and firsts["PPO"]:
        ms, mp = float(np.median(firsts["SAC"])), float(np.median(firsts["PPO"]))
        lines.append(f"Median env steps to {target:.0%}: SAC {ms / 1e6:.2f} M ({len(firsts['SAC'])} of "
                     f"{len(groups['SAC'])} runs reached it), PPO {mp / 1e6:.2f} M ({len(firsts['PPO'])} of "
                     f"{len(groups['PPO'])}); ratio SAC / PPO **{ms / mp:.2f}** (the issue's target: <= 0.20).")
    else:
        lines.append(f"No ratio: SAC reached {target:.0%} in {len(firsts['SAC'])} of {len(groups['SAC'])} runs, "
                     f"PPO in {len(firsts['PPO'])} of {len(groups['PPO'])}.")
    lines += ["", "![validation success against env steps and wall minutes](learning.png)"]
    _figure(groups, sac / "learning.png", target)
    return "\n".join(lines).replace("%", " %") + "\n"


def _figure(groups: dict[str, list[Path]], png: Path, target: float) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.8), dpi=100)
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(1, 2)
    colors = {"SAC": "tab:orange", "PPO": "tab:blue"}
    for name, runs in groups.items():
        for k, run in enumerate(runs):
            c = curve(run)
            lab = name if k == 0 else None
            a1.plot(c["steps"], 100 * c["success"], ".-", color=colors[name], alpha=0.7, label=lab)
            a2.plot(c["wall"], 100 * c["success"], ".-", color=colors[name], alpha=0.7, label=lab)
    a1.set_xscale("log")
    a1.set_xlabel("env steps")
    a2.set_xlabel("wall time [min]")
    for a in (a1, a2):
        a.axhline(100 * target, color="k", lw=0.8, ls="--")
        a.set_ylabel("validation success [%]")
        a.grid(True, alpha=0.3)
        a.legend()
    fig.tight_layout()
    fig.savefig(png)


def critic_check(run: Path, missions: int, seed0: int = 200000) -> dict:
    """Correlation and mean difference of the critics' Q with the realized discounted return."""
    import torch

    from agents.learned import LearnedAgent
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    from ..training.train import read_run

    meta = read_run(run / "run.yaml")
    hyper = meta["hyperparameters"]
    gamma = float(hyper.get("gamma", 0.99))
    env_kwargs = dict(hyper.get("env_kwargs") or {})
    base = env_kwargs.pop("config", None)
    agent = LearnedAgent.load(run)
    env = WaypointQuadSB3VecEnv(missions, config=base, **env_kwargs)
    env.seed(seed0)
    obs = env.reset()
    done = np.zeros(missions, bool)
    q_rows: list[list[float]] = [[] for _ in range(missions)]
    r_rows: list[list[float]] = [[] for _ in range(missions)]
    truncated = np.zeros(missions, bool)
    model = agent.model
    while not done.all():
        o = agent.normalize(obs)  # the run's VecNormalize statistics
        act, _ = model.predict(o.astype(np.float32), deterministic=True)
        with torch.no_grad():
            qs = model.critic(torch.as_tensor(o, dtype=torch.float32), torch.as_tensor(act, dtype=torch.float32))
            q = torch.min(torch.cat(qs, dim=1), dim=1).values.numpy()
        obs, r, d, infos = env.step(act)
        for i in np.nonzero(~done)[0]:
            q_rows[i].append(float(q[i]))
            r_rows[i].append(float(r[i]))
            if d[i]:
                done[i] = True
                truncated[i] = bool(infos[i].get("TimeLimit.truncated", False))
    env.close()
    qs_all, gs_all = [], []
    for m in range(missions):
        rr = np.array(r_rows[m])
        g = np.zeros(len(rr))
        acc = 0.0
        for k in range(len(rr) - 1, -1, -1):
            acc = rr[k] + gamma * acc
            g[k] = acc
        keep = int(len(rr) - 250 if truncated[m] else len(rr))
        qs_all += q_rows[m][:max(keep, 0)]
        gs_all += list(g[:max(keep, 0)])
    qa, ga = np.array(qs_all), np.array(gs_all)
    return {"steps": len(qa), "correlation": float(np.corrcoef(qa, ga)[0, 1]),
            "mean_q_minus_g": float(np.mean(qa - ga)), "mean_g": float(np.mean(ga)),
            "terminated": int((~truncated).sum()), "missions": missions}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.studies.offpolicy", description=__doc__.split("\n")[0])
    ap.add_argument("--sac", default="results/sac", help="folder of the off-policy runs (seed*/)")
    ap.add_argument("--ppo", default="results/ppo", help="folder of the PPO runs (seed*/)")
    ap.add_argument("--target", type=float, default=0.9, help="the validation success to reach, (0, 1]")
    ap.add_argument("--critic", default=None, help="a run folder: check its critic against realized returns")
    ap.add_argument("--missions", type=int, default=64, help="missions of the critic check")
    args = ap.parse_args(argv)
    if args.critic is not None:
        c = critic_check(Path(args.critic), args.missions)
        print(f"{args.critic}: {c['steps']} steps of {c['missions']} missions ({c['terminated']} terminated): "
              f"corr(Q, G) = {c['correlation']:.3f}, mean Q - G = {c['mean_q_minus_g']:.2f} "
              f"(mean G {c['mean_g']:.2f}, in the training reward's units)")
        return 0
    if not 0 < args.target <= 1:
        ap.error(f"--target must be in (0, 1], got {args.target}")
    try:
        text = report(Path(args.sac), Path(args.ppo), args.target)
    except ConfigError as exc:
        ap.error(str(exc))
    (Path(args.sac) / "learning.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
