"""The MPC's predictive avoidance mode (agents/avoidance.py): each component, then closed loop."""

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from agents import avoidance as av
from agents.mpc import MPCAgent
from experiments.evaluation.runner import run_episode
from wpmpc_gym.obstacle import Polytope, segment_entry

BOX = Polytope.box([9.0, 1.5, 4.5], [10.5, 3.0, 6.0])
TETRA = Polytope(np.array([[-1.0, 0, 0], [0, -1, 0], [0, 0, -1], [1, 1, 1]]),
                 np.array([-4.0, 1.0, -4.0, 9.0]))  # x >= 4, y >= -1, z >= 4, x + y + z <= 9


def test_separating_plane_equals_the_hand_computed_one():
    # a point beyond the +x face: the plane x >= 10.5; beyond an edge: normal along the diagonal
    n, c = av.separating_planes(np.array([[12.0, 2.0, 5.0], [12.0, 4.0, 5.0]]), BOX.normals, BOX.offsets)
    assert np.allclose(n[0], [1, 0, 0]) and np.isclose(c[0], 10.5)
    d = np.array([1.5, 1.0, 0.0]) / np.hypot(1.5, 1.0)  # from the edge point (10.5, 3, 5)
    assert np.allclose(n[1], d) and np.isclose(c[1], d @ [10.5, 3.0, 5.0])
    # every vertex of the polytope lies on the far side of each plane
    assert np.all(BOX.vertices @ n.T <= c + 1e-9)
    # inside: the least-violated face
    n_in, c_in = av.separating_planes(np.array([[10.4, 2.2, 5.2]]), BOX.normals, BOX.offsets)
    assert np.allclose(n_in[0], [1, 0, 0]) and np.isclose(c_in[0], 10.5)


def test_activation_distance_grows_with_speed():
    a = av.weakest_braking(np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]), 1.0, 9.81)
    assert a == pytest.approx(1.0)  # Table 1: 1 m/s^2 horizontally
    d = [av.activation_distance(v, 1.0, a, 0.5) for v in (0.0, 1.0, 2.0, 4.0)]
    assert d[0] == 1.0 and np.all(np.diff(d) > 0)
    assert d[2] == pytest.approx(1.0 + 4.0 / 2.0 + 1.0)


@pytest.mark.parametrize("poly, r, w", [(BOX, [0.0, 2.0, 5.0], [20.0, 2.0, 5.0]),
                                        (TETRA, [4.5, 0.0, 2.0], [4.5, 0.0, 8.0])])
def test_detour_point_lies_outside_and_both_legs_clear(poly, r, w):
    r, w = np.array(r), np.array(w)
    margin = 0.5
    assert np.isfinite(segment_entry(r[None], w[None], poly.normals[None], poly.offsets[None], margin)[0])
    p, through = av.detour_point(r, w, poly.normals, poly.offsets, margin)
    assert p is not None and through
    assert poly.distance(p) >= margin - 1e-9  # outside the polytope (on the inflated boundary)
    for a, b in ((r, p), (p, w)):
        t = segment_entry(a[None], b[None], poly.normals[None], poly.offsets[None], 0.5 * margin)[0]
        assert not np.isfinite(t)
    # a clear leg needs no detour
    assert av.detour_point(r, r + [0, 0, 0.1], poly.normals, poly.offsets, margin) == (None, True)


def test_polyline_reference_runs_through_the_detour_at_v_ref():
    ref = av.polyline_reference(np.zeros(3), [np.array([1.0, 0, 0]), np.array([1.0, 1, 0])], 3.0, 0.1, 10)
    assert np.allclose(ref[0], [0.3, 0, 0]) and np.allclose(ref[3], [1.0, 0.2, 0])
    assert np.allclose(ref[-1], [1.0, 1.0, 0])  # never past the last target


@pytest.mark.slow
def test_a_straight_leg_through_a_cube_the_paper_rule_enters_it_the_predictive_mode_does_not():
    inside = {}
    for mode in ("paper", "predictive"):
        env = gym.make("WaypointQuad-v0", waypoints=[[0, 2, 5], [20, 2, 5]], reference_speed=3.0,
                       obstacle={"box_min_m": [9, 1.5, 4.5], "box_max_m": [10.5, 3, 6]}, dtype="float64")
        agent = MPCAgent.from_env(env, avoidance=mode, solver="daqp")
        run = run_episode(env, agent, seed=0)
        inside[mode] = sum(i["inside_obstacle_steps"] for i in run["infos"])
        assert run["infos"][-1]["waypoints_reached"] == 2
        assert all(np.all(np.isfinite(i["thrust_commanded_n"])) for i in run["infos"])
    assert inside["paper"] > 0 and inside["predictive"] == 0
