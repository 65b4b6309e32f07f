"""The obstacle type (wpmpc_gym.obstacle): kinds, config forms, and a shape defined outside the
package flying through the env, the MPC, the metrics and the evaluation CLI."""

from __future__ import annotations

import csv
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401  (registers the env)
from wpmpc_gym.config import ConfigError, env_config
from wpmpc_gym.mission import Mission, sample_mission
from wpmpc_gym.obstacle import (
    OBSTACLE_KINDS,
    Box,
    Hull,
    Polytope,
    obstacle_kind,
    parse_obstacle,
    register_obstacle,
    signed_distance_xyz,
)

ROOT = Path(__file__).resolve().parents[1]

#: A shape the package does not know: a right prism over a regular polygon, rotated about z.
SHAPE_MODULE = '''
import numpy as np
from wpmpc_gym.obstacle import Polytope


class Prism(Polytope):
    """A right prism: a regular polygon of ``sides`` (circumradius radius_m, turned by yaw_deg)
    between z = centre_z - height/2 and centre_z + height/2."""

    kind = "prism"
    config_keys = ("centre_m", "radius_m", "height_m", "sides", "yaw_deg")

    def __init__(self, centre_m, radius_m, height_m, sides, yaw_deg=0.0):
        c = np.asarray(centre_m, dtype=float)
        self.params = (c.tolist(), float(radius_m), float(height_m), int(sides), float(yaw_deg))
        ang = np.deg2rad(yaw_deg) + 2 * np.pi * (np.arange(sides) + 0.5) / sides
        side = np.c_[np.cos(ang), np.sin(ang), np.zeros(sides)]
        apothem = radius_m * np.cos(np.pi / sides)
        normals = np.vstack([side, [[0, 0, 1], [0, 0, -1]]])
        offsets = np.r_[side @ c + apothem, c[2] + height_m / 2, -c[2] + height_m / 2]
        super().__init__(normals, offsets)

    @classmethod
    def from_config(cls, spec):
        return cls(spec["centre_m"], spec["radius_m"], spec["height_m"], spec["sides"], spec["yaw_deg"])

    def to_config(self):
        c, r, h, n, yaw = self.params
        return {"kind": "outside_shapes:Prism", "centre_m": c, "radius_m": r, "height_m": h,
                "sides": n, "yaw_deg": yaw}

    @classmethod
    def sample(cls, rng, centre_m, half_m):
        return cls(centre_m, float(np.max(half_m[:2])), 2 * float(half_m[2]),
                   int(rng.integers(3, 7)), float(rng.uniform(0, 360)))
'''

PRISM = {"kind": "outside_shapes:Prism", "centre_m": [10.45, 2.55, 5.0], "radius_m": 0.9,
         "height_m": 1.5, "sides": 6, "yaw_deg": 15.0}


@pytest.fixture
def outside(tmp_path, monkeypatch):
    (tmp_path / "outside_shapes.py").write_text(SHAPE_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    import outside_shapes

    yield outside_shapes
    OBSTACLE_KINDS.pop("prism", None)


def test_box_and_polytope_forms_round_trip_and_need_no_kind():
    box = parse_obstacle({"box_min_m": [0, 0, 0], "box_max_m": [1, 2, 3]})
    assert type(box) is Box and box.to_config() == {"box_min_m": [0.0, 0.0, 0.0],
                                                     "box_max_m": [1.0, 2.0, 3.0]}
    assert parse_obstacle({"kind": "box", **box.to_config()}) == box
    poly = parse_obstacle(box.to_config() | {})
    gen = parse_obstacle({"normals": box.normals.tolist(), "offsets": box.offsets.tolist()})
    assert type(gen) is Polytope and gen == poly and parse_obstacle(gen.to_config()) == gen
    assert parse_obstacle(None) is None and parse_obstacle(box) is box


def test_hull_of_a_box_and_interior_points_is_the_box():
    box = Polytope.box([0, 0, 0], [1, 2, 3])
    pts = np.vstack([box.vertices, [[0.5, 1, 1.5], [0.2, 0.3, 0.4]]])
    hull = parse_obstacle({"kind": "hull", "vertices_m": pts.tolist()})
    assert isinstance(hull, Hull) and hull.n_faces == 6
    planes = {tuple(np.round(np.r_[n, b], 9)) for n, b in zip(hull.normals, hull.offsets)}
    assert planes == {tuple(np.round(np.r_[n, b], 9)) for n, b in zip(box.normals, box.offsets)}
    assert parse_obstacle(hull.to_config()) == hull
    tetra = Hull([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    assert tetra.n_faces == 4 and tetra.contains(np.array([0.1, 0.1, 0.1]))
    assert not tetra.contains(np.array([0.5, 0.5, 0.5]))


@pytest.mark.parametrize("spec, message", [
    ({"kind": "sphere", "radius_m": 1.0}, "unknown obstacle kind 'sphere'"),
    ({"kind": "box", "box_min_m": [0, 0, 0]}, "kind 'box' takes the keys"),
    ({"kind": "hull", "vertices_m": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]}, "coplanar"),
    ({"kind": "nowhere_module:Shape"}, "cannot import"),
    ({"kind": "numpy:ndarray"}, "not a subclass"),
    ({"kind": 3}, "non-empty string"),
    ({"radius_m": 1.0}, "expected keys"),
])
def test_bad_obstacle_specs_name_the_problem(spec, message):
    with pytest.raises(ConfigError, match=message):
        parse_obstacle(spec)
    with pytest.raises(ConfigError, match=message):
        gym.make("WaypointQuad-v0", obstacle=spec)


def test_a_shape_defined_outside_the_package_flies_env_mpc_and_metrics(outside):
    from agents.mpc import MPCAgent
    from experiments.evaluation.metrics import episode_metrics, route_crosses
    from experiments.evaluation.runner import run_episode

    def fly(env, agent, seed):
        run = run_episode(env, agent, seed=seed)
        return episode_metrics(run["infos"], env.unwrapped.mission, 1000.0, 1.0, run["times"],
                               path=run["path"])

    env = gym.make("WaypointQuad-v0", config="paper", obstacle=PRISM)
    u = env.unwrapped
    env.reset(seed=0)
    ob = u.mission.obstacle
    assert isinstance(ob, outside.Prism) and ob.n_faces == 8
    # the compiled kernel the physics uses agrees with the type's signed distance
    pts = np.random.default_rng(0).uniform([8, 0, 3], [13, 5, 7], size=(200, 3))
    sd = [signed_distance_xyz(*p, ob.normals, ob.offsets, ob.n_faces) for p in pts]
    np.testing.assert_allclose(sd, ob.signed_distance(pts), rtol=0, atol=1e-12)
    assert not route_crosses(u.mission)
    # the predictive mode (any convex polytope: planes and nearest points); the paper's rule,
    # written for the axis-aligned cube, is measured in the note, not asserted here
    agent = MPCAgent.from_env(env, solver="daqp", avoidance="predictive")
    row = fly(env, agent, seed=0)
    assert row["waypoints_reached"] == 4 and not row["collision"]
    assert 0 < row["min_clearance_m"] < 2.0  # it flew past the prism, measured against its faces
    blind = fly(env, MPCAgent.from_env(env, solver="daqp", obstacle_avoidance=False), seed=0)
    assert blind["collision"] and blind["max_penetration_m"] > 0  # and the prism is really in the way


def test_a_shape_defined_outside_the_package_flies_through_the_cli(outside, tmp_path):
    from experiments.evaluation.evaluate import main

    text = (ROOT / "configs/scenarios/ci.yaml").read_text()
    old = "obstacle: {box_min_m: [9.7, 1.8, 4.25], box_max_m: [11.2, 3.3, 5.75]}"
    assert old in text
    prism = ("obstacle: {kind: 'outside_shapes:Prism', centre_m: [10.45, 2.55, 5.0], radius_m: 0.9, "
             "height_m: 1.5, sides: 6, yaw_deg: 15.0}")
    scen = tmp_path / "prism.yaml"
    beta = '{label: "beta=1.0", mpc: {perception_radius_m: 1.0}}'
    assert beta in text
    scen.write_text(text.replace("base_config: ../paper.yaml", f"base_config: {ROOT / 'configs/paper.yaml'}")
                    .replace(old, prism).replace(beta, '{label: "predictive", mpc: {avoidance: predictive}}'))
    assert main(["--scenarios", str(scen), "--out", str(tmp_path / "out"), "--no-figures", "--quiet"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "out" / "episodes.csv")))
    assert len(rows) == 1 and rows[0]["collision"] == "no" and rows[0]["waypoints_reached"] == "4"
    assert 0 < float(rows[0]["min_clearance_m"]) < 2.0


def test_the_mission_generator_draws_a_registered_kind_and_leaves_boxes_unchanged(outside):
    register_obstacle(outside.Prism)
    assert obstacle_kind("prism") is outside.Prism
    cfg = env_config("paper", random_mission=True, mission_options={"obstacle_kind": "prism"})
    kinds = set()
    for seed in range(12):
        spec = sample_mission(np.random.default_rng(seed), cfg, obstacle_kind="prism")
        if spec["obstacle"] is not None:
            ob = Mission.from_config(cfg.replace(**spec)).obstacle
            assert isinstance(ob, outside.Prism)
            assert all(ob.distance(w) >= cfg.detection_radius_m + 0.5 for w in spec["waypoints_m"])
            kinds.add(ob.n_faces)
    assert len(kinds) >= 2  # the sampler's own draws (number of sides)
    env = gym.make("WaypointQuad-v0", config="paper", random_mission=True,
                   mission_options={"obstacle_kind": "prism"})
    env.reset(seed=3)
    # the default kind is the box, in its keys-only form (the committed random-mission results,
    # reproduced by test_evaluate/test_batched_eval, pin its draws)
    for seed in range(20):
        a = sample_mission(np.random.default_rng(seed), cfg)
        b = sample_mission(np.random.default_rng(seed), cfg, obstacle_kind="box")
        assert a == b
        if a["obstacle"] is not None:
            assert set(a["obstacle"]) == {"box_min_m", "box_max_m"}
    with pytest.raises(ConfigError, match="no sample"):
        env_config("paper", mission_options={"obstacle_kind": "hull"})
    with pytest.raises(ConfigError, match="unknown obstacle kind"):
        env_config("paper", mission_options={"obstacle_kind": "cone"})
    assert env.unwrapped.mission.obstacle is None or isinstance(env.unwrapped.mission.obstacle, outside.Prism)
