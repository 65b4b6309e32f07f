"""The evaluation pipeline end to end on the one-scenario CI set (same code as the paper run)."""

import csv
import os
from pathlib import Path

import numpy as np
import pytest

from experiments.evaluation.evaluate import main
from experiments.evaluation.scenarios import load_scenarios
from wpmpc_gym.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def test_paper_grid_expands_to_every_cell():
    base, scenarios, _ = load_scenarios(ROOT / "configs/scenarios/paper.yaml")
    assert base.name == "paper.yaml" and len(scenarios) == 2 * 3 * 5 * 3 * 2
    names = {s.name for s in scenarios}
    assert len(names) == len(scenarios)


def test_outcome_table_matches_measurements_against_the_stated_claims():
    """A cell matches when the measured outcome equals the paper's statement; a mismatch carries a
    measured cause. Synthetic episodes: trajectory 1, beta = 0.1 (paper: avoids at 3, collides at 4)."""
    from types import SimpleNamespace

    from experiments.evaluation.scenarios import Scenario
    from experiments.studies.outcome import outcome_markdown

    def episode(speed, collided):
        m = {"collision": collided, "max_penetration_m": 0.01 if collided else 0.0,
             "time_inside_s": 0.1 if collided else 0.0, "min_clearance_m": 0.0 if collided else 0.4,
             "entry_reason": "beyond_beta", "entry_clearance_m": 0.2, "entry_speed_m_s": 2.0}
        sc = Scenario({"trajectory": "traj1", "speed": speed, "avoidance": "beta=0.1",
                       "disturbance": "none"})
        return SimpleNamespace(scenario=sc, metrics=m, config=SimpleNamespace(control_period_s=0.1))

    table = outcome_markdown([episode("3.0", True), episode("4.0", True), episode("5.0", False)])
    rows = [r for r in table.splitlines() if r.startswith("| paper gains")]
    assert "1 of 3 cells match" in table
    assert "| avoids | collides (10.0 mm deep, 0.10 s) | **no** | entered during a step that began 0.20 m" in rows[0]
    assert "| collides | collides (10.0 mm deep, 0.10 s) | yes |" in rows[1]
    assert "| collides | avoids | **no** | never entered: min clearance 0.40 m |" in rows[2]


def test_bad_scenario_file(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("axes: {a: [{label: x, envv: {}}]}\n")
    with pytest.raises(ConfigError, match="only env/vehicle/mpc"):
        load_scenarios(p)


DETERMINISTIC = ("episodes.csv", "summary.md", "outcome.md", "figure2_traj1_none_paper_gains.png")


@pytest.mark.slow
def test_ci_scenario_runs_end_to_end_and_reproduces_the_committed_files(tmp_path):
    assert main(["--scenarios", str(ROOT / "configs/scenarios/ci.yaml"), "--out", str(tmp_path),
                 "--quiet"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "episodes.csv")))
    assert len(rows) == 1 and rows[0]["waypoints_reached"] == "4"
    assert "compute_median_ms" not in rows[0]  # machine-dependent: kept out of the CSV
    times = list(csv.DictReader(open(tmp_path / "timings.csv")))
    assert float(times[0]["compute_median_ms"]) > 0
    assert "paper states" in (tmp_path / "outcome.md").read_text()
    # a rerun of the committed command gives the committed bytes (git status stays clean)
    for name in DETERMINISTIC:
        assert (tmp_path / name).read_bytes() == (ROOT / "results/ci" / name).read_bytes(), name


def test_cli_mistakes_print_one_line_and_exit_2(tmp_path, capsys):
    for argv, what in ((["--scenarios", str(tmp_path / "missing.yaml")], "does not exist"),
                       (["--scenarios", str(ROOT / "configs/scenarios/ci.yaml"), "--agent",
                         "nonsense"], "unknown agent 'nonsense'")):
        with pytest.raises(SystemExit) as exc:
            main(argv + ["--out", str(tmp_path), "--quiet"])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert what in err and "Traceback" not in err


def test_first_sight_stopping_distance():
    from experiments.evaluation.metrics import first_sight
    from wpmpc_gym.mission import Mission
    from wpmpc_gym.obstacle import Polytope

    m = Mission(np.zeros((2, 3)), 3.0, 0.5, Polytope.box([10, 0, 0], [11, 1, 1]), np.zeros(3))
    path = np.array([[8.0, 0.5, 0.5], [9.0, 0.5, 0.5]])
    vel = np.array([[2.0, 0, 0], [1.5, 0, 0]])
    # face 3 is the -x face (exterior x <= 10); first active at step 1
    s = first_sight(path, vel, [-1, 3], m, np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]), 1.0, 9.81)
    assert s["sight_gap_m"] == pytest.approx(1.0)
    assert s["sight_approach_m_s"] == pytest.approx(1.5)
    assert s["sight_stopping_m"] == pytest.approx(1.5 ** 2 / 2)  # 1 m/s^2 along -x
    top = first_sight(np.array([[10.5, 0.5, 2.0]]), np.array([[0, 0, -3.0]]), [2], m,
                      np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]), 1.0, 9.81)
    assert top["sight_stopping_m"] == pytest.approx(9.0 / (2 * (20 - 9.81)))  # +z face


@pytest.mark.slow
def test_any_object_with_predict_can_be_evaluated(tmp_path):
    main(["--scenarios", str(ROOT / "configs/scenarios/ci.yaml"), "--out", str(tmp_path),
          "--agent", "agents.baselines:make_velocity_agent", "--no-figures"])
    rows = list(csv.DictReader(open(tmp_path / "episodes.csv")))
    assert rows[0]["waypoints_reached"] == "4"
    assert rows[0]["qp_fallback_steps"] == "nan"  # not an MPC: no solver counters


def test_paper_cubes_follow_the_placement_rule():
    """configs/README.md: a face plane separates each cube from every straight leg, and the
    no-avoidance flight (paper gains) passes through it."""
    from experiments.studies.cube_placement import CORNERS, fly_without_obstacle, separating_faces
    from wpmpc_gym.obstacle import Polytope

    base, _, raw = load_scenarios(ROOT / "configs/scenarios/paper.yaml")
    for item in raw["axes"]["trajectory"]:
        env = item["env"]
        w = np.array(env["waypoints_m"], dtype=float)
        assert None not in separating_faces(Polytope.from_spec(env["obstacle"]), w)
        corner, axis, sign = CORNERS[item["label"]]
        r = fly_without_obstacle(env["waypoints_m"], 3.0, env["obstacle"], corner, axis, sign, str(base))
        assert r["enters_cube"] and r["excursion_m"] > 0.3


def test_seed_ranges_make_held_out_sets(tmp_path):
    base, scenarios, _ = load_scenarios(ROOT / "configs/scenarios/random_heldout.yaml")
    assert len(scenarios) == 100 and scenarios[0].seed == 100000 and scenarios[-1].seed == 100099
    assert scenarios[3].labels["seed"] == "100003"
    p = tmp_path / "s.yaml"
    p.write_text("seeds: [1, 2, 3]\naxes: {a: [{label: x, env: {random_mission: true}}]}\n")
    _, sc, _ = load_scenarios(p)
    assert [s.seed for s in sc] == [1, 2, 3]
    p.write_text("seeds: {start: 1}\naxes: {a: [{label: x}]}\n")
    with pytest.raises(ConfigError, match="seeds"):
        load_scenarios(p)


AGENT_MODULE = '''
import numpy as np

class Hover:
    """A test-defined agent: hover thrust, whatever the observation (agents.protocol.Agent)."""
    def __init__(self, env):
        self.resets = 0
    def reset(self):
        self.resets += 1
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        a = np.tile([0.0, 0.0, 9.81], (obs.shape[0], 1)) if obs.ndim == 2 else np.array([0.0, 0.0, 9.81])
        return a, None
    def diagnostics(self, i=0):
        return {"hover_agent_resets": self.resets}

def make(env):
    return Hover(env)
'''


def test_an_agent_defined_outside_the_package_flies_through_the_cli_by_module_and_by_entry_point(
        tmp_path, monkeypatch):
    from importlib.metadata import EntryPoint

    import experiments.evaluation.agent_spec as runner
    from agents.protocol import Agent

    (tmp_path / "outside_agents.py").write_text(AGENT_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    import outside_agents

    assert isinstance(outside_agents.Hover(None), Agent)  # the Protocol, checked at runtime
    ci = str(ROOT / "configs/scenarios/ci.yaml")
    assert main(["--scenarios", ci, "--agent", "outside_agents:make", "--out", str(tmp_path / "a"),
                 "--no-figures", "--quiet"]) == 0
    ep = EntryPoint(name="hover-test", value="outside_agents:make", group=runner.ENTRY_POINT_GROUP)
    monkeypatch.setattr("importlib.metadata.entry_points",
                        lambda group=None: [ep] if group == runner.ENTRY_POINT_GROUP else [])
    assert runner.named_agent("hover-test") == "outside_agents:make"
    assert main(["--scenarios", ci, "--agent", "hover-test", "--out", str(tmp_path / "b"),
                 "--no-figures", "--quiet"]) == 0
    for d in ("a", "b"):
        text = (tmp_path / d / "episodes.csv").read_text()
        assert "hover_agent_resets" in text.splitlines()[0]  # the agent's diagnostics, merged as named


def test_compare_reuses_cached_episodes_only_when_their_fingerprint_matches(tmp_path, capsys):
    import json
    import pickle

    from experiments.studies import compare

    compare.PROGRESS["on"] = False
    ci = str(ROOT / "configs/scenarios/ci.yaml")
    first = compare.run_agent("v", "velocity", {}, ci, tmp_path, 1)
    csv_first = (tmp_path / "episodes.csv").read_text()
    again = compare.run_agent("v", "velocity", {}, ci, tmp_path, 1, reuse=True)
    assert "(reused)" in capsys.readouterr().out and len(again) == len(first)
    assert (tmp_path / "episodes.csv").read_text() == csv_first  # rebuilt from data, the same files
    for a, b in zip(first, again):
        assert a.metrics.keys() == b.metrics.keys()
        np.testing.assert_array_equal(a.path, b.path)
        np.testing.assert_array_equal(a.mission.waypoints, b.mission.waypoints)
    jf = tmp_path / "episodes.json"
    good = jf.read_text()
    meta = json.loads(good)
    for bad, why in [({**meta, "fingerprint": "something else produced these"}, "stale"),
                     ({**meta, "count": 0, "episodes": []}, "holds 0 episodes for a set of 1")]:
        jf.write_text(json.dumps(bad))
        compare.run_agent("v", "velocity", {}, ci, tmp_path, 1, reuse=True)
        assert why in capsys.readouterr().out
    jf.write_text(good[: len(good) // 2])  # truncated
    compare.run_agent("v", "velocity", {}, ci, tmp_path, 1, reuse=True)
    assert "cannot be read" in capsys.readouterr().out
    np.savez(tmp_path / "episodes.npz", path_0=np.zeros((2, 3)), inside_0=np.zeros(1, bool))  # swapped arrays
    compare.run_agent("v", "velocity", {}, ci, tmp_path, 1, reuse=True)
    assert "episodes.npz is not the one episodes.json was written with" in capsys.readouterr().out
    # an old pickled cache carrying a code payload is never unpickled
    (tmp_path / "episodes.json").unlink()

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'ran'}",))

    (tmp_path / "episodes.pkl").write_bytes(pickle.dumps(Payload()))
    compare.run_agent("v", "velocity", {}, ci, tmp_path, 1, reuse=True)
    assert "never read" in capsys.readouterr().out and not (tmp_path / "ran").exists()


def test_the_seed_spread_counts_every_set_per_seed():
    """compare.seed_spread: success per seed on the three large sets, the paper's cells as a
    count and the adversarial family's collision rate, from the episodes it is given."""
    from types import SimpleNamespace

    from experiments.studies.compare import seed_spread

    def eps(n: int, ok: int, crashed: int = 0) -> list:
        m = [{"waypoints_reached": 4 if i < ok else 2, "n_waypoints": 4,
              "collision": ok <= i < ok + crashed} for i in range(n)]
        return [SimpleNamespace(metrics=x) for x in m]

    per_seed = {0: {"heldout": eps(20, 19, 1), "fresh": eps(20, 20), "paper_like": eps(20, 10),
                    "paper": eps(12, 11, 1), "adversarial": eps(20, 18, 2)},
                3: {"heldout": eps(20, 20), "fresh": eps(20, 18), "paper_like": eps(20, 20),
                    "paper": eps(12, 12), "adversarial": eps(20, 20)}}
    lines = seed_spread("PPO", per_seed)
    assert lines[0].count("|") == 8 and "paper cells flown" in lines[0]
    assert lines[2] == "| 0 | 95.0 | 100.0 | 50.0 | 2.5 | 11 of 12 | 10.0 |"
    assert lines[3] == "| 3 | 100.0 | 90.0 | 100.0 | 0.0 | 12 of 12 | 0.0 |"


def test_compare_videos_remove_an_earlier_runs_videos_that_this_run_does_not_write(tmp_path, monkeypatch):
    from experiments.studies import compare

    monkeypatch.setattr(compare, "most_different", lambda runs, k: [])
    v = tmp_path / "videos"
    v.mkdir()
    for name in ("mission_seed100020.mp4", "failures_ppo__seed_1.png", "notes.txt"):
        (v / name).write_bytes(b"x")
    assert compare.write_videos({}, {}, 4, tmp_path) == []
    assert sorted(p.name for p in v.iterdir()) == ["notes.txt"]


def test_compare_removes_agent_folders_an_earlier_run_wrote_and_this_one_did_not(tmp_path):
    """A seed that is no longer the chosen one leaves no summary behind; folders that are not
    the script's own (no episodes.json) are kept."""
    from experiments.studies.compare import remove_stale_agents

    for d in ("sac__seed_1__chosen_on_validation/random_heldout", "sac__seed_2__chosen_on_validation/random_heldout",
              "ppo_seed0/random_heldout"):
        (tmp_path / d).mkdir(parents=True)
        (tmp_path / d / "episodes.json").write_bytes(b"x")
    (tmp_path / "videos").mkdir()
    (tmp_path / "videos" / "mission_seed1.mp4").write_bytes(b"x")
    removed = remove_stale_agents(tmp_path, {"sac__seed_1__chosen_on_validation", "ppo_seed0"})
    assert [p.name for p in removed] == ["sac__seed_2__chosen_on_validation"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ppo_seed0", "sac__seed_1__chosen_on_validation", "videos"]


def test_the_hold_split_of_the_cross_track_error(tmp_path):
    """experiments.studies.hold: per mission the whole-episode RMS lies between the route's and the hold's
    (an RMS over the union of two step sets), the hold share is a fraction, and the table is written."""
    from experiments.studies.hold import WINDOWS_S, hold_metrics, main

    m = hold_metrics(str(ROOT / "configs/scenarios/ci.yaml"), "velocity", limit=1)
    assert min(m["route"], m["hold"]) - 1e-12 <= m["all"] <= max(m["route"], m["hold"]) + 1e-12
    assert 0.0 < m["hold share"] < 1.0 and all(np.isfinite(m[f"{a:g}-{b:g} s"]) for a, b in WINDOWS_S[:2])
    out = tmp_path / "hold.md"
    assert main(["--scenarios", str(ROOT / "configs/scenarios/ci.yaml"), "--agent", "velocity",
                 "--limit", "1", "--out", str(out)]) == 0
    row = out.read_text().splitlines()[-1]
    assert row.startswith("| velocity |") and float(row.split("|")[2]) == pytest.approx(m["all"], abs=0.005)


def test_a_learner_that_did_not_learn_the_task_stays_out_of_the_headline_tables(tmp_path):
    """compare.learned_the_task: the chosen run's best validation success against
    HEADLINE_MIN_VALIDATION, read from its run.yaml."""
    import yaml

    from experiments.studies import compare

    for name, best in (("good", compare.HEADLINE_MIN_VALIDATION), ("bad", compare.HEADLINE_MIN_VALIDATION - 0.01)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "run.yaml").write_text(yaml.safe_dump(
            {"best_validation_success": best, "best_at_steps": 1, "env_steps": 1, "wall_time_s": 1.0,
             "validation_seeds": {"start": 200000, "count": 256}}))
    assert compare.learned_the_task(tmp_path / "good") and not compare.learned_the_task(tmp_path / "bad")


def test_the_code_fingerprint_covers_the_sub_packages(tmp_path):
    """A change to a file of a sub-package (agents/mpc, experiments/studies) makes the cache's
    code fingerprint differ, as one to a top-level file does; the same tree gives the same one."""
    import shutil

    from experiments.evaluation.episode_cache import code_fingerprint

    for pkg in ("wpmpc_gym", "agents", "experiments"):
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__", "*.yaml"))
    base = code_fingerprint(tmp_path)
    assert code_fingerprint(tmp_path) == base
    for rel in ("agents/mpc/condensed.py", "experiments/studies/compare.py", "agents/safety_filter.py"):
        f = tmp_path / rel
        text = f.read_text()
        f.write_text(text + "\n# changed\n")
        assert code_fingerprint(tmp_path) != base, rel
        f.write_text(text)
    assert code_fingerprint(tmp_path) == base


def test_compare_only_flies_one_agent_and_keeps_every_other_row_of_the_table(tmp_path, monkeypatch):
    """``experiments.compare --only <folder>``: the agent named is flown (its row and its rows of
    the filter's section replaced), every other row and the seed-spread sections are the earlier
    file's, byte for byte, and the header names the agent re-flown."""
    import shutil

    from experiments.evaluation.report import read_episodes_csv
    from experiments.evaluation.runner import Episode
    from experiments.studies import compare

    label = compare.FILTERED_VELOCITY
    folder = compare.slug(label)
    shutil.copy(ROOT / "results/comparison.md", tmp_path / "comparison.md")
    flown = []

    def fake_run_agent(lab, spec, mpc, scenario_file, out, workers, reuse=False):
        flown.append(lab)
        m = read_episodes_csv(ROOT / "results/comparison" / folder / Path(scenario_file).stem / "episodes.csv")
        for x in m:  # a different outcome than the shipped run's: no intervention anywhere
            x["filter_intervention_steps"], x["filter_takeover_steps"] = 0, 0
            x["compute_median_ms"] = 0.1  # (timings.csv: not committed)
        return [Episode(None, x, np.zeros((1, 3)), np.zeros(0, bool), None) for x in m]

    monkeypatch.setattr(compare, "run_agent", fake_run_agent)
    compare.PROGRESS["on"] = False
    with pytest.raises(SystemExit, match="not a headline agent"):
        compare.main(["--only", "nobody", "--out", str(tmp_path / "comparison"), "--overwrite"])
    with pytest.raises(SystemExit, match="seed spread"):
        compare.main(["--only", "ppo__seed_3__chosen_on_validation", "--out", str(tmp_path / "comparison"),
                      "--overwrite"])
    # the other filtered agent, PPO (its label as the table writes it)
    ppo_filtered = next(r.split(" | ")[0][2:] for r in (ROOT / "results/comparison.md").read_text().splitlines()
                        if r.startswith("| PPO (seed ") and "under the safety filter" in r)
    # a kept row of the filter's section with other columns than the header this code writes
    # (an earlier file's): refused, that agent must be flown too
    shipped = (tmp_path / "comparison.md").read_text()
    lines = shipped.splitlines()
    at = lines.index(compare.FILTER_HEADING)
    lines = [r + " x |" if i > at and r.startswith(f"| {ppo_filtered} |") and r.count("|") ==
             compare.FILTER_HEADER.count("|") else r for i, r in enumerate(lines)]
    (tmp_path / "comparison.md").write_text("\n".join(lines))
    with pytest.raises(SystemExit, match="other columns"):
        compare.main(["--only", folder, "--out", str(tmp_path / "comparison"), "--overwrite"])
    (tmp_path / "comparison.md").write_text(shipped)
    flown.clear()
    assert compare.main(["--only", folder, "--only", compare.slug(ppo_filtered), "--out", str(tmp_path / "comparison"),
                         "--overwrite"]) == 0
    assert set(flown) == {label, ppo_filtered}
    old = (ROOT / "results/comparison.md").read_text().splitlines()
    new = (tmp_path / "comparison.md").read_text().splitlines()
    assert "re-flown by `python -m experiments.compare --only` (the others" in "\n".join(new) and label in new[4]
    others = [r for r in old if r.startswith("| ") and not r.startswith((f"| {label} |", f"| {ppo_filtered} |"))
              and not r.startswith("| agent | set |")]
    assert all(r in new for r in others)  # every other row, as it was
    ours = [r for r in new if r.startswith(f"| {label} | ")]
    # five set tables and five rows of the filter's section (0.00 % of the steps changed now)
    assert len(ours) == 10 and sum("| 0.00 | 0.00 | 0.0 |" in r for r in ours) == 5
    assert [r for r in old if r.startswith(f"| {label} |")] != ours
    spread = [i for i, r in enumerate(old) if r.endswith("across training seeds")]
    assert spread and all(old[i] in new for i in spread)
