"""The batched evaluation path equals the per-episode path, episode by episode."""

from pathlib import Path

import numpy as np
import pytest

from experiments.evaluation.runner import batch_key, evaluate
from experiments.evaluation.scenarios import load_scenarios

ROOT = Path(__file__).resolve().parents[1]


def _assert_same(a, b):
    assert [e.scenario.name for e in a] == [e.scenario.name for e in b]
    for x, y in zip(a, b):
        for k, v in x.metrics.items():
            if k.startswith("compute_"):
                continue  # wall time
            w = y.metrics[k]
            assert v == w or (isinstance(v, float) and np.isnan(v) and np.isnan(w)), (x.scenario.name, k)
        assert np.array_equal(x.path, y.path) and np.array_equal(x.inside, y.inside)


def _mixed(tmp_path, agent_env=""):
    """Random missions of different lengths in one group: collisions end an episode early
    (``terminate_on_collision``), the paper's 1 N disturbance pushes half of them."""
    f = tmp_path / "mixed.yaml"
    f.write_text(f"base_config: {ROOT / 'configs/paper.yaml'}\nseeds: [11, 12, 13, 14, 15]\naxes:\n"
                 "  mission:\n    - {label: random, env: {random_mission: true, time_limit_s: 12.0, "
                 f"terminate_on_collision: true{agent_env}}}}}\n"
                 "  push:\n    - {label: none, env: {}}\n"
                 "    - {label: 'fd=(1,0,0)', env: {disturbance_force_n: [1.0, 0.0, 0.0]}}\n")
    return f


@pytest.mark.slow
def test_batched_equals_single_env_on_ci_and_a_mixed_set(tmp_path):
    for sf in (ROOT / "configs/scenarios/ci.yaml", _mixed(tmp_path)):
        single = evaluate(sf, progress=False, batch=1)
        for width in (3, 16):  # refilled slots and one batch
            _assert_same(single, evaluate(sf, progress=False, batch=width))
    lengths = {e.metrics["steps"] for e in single}
    assert len(lengths) > 1  # early ends beside full-length episodes


@pytest.mark.slow
def test_batched_equals_single_env_for_the_predictive_mode(tmp_path):
    sf = _mixed(tmp_path)
    over = {"avoidance": "predictive", "solver": "daqp"}
    _assert_same(evaluate(sf, progress=False, batch=1, mpc_overrides=over),
                 evaluate(sf, progress=False, batch=4, mpc_overrides=over))


@pytest.mark.slow
def test_batched_equals_single_env_for_a_learned_policy(tmp_path):
    run = ROOT / "results/ppo/seed1"  # a shipped run: its absence is a failure, not a skip
    sf = _mixed(tmp_path)
    spec = f"ppo:{run}"
    _assert_same(evaluate(sf, spec, progress=False, batch=1), evaluate(sf, spec, progress=False, batch=16))


def test_scenarios_that_differ_beyond_their_mission_are_not_batched_together():
    _, scs, _ = load_scenarios(ROOT / "configs/scenarios/paper.yaml")
    keys = {batch_key(s) for s in scs}
    # the grid varies avoidance (mpc) and inner loop (vehicle): 5 x 2 groups; trajectory, speed
    # and disturbance are mission fields
    assert len(keys) == 10
    same = [s for s in scs if s.labels["avoidance"] == "beta=1.0" and s.labels["inner_loop"] == "paper gains"]
    assert len({batch_key(s) for s in same}) == 1 and len(same) == 18


def test_a_mission_that_cannot_start_is_named_and_the_rest_of_its_batch_flies(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text(f"base_config: {ROOT / 'configs/paper.yaml'}\naxes:\n  mission:\n"
                 "    - {label: ok, env: {time_limit_s: 2.0}}\n"
                 "    - {label: inside, env: {time_limit_s: 2.0, waypoints_m: [[0, 0, 0], [10, 2.5, 5]]}}\n"
                 "    - {label: ok2, env: {time_limit_s: 2.0, reference_speed_m_s: 4.0}}\n")
    from experiments.evaluation.runner import EvaluationError

    with pytest.raises(EvaluationError) as err:
        evaluate(f, progress=False, batch=16)
    assert [e.scenario.name for e in err.value.episodes] == ["ok", "ok2"]
    assert len(err.value.errors) == 1 and "scenario 'inside' (seed 0)" in err.value.errors[0]
    assert "inside the obstacle" in err.value.errors[0]


def test_a_failure_names_where_it_was_raised():
    from experiments.evaluation.runner import failure
    from experiments.evaluation.scenarios import Scenario

    try:
        raise ValueError("boom")
    except ValueError as exc:
        msg = failure(Scenario({"a": "x"}, seed=3), exc)
    assert msg.startswith("scenario 'x' (seed 3): ValueError: boom [raised at test_batched_eval.py:")
    assert msg.endswith("in test_a_failure_names_where_it_was_raised]")
