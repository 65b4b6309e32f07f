"""Courses (WaypointQuadCourse-v0): tiers, shapes, placement rules and the flyability
certificate, checked against plain distance computations."""

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from wpmpc_gym.config import ConfigError, env_config
from wpmpc_gym.courses import (
    CERTIFIED_CLEARANCE_M,
    MAX_FACES,
    SHAPES,
    TIERS,
    certified_path,
    certify,
    sample_course,
    sample_shape,
)
from wpmpc_gym.obstacle import Box, Hull, Polytope, parse_obstacle

CFG = env_config(max_obstacles=16)


def _course(tier, seed):
    c = sample_course(np.random.default_rng(seed), CFG, tier)
    return np.array(c["waypoints_m"]), [parse_obstacle(o) for o in c["obstacles"]], c


@pytest.mark.parametrize("tier", list(TIERS))
def test_every_course_of_a_tier_keeps_its_rules_and_is_certified(tier):
    (k_lo, k_hi), _ = TIERS[tier]
    counts, classes = [], set()
    lo, hi = np.array(CFG.position_min_m), np.array(CFG.position_max_m)
    for seed in range(25):
        w, shapes, c = _course(tier, seed)
        counts.append(len(shapes))
        assert k_lo <= len(shapes) <= k_hi
        assert 3 <= len(w) <= 5
        for s in shapes:
            classes.add(type(s))
            assert s.n_faces <= MAX_FACES
            assert np.all(s.vertices >= lo) and np.all(s.vertices <= hi)
            assert min(s.distance(p) for p in w) >= CFG.detection_radius_m + 0.5 - 1e-9
        assert certify(w, shapes)
        assert c == sample_course(np.random.default_rng(seed), CFG, tier)  # a seed is a course
    assert classes == {Box, Hull, Polytope}  # boxes, hulls, turned boxes and prisms (planes)
    assert len(set(counts)) > 1 or k_lo == k_hi


@pytest.mark.parametrize("tier", list(TIERS))
def test_the_certified_path_keeps_its_clearance_everywhere(tier):
    for seed in (0, 1):
        w, shapes, _ = _course(tier, seed)
        path = certified_path(w, shapes)
        assert path is not None
        # it passes through the waypoints in order
        idx = [int(np.flatnonzero(np.all(path == p, axis=1))[0]) for p in w]
        assert idx == sorted(idx) and idx[0] == 0 and idx[-1] == len(path) - 1
        steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
        assert steps.max() <= 0.4 * np.sqrt(3) + 1e-9  # neighbouring voxels (or a waypoint in one)
        dense = np.concatenate([np.linspace(path[i], path[i + 1], 8) for i in range(len(path) - 1)])
        clearance = min(min(s.distance(p) for s in shapes) for p in dense)
        assert clearance >= CERTIFIED_CLEARANCE_M - 1e-9


def test_a_wall_across_the_route_is_not_certified():
    w = np.array([[10.0, 10.0, 10.0], [20.0, 10.0, 10.0], [20.0, 20.0, 10.0]])
    wall = Box([14.5, 0.0, 0.0], [15.5, 20.0, 20.0])  # spans the whole search tube of the first leg
    assert not certify(w, [wall]) and certified_path(w, [wall]) is None
    gap = Box([14.5, 0.0, 0.0], [15.5, 8.5, 20.0])  # leaves a gap beside the leg
    assert certify(w, [gap])
    assert not certify(w, [gap, Box([14.5, 8.4, 0.0], [15.5, 20.0, 20.0])])  # closed again


@pytest.mark.parametrize("kind", SHAPES)
def test_each_shape_is_a_closed_polytope_around_its_centre(kind):
    rng = np.random.default_rng(5)
    for _ in range(20):
        centre, half = rng.uniform(5, 10, 3), rng.uniform(0.3, 1.0, 3)
        s = sample_shape(rng, kind, centre, half)
        assert 4 <= s.n_faces <= MAX_FACES
        assert s.contains(centre) or kind == "hull"
        assert np.all(np.abs(s.vertices - centre) <= np.linalg.norm(half) + 1e-9)
    with pytest.raises(ConfigError, match="unknown course shape"):
        sample_shape(rng, "sphere", np.zeros(3), np.ones(3))


def test_the_course_env_flies_from_gym_make():
    env = gym.make("WaypointQuadCourse-v0", difficulty="hard")
    obs, _ = env.reset(seed=4)
    u = env.unwrapped
    assert u.config.course_difficulty == "hard" and u.config.terminate_on_collision
    assert 8 <= len(u.mission.obstacles) <= 16 and env.observation_space.contains(obs)
    for _ in range(5):
        obs, r, term, trunc, info = env.step(np.array([0.0, 0.0, 9.81], dtype=np.float32))
    assert 0 <= info["nearest_obstacle"] < len(u.mission.obstacles)
    obs, _ = env.reset(seed=4, options={"course_difficulty": "easy"})
    assert 2 <= len(env.unwrapped.mission.obstacles) <= 3
    venv = gym.make_vec("WaypointQuadCourse-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        difficulty="medium")
    venv.reset(seed=[4, 5, 6])
    assert all(4 <= len(m.obstacles) <= 6 for m in venv.missions)
    single = gym.make("WaypointQuadCourse-v0", difficulty="medium")
    single.reset(seed=5)
    assert single.unwrapped.mission.waypoints.tolist() == venv.missions[1].waypoints.tolist()


def test_course_settings_are_checked():
    for bad, match in (({"difficulty": "brutal"}, "course_difficulty"),
                       ({"difficulty": "hard", "max_obstacles": 8}, "up to 16 obstacles"),
                       ({"difficulty": "easy", "max_obstacles": 3, "random_mission": True}, "excludes random_mission")):
        with pytest.raises(ConfigError, match=match):
            env_config(**bad)


def test_a_tier_curriculum_changes_the_courses_of_the_next_resets():
    """The trainer's curriculum over tiers: a stage's course_difficulty reaches the batch (the
    next resets draw that tier's obstacle count), the last stage returns to the env's own tier,
    and a stage with an unknown field or tier is refused at load."""
    from types import SimpleNamespace

    from experiments.training.callbacks import Curriculum
    from experiments.training.options import TrainingOptions
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    venv = WaypointQuadSB3VecEnv(8, config="paper", course_difficulty="hard", max_obstacles=16)
    cur = Curriculum([{"until_steps": 100, "course_difficulty": "easy"},
                      {"until_steps": 200, "course_difficulty": "medium"}],
                     venv.episode_fields())
    assert cur.final == {"course_difficulty": "hard"}
    cur.model = SimpleNamespace(get_env=lambda: venv)  # what the callback reads of the model
    for steps, lo, hi in ((0, 2, 3), (150, 4, 6), (250, 8, 16)):
        cur.num_timesteps = steps
        cur.update()
        venv.seed(steps)
        venv.reset()
        counts = [len(m.obstacles) for m in venv.missions()]
        assert all(lo <= c <= hi for c in counts), (steps, counts)
    with pytest.raises(ValueError, match="set_episode_fields takes"):
        venv.set_episode_fields(reference_speed=3.0)
    with pytest.raises(ConfigError, match="course_difficulty"):
        venv.set_episode_fields(course_difficulty="brutal")
    with pytest.raises(ConfigError, match=r"curriculum\[0\]"):
        TrainingOptions(curriculum=({"until_steps": 10, "difficulty": "easy"},)).validate()


def test_the_comparisons_course_section_reads_each_agents_episodes(tmp_path):
    """experiments.studies.courses.summary_section: one row per set, success / collided (%) of each
    agent's episodes.csv, '-' where a set was not flown; nothing when no agent was."""
    import csv
    import shutil
    from pathlib import Path

    from experiments.studies.courses import summary_section

    assert summary_section(tmp_path) == []
    src = Path("results/courses/velocity/hard/episodes.csv")
    (tmp_path / "velocity" / "hard").mkdir(parents=True)
    shutil.copy(src, tmp_path / "velocity" / "hard" / "episodes.csv")
    rows = list(csv.DictReader(src.open()))
    hit = sum(r["collision"] in ("yes", "True", "true", "1") for r in rows)
    ok = sum(r["collision"] not in ("yes", "True", "true", "1") and r["waypoints_reached"] == r["n_waypoints"]
             for r in rows)
    lines = summary_section(tmp_path)
    assert lines[4] == "| set | velocity tracker |"
    body = {line.split(" | ")[0][2:]: line.split(" | ")[1].rstrip(" |") for line in lines[6:-1]}
    assert body["hard course"] == f"{100 * ok / len(rows):.0f} / {100 * hit / len(rows):.0f}"
    assert body["easy course"] == "-"


def test_the_galleries_alone_fly_each_agents_first_failures_again_and_check_their_cause(tmp_path, monkeypatch):
    """``experiments.studies.courses --galleries``: the gallery of a set from the folders'
    episodes.csv (the first four failed missions flown again); a file whose failure the flight
    does not reproduce stops the command."""
    import csv
    import shutil
    from pathlib import Path

    from experiments.studies import courses

    velocity = next(a for a in courses.AGENTS if a[0] == "velocity")
    hard = next(s for s in courses.SETS if s[0] == "hard")
    monkeypatch.setattr(courses, "AGENTS", (velocity,))
    monkeypatch.setattr(courses, "SETS", (hard,))
    (tmp_path / "velocity" / "hard").mkdir(parents=True)
    src = Path("results/courses/velocity/hard/episodes.csv")
    dst = tmp_path / "velocity" / "hard" / "episodes.csv"
    shutil.copy(src, dst)
    assert courses.main(["--out", str(tmp_path), "--galleries"]) == 0
    assert (tmp_path / "gallery_hard.png").stat().st_size > 10_000
    rows = list(csv.DictReader(src.open()))
    first = next(i for i, r in enumerate(rows) if r["collision"] == "yes")
    rows[first]["obstacle_hit_kind"] = "sphere"  # a cause the flight will not reproduce
    with dst.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with pytest.raises(SystemExit, match="flown again"):
        courses.main(["--out", str(tmp_path), "--galleries"])


def test_the_course_table_checks_each_filtered_agent_against_its_parts(tmp_path):
    """experiments.studies.courses._filter_against_parts: per set, the filtered agent against
    the policy it wraps and the predictive MPC; the count of sets where each target holds."""
    from experiments.studies.courses import FILTER_PARTS, SETS, _filter_against_parts

    filt, policy = FILTER_PARTS[1]
    header = "mission,seed,waypoints_reached,n_waypoints,collision,position_box_violations\n"

    def write(folder: str, sub: str, ok: int, hit: int) -> None:  # 10 missions
        rows = [f"m,{i},{3 if i < ok else 2},3,{'yes' if i >= 10 - hit else 'no'},0" for i in range(10)]
        (tmp_path / folder / sub).mkdir(parents=True, exist_ok=True)
        (tmp_path / folder / sub / "episodes.csv").write_text(header + "\n".join(rows) + "\n")

    first, second = SETS[0][0], SETS[1][0]
    for folder, a, b in ((filt, (9, 0), (7, 1)), (policy, (9, 0), (9, 1)), ("mpc_predictive", (9, 1), (8, 1))):
        write(folder, first, *a)
        write(folder, second, *b)
    text = "\n".join(_filter_against_parts(tmp_path, {}))
    assert f"| {filt} | {SETS[0][2]} | 90 / 0 | 90 / 0 | 90 / 10 | yes | yes |" in text
    assert f"| {filt} | {SETS[1][2]} | 70 / 10 | 90 / 10 | 80 / 10 | yes | **no** |" in text
    assert f"| {filt} | **met on** | | | | 2 of 2 | 1 of 2 |" in text
    assert FILTER_PARTS[0][0] not in text  # no folders: no rows
    assert _filter_against_parts(tmp_path / "none", {}) == []
