"""The safety filter's parameters, chosen on its own tuning set: ``results/safety_filter/tuning.md``;
and training with the filter in the loop against training without it: ``training.md``.

    python -m experiments.studies.safety_filter [--workers 2] [--out results/safety_filter]
    python -m experiments.studies.safety_filter --training   # after the two runs below
    python -m experiments.studies.safety_filter --grid ramp   # the vertical ramp: tuning_ramp.md
    python -m experiments.studies.safety_filter --grid guard  # the braking guard: tuning_guard.md
    python -m experiments.studies.safety_filter --grid courses  # on hard courses: tuning_courses.md
    python -m experiments.studies.safety_filter --grid fallback  # the same set: tuning_fallback.md
    python -m experiments.studies.safety_filter --grid final  # courses and one box: tuning_final.md
    python -m experiments.studies.safety_filter --grid intersample  # the same: tuning_intersample.md
    python -m experiments.studies.safety_filter --grid tube_cap  # the same: tuning_tube_cap.md
    python -m experiments.studies.safety_filter --grid stall  # the same and paper-like: tuning_stall.md
    python -m experiments.studies.safety_filter --grid stall_speed  # the same: tuning_stall_speed.md
    python -m experiments.studies.safety_filter --grid stall_closing  # the same: tuning_stall_closing.md
    python -m experiments.studies.safety_filter --grid stall_handback  # the same: tuning_stall_handback.md
    python -m experiments.studies.safety_filter --grid stall_hold  # the same: tuning_stall_hold.md
    python -m experiments.studies.safety_filter --grid stall_hold_handback  # tuning_stall_hold_handback.md
    python -m experiments.studies.safety_filter --grid stall_clear  # the same: tuning_stall_clear.md

The training comparison reads two runs of the same seed and env steps,
``python -m experiments.train --config configs/ppo/ppo_filtered.yaml --seeds 0 --out
results/safety_filter/ppo_filtered`` (the filter in the env step, the applied action stored) and
``python -m experiments.train --config configs/ppo/ppo.yaml --steps 3000000 --seeds 0 --out
results/safety_filter/ppo_unfiltered``: their training episodes that collided (run.yaml), their
validation success against env steps (progress.csv, drawn in ``training.png``), and each final
(chosen) policy on the held-out ``random_heldout`` set alone and under the filter.

Flies ``configs/scenarios/filter_tune.yaml`` (150 random and 150 paper-like missions, seeds
930000-930149: no evaluation set, training or validation generator touches them) with the PPO
run ``results/ppo/CHOSEN`` alone, the predictive MPC alone, and the PPO policy under the filter
(``agents.SafetyFilter``) for each variant of the grid below, and writes one table. The rule:
the fewest collided missions, then the highest success, then the fewest changed steps; the
chosen variant is the filter's default (``FilterConfig``), which the table states.

``--grid <name>`` flies a later grid (``tuning_<name>.md``, ``GRIDS``) on that set and on
``configs/scenarios/filter_tune_stress.yaml`` (five perturbed cells of the robustness grid's
family, 40 missions each, seeds 930200-930239), where collisions are frequent enough to tell the
variants apart, with the same rule over the 500 missions of both sets: ``ramp``, the vertical
ramp of the certified plans (``vertical_ramp_n``: 0, 0.5, 1, 2 N per step; with the tube 0.05 m
for 1 and 2); ``guard``, the braking guard (``guard_braking_fraction``: 0, 0.25, 0.5, 0.75; with a
handover of 5 steps for 0.5); ``coupling``, the design model's thrust-magnitude coupling
(``magnitude_coupling``: on every QP, ``all``, or on a changed step's only, ``replacement``) with
the guard and handover (the defaults), and on replacements without the handover, beside the
defaults without it; ``courses``, on ``configs/scenarios/filter_tune_courses.yaml`` (200 hard
courses, seeds 930300-930499) with the course policy ``results/courses/ppo_rl4/CHOSEN`` instead
(the set where the filter made that policy collide most): the defaults, the tube
(``margin_m`` 0.02, 0.05), a reserve of authority (``authority`` 0.8), a stricter guard (0.25)
and the coupling on every QP, each one change from the defaults; ``fallback``, on the same set,
the softened fallback's slack weights (``fallback_slack_weight`` 1e6 against the MPC's 1e3),
the authority reserve and the tube, alone and combined; ``final``, the fallback grid's
combinations on the course set (with the course policy) and the two one-box sets (with the
shipped PPO) together, the rule over the 700 missions; ``intersample``, on the same three sets,
the defaults it chose against them with the inter-sample margin (``intersample_margin``: each
per-step plane pushed out by half the predicted steps next to its point); ``tube_cap``, the same
sets, the tube's tightening capped at 0.3 and 0.5 m (``margin_cap_m``; uncapped, the terminal
rows take 1.05 m, which stalls plans that end near a face); ``stall``, the stall rule
(``stall_refusals``: the MPC flies after that many refused proposals on one waypoint, until the
waypoint changes or for ``stall_takeover_steps``) on the same three sets and on
``configs/scenarios/filter_tune_paper_like.yaml`` (400 paper-like missions, seeds
930500-930899, where the filter's stalls are), the rule over the 1,100 missions;
``stall_speed``, on the same four sets, the defaults it chose against the rule counting
refusals below 1 m/s only (``stall_speed_m_s``), its PPO and MPC rows left to ``tuning_stall.md``;
``stall_closing``, the same way, against refusals counted only while closing on the waypoint below
0.5 m/s (``stall_closing_m_s``: a fast approach the guard refuses is not a stall) and against a
30-step (3 s) takeover; ``stall_handback``, the same way, against a takeover that ends once 5
proposals in a row would pass the filter (``stall_handback_steps``); ``stall_hold``, the rule off
once the last waypoint is reached (``stall_in_hold``), alone (the default's rows are those two
files', which repeat each other to the digit); ``stall_hold_handback``, the same way, the
takeover handed back in the hold only once 5 or 10 proposals in a row would pass
(``stall_hold_handback_steps``; chosen: 5); ``stall_clear``, against that new default, the
takeover handed back once no obstacle is active (``stall_handback_clear``).

Grid: the tube tightening ``margin_m`` (0, 0.02, 0.05 m per predicted step), the fallback
without a certified plan (``mpc``: the MPC's softened QP; ``nearest``: the softened QP nearest
the proposal; ``backup``: the last certified plan's next input), and the activation (every
obstacle at every step, or the MPC's speed-dependent rule: ``activation_radius_m: null``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..evaluation.report import bootstrap_ci, success
from ..evaluation.runner import Episode, evaluate
from ..evaluation.scenarios import scenario_set

TUNE = "configs/scenarios/filter_tune.yaml"
STRESS = "configs/scenarios/filter_tune_stress.yaml"
COURSES = "configs/scenarios/filter_tune_courses.yaml"
PAPER_LIKE = "configs/scenarios/filter_tune_paper_like.yaml"
#: the one-box grids' sets: the tuning set and the stress set (500 missions)
ONE_BOX_SETS = ((TUNE, "tuning set (300)"), (STRESS, "stress set (200)"))
#: (title, [(label, FilterConfig items)]) of the later grids (``--grid <name>``)
GRIDS: dict[str, tuple[str, list[tuple[str, dict]]]] = {
    # flown before the braking guard was the default: its variants keep the guard and handover off
    "ramp": ("vertical ramp", [
        (f"ramp {r} N per step, margin {m} m",
         {"vertical_ramp_n": r, "margin_m": m, "guard_braking_fraction": 0.0, "handover_steps": 0})
        for r, m in ((0.0, 0.0), (0.5, 0.0), (1.0, 0.0), (2.0, 0.0), (1.0, 0.05), (2.0, 0.05))]),
    "guard": ("braking guard", [
        (f"guard {f}, handover {h} steps", {"guard_braking_fraction": f, "handover_steps": h})
        for f, h in ((0.0, 0), (0.25, 0), (0.5, 0), (0.75, 0), (0.5, 5))]),
    # the design model's thrust-magnitude coupling (on every QP or on replacements only) beside the defaults
    "coupling": ("thrust-magnitude coupling", [
        (f"coupling {c}, guard {f}, handover {h} steps",
         {"magnitude_coupling": c, "guard_braking_fraction": f, "handover_steps": h})
        for c, f, h in (("off", 0.5, 5), ("all", 0.5, 5), ("replacement", 0.5, 5), ("replacement", 0.5, 0))]),
    # on hard courses with the course policy (GRID_SETS): the defaults, the tube, a reserve of
    # authority, a stricter guard and the coupling, each one change from the defaults
    "courses": ("variants on hard courses", [
        ("the defaults", {}),
        ("tube 0.02 m per step", {"margin_m": 0.02}),
        ("tube 0.05 m per step", {"margin_m": 0.05}),
        ("authority 0.8 after the first input", {"authority": 0.8}),
        ("guard 0.25", {"guard_braking_fraction": 0.25}),
        ("coupling all", {"magnitude_coupling": "all"})]),
    # the softened fallback's slack weights (fallback_slack_weight; the MPC's are 1e3), alone and
    # with the courses grid's two best, on the same set
    "fallback": ("fallback's slack weights on hard courses", [
        ("the defaults", {}),
        ("slack 1e6", {"fallback_slack_weight": 1e6}),
        ("authority 0.8", {"authority": 0.8}),
        ("tube 0.05 m per step", {"margin_m": 0.05}),
        ("slack 1e6, authority 0.8", {"fallback_slack_weight": 1e6, "authority": 0.8}),
        ("slack 1e6, tube 0.05 m per step", {"fallback_slack_weight": 1e6, "margin_m": 0.05}),
        ("slack 1e6, authority 0.8, tube 0.05 m per step",
         {"fallback_slack_weight": 1e6, "authority": 0.8, "margin_m": 0.05})]),
    # the fallback grid's combinations on the course set (its policy) and the one-box sets (the
    # shipped PPO) together: the rule over the 700 missions decides the defaults
    "final": ("heavy fallback slacks with a reserve, on hard courses and one box", [
        ("the defaults", {}),
        ("slack 1e6, authority 0.8", {"fallback_slack_weight": 1e6, "authority": 0.8}),
        ("slack 1e6, tube 0.05 m per step", {"fallback_slack_weight": 1e6, "margin_m": 0.05}),
        ("slack 1e6, authority 0.8, tube 0.05 m per step",
         {"fallback_slack_weight": 1e6, "authority": 0.8, "margin_m": 0.05})]),
}
#: The defaults a grid was flown with, pinned in its variants so that a rerun flies the same
#: filter after the defaults moved on ("the defaults" in a grid's labels are these): before the
#: tube and the heavy fallback slacks (tuning_final.md chose them), and before the guard too
#: for the first grid (VARIANTS) and the ramp grid (which pins the guard itself).
BEFORE_TUBE: dict = {"margin_m": 0.0, "fallback_slack_weight": None, "stall_refusals": 0}
BEFORE_GUARD: dict = {**BEFORE_TUBE, "guard_braking_fraction": 0.0, "handover_steps": 0}
for _name in ("ramp", "guard", "coupling", "courses", "fallback", "final"):
    _title, _variants = GRIDS[_name]
    GRIDS[_name] = (_title, [(lab, {**BEFORE_TUBE, **opts}) for lab, opts in _variants])
#: the defaults tuning_final.md chose, pinned in the grids flown after it
AFTER_FINAL: dict = {"margin_m": 0.05, "fallback_slack_weight": 1e6, "intersample_margin": False,
                     "margin_cap_m": None, "stall_refusals": 0}
GRIDS["intersample"] = ("inter-sample margin, on hard courses and one box", [
    (lab, {**AFTER_FINAL, **opts}) for lab, opts in (
        ("the defaults (tube 0.05 m, slacks 1e6)", {}), ("the inter-sample margin", {"intersample_margin": True}))])
GRIDS["tube_cap"] = ("the tube's cap, on hard courses and one box", [
    (lab, {**AFTER_FINAL, **opts}) for lab, opts in (
        ("the defaults (tube 0.05 m, no cap)", {}), ("tube capped at 0.3 m", {"margin_cap_m": 0.3}),
        ("tube capped at 0.5 m", {"margin_cap_m": 0.5}))])
#: the defaults tuning_tube_cap.md left, pinned in the grids flown after it
AFTER_CAP: dict = {**AFTER_FINAL, "handover_steps": 5, "guard_braking_fraction": 0.5, "stall_refusals": 0,
                   "stall_takeover_steps": 100, "stall_speed_m_s": None, "stall_closing_m_s": None,
                   "stall_handback_steps": 0, "stall_in_hold": True, "stall_hold_handback_steps": 0}
GRIDS["stall"] = ("stall rule, on hard courses, one box and paper-like missions", [
    (lab, {**AFTER_CAP, **opts}) for lab, opts in (
        ("the defaults (no stall rule)", {}),
        *((f"stall rule after {k} refusals", {"stall_refusals": k}) for k in (5, 8, 12)))])
#: the defaults tuning_stall.md chose, pinned in the grids flown after it
AFTER_STALL: dict = {**AFTER_CAP, "stall_refusals": 8}
GRIDS["stall_speed"] = ("stall rule at low speed only, on hard courses, one box and paper-like missions", [
    (lab, {**AFTER_STALL, **opts}) for lab, opts in (
        ("the defaults (the stall rule after 8 refusals at any speed)", {}),
        ("the stall rule after 8 refusals below 1.0 m/s", {"stall_speed_m_s": 1.0}))])
GRIDS["stall_closing"] = ("stall rule while not closing on the waypoint, and a shorter takeover, on hard "
                          "courses, one box and paper-like missions", [
    (lab, {**AFTER_STALL, **opts}) for lab, opts in (
        ("the defaults (the stall rule after 8 refusals, a 100-step takeover)", {}),
        ("the stall rule after 8 refusals closing below 0.5 m/s", {"stall_closing_m_s": 0.5}),
        ("the stall rule with a 30-step takeover", {"stall_takeover_steps": 30}))])
GRIDS["stall_handback"] = ("stall rule's takeover handed back once the policy's proposals pass, on hard "
                           "courses, one box and paper-like missions", [
    (lab, {**AFTER_STALL, **opts}) for lab, opts in (
        ("the defaults (the takeover for 100 steps or until the waypoint changes)", {}),
        ("the takeover handed back after 5 proposals in a row the filter would pass",
         {"stall_handback_steps": 5}))])
GRIDS["stall_hold"] = ("stall rule off once the last waypoint is reached, on hard courses, one box and "
                       "paper-like missions", [
    (lab, {**AFTER_STALL, **opts}) for lab, opts in (
        ("the stall rule off once the last waypoint is reached", {"stall_in_hold": False}),)])
GRIDS["stall_hold_handback"] = ("stall rule's takeover handed back in the hold once the policy's proposals "
                                "pass, on hard courses, one box and paper-like missions", [
    (lab, {**AFTER_STALL, **opts}) for lab, opts in (
        (f"the takeover handed back in the hold after {k} proposals in a row the filter would pass",
         {"stall_hold_handback_steps": k}) for k in (5, 10))])
#: the defaults tuning_stall_hold_handback.md chose, pinned in the grids flown after it
AFTER_HOLD: dict = {**AFTER_STALL, "stall_hold_handback_steps": 5, "stall_handback_clear": False}
GRIDS["stall_clear"] = ("stall rule's takeover handed back once no obstacle is active, on hard courses, "
                        "one box and paper-like missions", [
    (lab, {**AFTER_HOLD, **opts}) for lab, opts in (
        ("the defaults (the takeover handed back in the hold after 5 passing proposals)", {}),
        ("the takeover handed back once no obstacle is active", {"stall_handback_clear": True}))])
#: grids whose default (``AFTER_STALL``) is not flown again: its rows and rule key are read from that
#: grid's file (tuning_stall_closing.md and tuning_stall_handback.md repeat them to the digit)
DEFAULT_IN: dict[str, str] = {"stall_hold": "stall_closing", "stall_hold_handback": "stall_closing"}
#: grids flown on another grid's sets, whose PPO and MPC rows are in that grid's file
BASELINES_IN: dict[str, str] = {"stall_speed": "stall", "stall_closing": "stall", "stall_handback": "stall",
                                "stall_hold": "stall", "stall_hold_handback": "stall", "stall_clear": "stall"}
#: a grid's (sets, PPO runs folder) when not the one-box sets and ``--ppo``; a set's third item,
#: a runs folder, flies that folder's chosen run on it instead
COURSE_POLICY = "results/courses/ppo_rl4"
#: the course set with the course policy and the one-box sets with the shipped PPO (700 missions)
COURSES_AND_ONE_BOX = (((COURSES, "hard courses (200)", COURSE_POLICY), *ONE_BOX_SETS), "results/ppo")
GRID_SETS: dict[str, tuple[tuple[tuple[str, ...], ...], str]] = {
    "courses": (((COURSES, "hard courses (200)"),), COURSE_POLICY),
    "fallback": (((COURSES, "hard courses (200)"),), COURSE_POLICY),
    "final": COURSES_AND_ONE_BOX, "intersample": COURSES_AND_ONE_BOX, "tube_cap": COURSES_AND_ONE_BOX,
    "stall": ((*COURSES_AND_ONE_BOX[0], (PAPER_LIKE, "paper-like set (400)")), "results/ppo"),
}
for _name in ("stall_speed", "stall_closing", "stall_handback", "stall_hold", "stall_hold_handback", "stall_clear"):
    GRID_SETS[_name] = GRID_SETS["stall"]
#: (label, FilterConfig items) of the grid
VARIANTS: list[tuple[str, dict]] = [
    (f"margin {m} m, fallback {f}, every obstacle at every step",
     {"margin_m": m, "fallback": f, "activation_radius_m": 1000.0})
    for m in (0.0, 0.02, 0.05) for f in ("mpc", "nearest")
] + [(f"margin {m} m, fallback {f}, the MPC's activation",
      {"margin_m": m, "fallback": f, "activation_radius_m": None})
     for m, f in ((0.0, "mpc"), (0.0, "backup"), (0.05, "nearest"))]
VARIANTS = [(lab, {**BEFORE_GUARD, **opts}) for lab, opts in VARIANTS]  # flown before the guard


def spec_of(run: str, options: dict) -> str:
    """``filtered[key=value,...]:<run>`` for the options (null written as YAML's null)."""
    items = ",".join(f"{k}={'null' if v is None else v}" for k, v in options.items())
    return f"filtered[{items}]:{run}"


def summary(label: str, eps: list[Episode], filtered: bool, compute: bool = True) -> str:
    m = [e.metrics for e in eps]
    est = {}
    for name, fn in (("success", lambda x: 100.0 * success(x)), ("collided", lambda x: 100.0 * bool(x["collision"]))):
        e, lo, hi = bootstrap_ci(np.array([fn(x) for x in m]), "mean")
        est[name] = f"{e:.1f} [{lo:.1f}, {hi:.1f}]"
    steps = sum(x["steps"] for x in m)
    if filtered:
        changed = f"{100.0 * sum(x['filter_intervention_steps'] for x in m) / steps:.2f}"
        infeasible = f"{1000.0 * sum(x['filter_infeasible_steps'] for x in m) / steps:.1f}"
    else:
        changed = infeasible = "-"
    row = f"| {label} | {len(m)} | {est['success']} | {est['collided']} | {changed} | {infeasible} |"
    if not compute:
        return row
    return row + f" {float(np.median([x['compute_median_ms'] for x in m])):.3f} |"


def score(eps: list[Episode]) -> tuple[int, int, int]:
    """The rule's key (lower is better): collided missions, failed missions, changed steps."""
    m = [e.metrics for e in eps]
    return (sum(bool(x["collision"]) for x in m), sum(not success(x) for x in m),
            sum(x["filter_intervention_steps"] for x in m))


def fly_grid(sets: tuple[tuple[str, ...], ...], run: str, seed: int, variants: list[tuple[str, dict]],
             workers: int, compute: bool, baselines: bool = True
             ) -> tuple[list[str], list[tuple[tuple[int, int, int], str, dict]]]:
    """PPO alone, the predictive MPC alone (unless not ``baselines``) and PPO under each filter
    variant on every (scenario file, name) of ``sets`` (a row label names the set when there are
    several; a third item names the PPO run of that set instead of ``run``): the table's rows,
    and each variant's (rule key over all its missions, label, options)."""
    named = len(sets) > 1
    rows = []
    for agent in ("ppo", "mpc") if baselines else ():
        for path, set_name, *own in sets:
            if agent == "ppo":
                label, spec, mpc = f"PPO ({own[0] if own else f'seed {seed}'}) alone", own[0] if own else run, {}
            else:
                label, spec, mpc = "predictive MPC alone", "mpc", {"avoidance": "predictive"}
            eps = evaluate(path, spec, progress=False, workers=workers, mpc_overrides=mpc)
            rows.append(summary(f"{label}, {set_name}" if named else label, eps, False, compute))
            print(rows[-1], flush=True)
    scored = []
    for label, options in variants:
        both: list[Episode] = []
        for path, set_name, *own in sets:
            eps = evaluate(path, spec_of(own[0] if own else run, options), progress=False, workers=workers)
            row = f"PPO under the filter: {label}"
            rows.append(summary(f"{row}, {set_name}" if named else row, eps, True, compute))
            print(rows[-1], flush=True)
            both += eps
        scored.append((score(both), label, options))
    return rows, scored


def chosen(scored: list[tuple[tuple[int, int, int], str, dict]]) -> tuple[tuple, str]:
    """The rule's pick (lowest key) and whether ``FilterConfig``'s defaults hold its options."""
    from agents.safety_filter import FilterConfig

    best = min(scored, key=lambda t: t[0])
    default = FilterConfig()
    is_default = all(getattr(default, k) == v for k, v in best[2].items())
    return best, "the filter defaults to it" if is_default else "NOT the default of FilterConfig"


def _sets_word(n: int) -> str:
    return "the set" if n == 1 else ("both sets" if n == 2 else f"all {n} sets")


def _default_rows(path: Path) -> tuple[list[str], tuple[int, int, int], str]:
    """A grid file's rows of "the defaults" (per set), their rule key and label (``DEFAULT_IN``)."""
    if not path.is_file():
        raise SystemExit(f"{path} is missing: fly its grid first (it holds the defaults' rows)")
    lines = path.read_text().splitlines()
    rows = [ln for ln in lines if ln.startswith("| PPO under the filter: the defaults")]
    keys = [ln for ln in lines if ln.startswith("| the defaults")]
    if not rows or len(keys) != 1:
        raise SystemExit(f"{path} holds no rows of the defaults")
    cells = [c.strip() for c in keys[0].strip("|").split("|")]
    return rows, (int(cells[1]), int(cells[2]), int(cells[3])), cells[0]


def later_grid(name: str, out: Path, run: str, seed: int, workers: int) -> int:
    """A later grid on the tuning set and the stress set (module docstring): ``tuning_<name>.md``."""
    from wpmpc_gym.files import write_atomic

    from .compare import chosen_seed

    title, variants = GRIDS[name]
    sets = GRID_SETS[name][0] if name in GRID_SETS else ONE_BOX_SETS
    # a set's own runs folder: its chosen run
    sets = tuple((p, lab, *[f"{f}/seed{chosen_seed(Path(f))}" for f in own]) for p, lab, *own in sets)
    # a grid on another grid's sets and agents leaves their rows alone there (BASELINES_IN)
    rows, scored = fly_grid(sets, run, seed, variants, workers, compute=False,
                            baselines=name not in BASELINES_IN)
    if name in DEFAULT_IN:  # the default's rows and key from the grid that flew it
        rows_d, key_d, label_d = _default_rows(out / f"tuning_{DEFAULT_IN[name]}.md")
        rows, scored = rows_d + rows, [(key_d, label_d, dict(AFTER_STALL)), *scored]
    best, default_note = chosen(scored)
    n_missions = sum(len(scenario_set(path).scenarios) for path, *_ in sets)
    if sets == ONE_BOX_SETS:
        where = (f"`{TUNE}` (300 missions, seeds 930000-930149) and `{STRESS}` (200 missions: delay 1 and "
                 "2 steps, sensor noise, mass x1.25, push 0.5 N; seeds 930200-930239)")
    else:
        where = " and ".join(f"`{path}` ({label}; the policy `{own[0] if own else run}`)"
                             for path, label, *own in sets)
    lines = [f"# The safety filter's {title}, on its tuning sets", "",
             f"Produced by `python -m experiments.studies.safety_filter --grid {name}` (see its docstring): "
             f"{where}. Columns as in "
             "`tuning.md`, without its compute column (compute is measured alone on the machine, by "
             "`benchmarks/safety_filter.py`).", "",
             *([f"PPO and the predictive MPC alone on these sets: `tuning_{BASELINES_IN[name]}.md`.", ""]
               if name in BASELINES_IN else []),
             *([f"The defaults' rows are read from `tuning_{DEFAULT_IN[name]}.md` (not flown again).", ""]
               if name in DEFAULT_IN else []),
             "| agent | missions | success [%] | collided [%] | steps changed [%] | no certified plan / 1,000 "
             "|", "|---|---|---|---|---|---|", *rows, "",
             f"Chosen by the rule over {_sets_word(len(sets))} (fewest collided, "
             "then most successful missions, then "
             f"fewest changed steps): **{best[1]}** ({best[0][0]} collided, {best[0][1]} failed, "
             f"{best[0][2]} changed steps of {n_missions} missions); {default_note} (`agents/safety_filter.py`).", "",
             "| variant | collided | failed | changed steps |", "|---|---|---|---|",
             *[f"| {lab} | {k[0]} | {k[1]} | {k[2]} |" for k, lab, _ in scored], ""]
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / f"tuning_{name}.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


def training(out: Path, workers: int) -> int:
    """``training.md`` and ``training.png`` from the two runs (module docstring)."""
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import yaml

    runs = {"filter in the loop": out / "ppo_filtered" / "seed0",
            "without the filter": out / "ppo_unfiltered" / "seed0"}
    rows, fig = [], plt.figure(figsize=(7, 4))
    ax = fig.add_subplot(111)
    for label, run in runs.items():
        meta = yaml.safe_load((run / "run.yaml").read_text())
        prog = list(csv.DictReader(open(run / "progress.csv")))
        steps = [int(r["env_steps"]) for r in prog]
        succ = [100.0 * float(r["success"]) for r in prog]
        ax.plot(steps, succ, marker="o", label=label)
        eps = meta.get("training_episodes", 0)
        col = meta.get("training_episodes_collided", 0)
        flt = meta.get("safety_filter") or {}
        alone = evaluate("configs/scenarios/random_heldout.yaml", str(run), progress=False, workers=workers)
        under = evaluate("configs/scenarios/random_heldout.yaml", f"filtered:{run}", progress=False, workers=workers)

        def rate(eps_: list[Episode], key: str) -> str:
            vals = [100.0 * (success(e.metrics) if key == "success" else bool(e.metrics["collision"])) for e in eps_]
            return f"{np.mean(vals):.0f}"

        changed = (f"{100.0 * flt['interventions'] / max(flt['steps'], 1):.2f}" if flt else "-")
        rows.append(f"| {label} | {meta['env_steps']:,} | {float(meta['wall_time_s']) / 60.0:.1f} | {eps:,} | "
                    f"{100.0 * col / max(eps, 1):.2f} | {changed} | "
                    + " | ".join(f"{100.0 * float(r['success']):.1f}" for r in prog[1:4])
                    + f" | {rate(alone, 'success')} / {rate(alone, 'collided')} | "
                    f"{rate(under, 'success')} / {rate(under, 'collided')} |")
    ax.set_xlabel("env steps")
    ax.set_ylabel("validation success [%]")
    ax.set_title("PPO seed 0: the safety filter in the training loop")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "training.png", dpi=110)
    from wpmpc_gym.files import write_atomic

    lines = ["# Training with the safety filter in the loop", "",
             "Produced by `python -m experiments.studies.safety_filter --training` (see its docstring) from "
             "`ppo_filtered/seed0` (`configs/ppo/ppo_filtered.yaml`: `configs/ppo/ppo.yaml` with "
             "`wpmpc.safety_filter: {}`) and `ppo_unfiltered/seed0` (`configs/ppo/ppo.yaml`, the same seed "
             "and env steps). Training collisions: training episodes that ended inside an obstacle "
             "(training ends an episode at a collision). Validation: the policy alone on the 256 "
             "validation missions, after the first, second and third million env steps. Held out: "
             "the final (chosen) policy on `random_heldout` (100 missions), success / collided in %, "
             "alone and under the filter.", "",
             "| run | env steps | wall [min] | training episodes | collided [%] | steps changed [%] | "
             "validation 1 M | 2 M | 3 M | held out alone | held out under the filter |",
             "|---|---|---|---|---|---|---|---|---|---|---|", *rows, "",
             "![validation success against env steps](training.png)", ""]
    write_atomic(out / "training.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", default="results/safety_filter")
    ap.add_argument("--ppo", default="results/ppo", help="folder of the PPO runs (CHOSEN names the seed)")
    ap.add_argument("--training", action="store_true", help="the training comparison (module docstring)")
    ap.add_argument("--grid", choices=sorted(GRIDS), help="a later grid (module docstring)")
    args = ap.parse_args(argv)
    if args.training:
        return training(Path(args.out), args.workers)
    from .compare import chosen_seed

    ppo = GRID_SETS[args.grid][1] if args.grid in GRID_SETS else args.ppo
    seed = chosen_seed(Path(ppo))
    if seed is None:
        ap.error(f"{ppo} has no CHOSEN run")
    run = str(Path(ppo) / f"seed{seed}")
    if args.grid:
        return later_grid(args.grid, Path(args.out), run, seed, args.workers)
    rows, scored = fly_grid(((TUNE, "tuning set"),), run, seed, VARIANTS, args.workers, compute=True)
    best, default_note = chosen(scored)
    lines = ["# The safety filter's parameters, on its tuning set", "",
             f"Produced by `python -m experiments.studies.safety_filter` (see its docstring): `{TUNE}`, "
             "300 missions (150 random, 150 paper-like with |f_d| up to 0.7 N, seeds 930000-930149). "
             "Cells: estimate [95 % bootstrap interval over missions]; changed steps over all steps; "
             "steps with no certified plan per 1,000 steps; compute: median over missions of the "
             "median predict() time per step (2-core machine, one worker per core).", "",
             "| agent | missions | success [%] | collided [%] | steps changed [%] | no certified plan / 1,000 "
             "| compute / step [ms] |", "|---|---|---|---|---|---|---|", *rows, "",
             f"Chosen by the rule (fewest collided, then most successful missions, then fewest changed "
             f"steps): **{best[1]}** ({best[0][0]} collided, {best[0][1]} failed, {best[0][2]} changed "
             f"steps); {default_note} (`agents/safety_filter.py`).", ""]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from wpmpc_gym.files import write_atomic

    write_atomic(out / "tuning.md", "\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
