"""Failure replay in the SB3 VecEnv: failed training missions come back; successes do not."""

import csv
from pathlib import Path

import numpy as np
import pytest
import yaml

from wpmpc_gym.config import ConfigError
from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "configs/paper.yaml")
HOVER = np.zeros((4, 3), dtype=np.float32)  # normalized action 0: the hover thrust


def _random_env(p: float, seed: int = 3, **kw) -> WaypointQuadSB3VecEnv:
    env = WaypointQuadSB3VecEnv(4, config=PAPER, random_mission=True, observation="rl",
                                normalize_actions=True, dtype="float32", time_limit_s=15.0,
                                replay_failures=p, **kw)
    env.seed(seed)
    env.reset()
    return env


def _run_until_all_reset(env: WaypointQuadSB3VecEnv, steps: int) -> list:
    """Hover for ``steps`` control steps; returns the episode configs each autoreset ended."""
    ended = []
    for _ in range(steps):
        before = list(env._b.episode_configs)
        _, _, done, _ = env.step(HOVER)
        ended += [before[i] for i in np.nonzero(done)[0]]
    return ended


def test_a_mission_that_timed_out_is_replayed():
    """Hovering at w(1) never reaches the last waypoint: every episode fails at the time limit,
    is recorded, and (replay probability 0.9) most next episodes are those same missions."""
    env = _random_env(0.9)
    ended = _run_until_all_reset(env, 150)  # one time limit (150 steps) for all four
    assert len(ended) == 4 and env.failures_seen == 4
    replayed = [c for c in env._b.episode_configs if any(c is e for e in ended)]
    assert len(replayed) == env.replays >= 1
    for c in replayed:  # the same mission, the start drawn again
        assert any(c.waypoints_m == e.waypoints_m and c.obstacle == e.obstacle for e in ended)


def test_a_successful_episode_is_not_replayed():
    """Two waypoints 0.1 m apart, inside lambda from the start: the last waypoint is reached at
    once and the episode ends 1 s later (hold_time_s) as a success, never recorded."""
    env = WaypointQuadSB3VecEnv(4, config=PAPER, observation="rl", normalize_actions=True,
                                dtype="float32", waypoints_m=[[0, 0, 0], [0, 0, 0.1]], obstacle=None,
                                hold_time_s=1.0, replay_failures=0.9)
    env.seed(0)
    env.reset()
    assert len(_run_until_all_reset(env, 30)) >= 4
    assert env.failures_seen == 0 and env.replays == 0


def test_replay_is_deterministic_per_seed_and_off_by_default():
    a, b = _random_env(0.5, seed=11), _random_env(0.5, seed=11)
    for _ in range(320):
        oa, _, da, _ = a.step(HOVER)
        ob, _, db, _ = b.step(HOVER)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(da, db)
    assert a.replays == b.replays > 0
    off, plain = _random_env(0.0), WaypointQuadSB3VecEnv(
        4, config=PAPER, random_mission=True, observation="rl", normalize_actions=True,
        dtype="float32", time_limit_s=15.0)
    plain.seed(3)
    plain.reset()
    for _ in range(320):  # replay 0: the env of before, draw for draw
        np.testing.assert_array_equal(off.step(HOVER)[0], plain.step(HOVER)[0])
    assert off.replays == off.failures_seen == 0


@pytest.mark.parametrize("kw, match", [({"replay_failures": 1.0}, "replay_failures must be a probability"),
                                       ({"replay_failures": True}, "replay_failures must be a probability"),
                                       ({"replay_failures": 0.5, "replay_capacity": 0},
                                        "replay_capacity must be an int >= 1")])
def test_bad_replay_arguments_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        WaypointQuadSB3VecEnv(2, config=PAPER, **kw)


def test_the_replay_key_of_a_training_config_is_checked(tmp_path):
    from experiments.training.train import load_config
    from tests.test_ppo import _tiny_config

    for value, match in (({"probability": 1.5}, "probability must be in"),
                         ({"capacity": 10}, "must be {probability"),
                         ({"probability": 0.2, "capacity": 0}, "capacity must be an int")):
        cfg = yaml.safe_load(_tiny_config(tmp_path).read_text())
        cfg["wpmpc"]["replay_failures"] = value
        p = tmp_path / "replay.yaml"
        p.write_text(yaml.safe_dump(cfg))
        with pytest.raises(ConfigError, match=match):
            load_config(p)


@pytest.mark.slow
def test_a_training_run_with_replay_and_a_curriculum_switches_stage_and_counts_replays(tmp_path):
    """Through experiments.training.train: the curriculum reaches its second stage (the stage switch goes
    through the wrappers to the batch) and run.yaml counts the replays of the batch."""
    from experiments.training.train import train_seed
    from tests.test_ppo import _tiny_config

    cfg = yaml.safe_load(_tiny_config(tmp_path).read_text())
    cfg["wpmpc"].update(eval_freq_steps=1024, replay_failures={"probability": 0.5},
                        curriculum=[{"until_steps": 1000, "mission_options": {"p_paper_like": 1.0}}])
    p = tmp_path / "replay.yaml"
    p.write_text(yaml.safe_dump(cfg))
    meta = train_seed(str(p), 0, str(tmp_path / "seed0"), total_steps=2048)
    stages = [int(r["curriculum_stage"]) for r in csv.DictReader(open(tmp_path / "seed0" / "progress.csv"))]
    assert stages[0] == 0 and stages[-1] == 1
    counts = meta["failure_replay"]
    assert counts["failures_seen"] >= counts["replays"] >= 0 and counts["failures_seen"] > 0
