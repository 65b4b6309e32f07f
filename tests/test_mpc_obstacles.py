"""The MPC with several obstacles: one row block per observed obstacle in the condensed QP (same
variables, only rows grow), the paper's rule per obstacle, the predictive planes and terminal rows
per obstacle, and the softened fallback's structure with several blocks."""

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from agents.mpc import CondensedMPC, MPCAgent, MPCConfig
from agents.qp import INF, make_backend
from wpmpc_gym.config import ConfigError

T, N = 0.1, 20
BOX = (np.full(3, -5.0), np.full(3, 50.0))
FBOX = (np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]))


def _instance(rng):
    y = rng.uniform(5, 15, size=3)
    z = np.r_[rng.normal(scale=0.05, size=6), y]
    u_prev = rng.uniform(FBOX[0], FBOX[1]) + np.array([0, 0, -9.81])
    ybar = y + np.cumsum(rng.normal(scale=0.4, size=(N, 3)), axis=0)
    return y, z, u_prev, ybar


def _face(rng, y, gap):
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    return np.broadcast_to(n, (N, 3)), np.full(N, float(n @ y - gap))


class _Recorder:
    """A backend factory keeping the last hard QP's bounds (what each row block was given)."""

    def __init__(self):
        self.last = None

    def __call__(self, name, P, A, pattern, dyn, settings):
        inner = make_backend(name, P, A, pattern, dyn, settings)
        rec = self

        class Wrapped:
            def solve(self, q, l, u, dynamic_values=None):
                rec.last = (l.copy(), u.copy(), None if dynamic_values is None else dynamic_values.copy())
                return inner.solve(q, l, u, dynamic_values)

            def reset(self):
                inner.reset()

        return Wrapped()


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_an_inactive_block_changes_nothing_and_an_active_one_binds(solver):
    """P = 3 blocks with only block 0 given equal the one-block QP (the extra rows have infinite
    bounds); with a second face in block 2 both faces hold on every predicted output, and the
    QP's variables are the same 3N."""
    rng = np.random.default_rng(4)
    cfg = MPCConfig(solver=solver)
    one = CondensedMPC(cfg, T, 1.0, 9.81, *BOX, *FBOX)
    three = CondensedMPC(cfg, T, 1.0, 9.81, *BOX, *FBOX, n_obstacles=3)
    assert one.H.shape == three.H.shape == (3 * N, 3 * N)
    assert three.A_hard.shape[0] == one.A_hard.shape[0] + 2 * N
    tol = 1e-6 if solver == "daqp" else 1e-3
    for _ in range(10):
        y, z, u_prev, ybar = _instance(rng)
        f0, f1 = _face(rng, y, 0.8), _face(rng, y, 1.2)
        a = one.solve(z, u_prev, ybar, f0)
        b = three.solve(z, u_prev, ybar, [f0, None, None])
        np.testing.assert_allclose(a.dU, b.dU, atol=tol)
        c = three.solve(z, u_prev, ybar, [f0, None, f1])
        assert c.status in ("optimal", "inaccurate")
        for n, th in (f0, f1):
            assert np.all(c.Y @ n[0] >= th[0] - 1e-4)


def test_terminal_rows_are_built_per_block():
    """Each active block gets its own K + 1 terminal rows and bounds (terminal_rows of its own
    (n, c, a, s_top), computed for all blocks at once); an inactive block's rows are unbounded;
    the obstacle rows of each block equal its normals times the prediction matrix."""
    cfg = MPCConfig(solver="daqp")
    rec = _Recorder()
    qp = CondensedMPC(cfg, T, 1.0, 9.81, *BOX, *FBOX, backend_factory=rec, terminal=True, n_obstacles=3)
    rng = np.random.default_rng(5)
    y, z, u_prev, ybar = _instance(rng)
    v = np.array([1.0, 0.5, 0.0])
    f0, f2 = _face(rng, y, 2.0), _face(rng, y, 3.0)
    t0 = (f0[0][0], float(f0[1][0]), 0.8, 4.0)
    t2 = (f2[0][0], float(f2[1][0]), 0.6, 4.0)
    qp.solve(z, u_prev, ybar, [f0, None, f2], terminal=[t0, None, t2], v_now=v)
    lb, ub, dyn = rec.last
    nt = cfg.terminal_segments + 1
    term0 = 6 * N + 3 * N
    for p, t in ((0, t0), (2, t2)):
        rows, bounds = qp.terminal_rows(z, v, t)
        np.testing.assert_allclose(lb[term0 + p * nt:term0 + (p + 1) * nt], bounds, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(dyn[3 * N + p * nt:3 * N + (p + 1) * nt], rows, rtol=1e-12, atol=1e-12)
    assert np.all(lb[term0 + nt:term0 + 2 * nt] <= -INF) and np.all(ub[term0:] >= INF)
    assert np.all(lb[3 * N + N:3 * N + 2 * N] <= -INF)  # block 1's obstacle rows inactive
    for p, (nrm, _) in ((0, f0), (2, f2)):
        want = np.einsum("c,icjd->ijd", nrm[0], qp.calB.reshape(N, 3, N, 3)).reshape(N, 3 * N)
        np.testing.assert_allclose(dyn[p * N:(p + 1) * N], want, rtol=1e-12, atol=1e-12)


def test_conflicting_blocks_fall_back_to_the_softened_qp():
    """Two blocks that cannot both hold (x >= 1 and x <= -1 on every step): the hard QP is
    infeasible and the softened QP, with a slack per obstacle row and per block's terminal rows,
    returns a finite plan within the thrust box."""
    cfg = MPCConfig(solver="daqp")
    qp = CondensedMPC(cfg, T, 1.0, 9.81, *BOX, *FBOX, terminal=True, n_obstacles=2)
    z = np.r_[np.zeros(6), [0.0, 0.0, 5.0]]
    u_prev = np.zeros(3)
    ybar = np.tile([0.0, 0.0, 5.0], (N, 1))
    right = (np.broadcast_to([1.0, 0, 0], (N, 3)), np.full(N, 1.0))
    left = (np.broadcast_to([-1.0, 0, 0], (N, 3)), np.full(N, 1.0))
    sol = qp.solve(z, u_prev, ybar, [right, left],
                   terminal=[(np.array([1.0, 0, 0]), 1.0, 0.8, 3.0), (np.array([-1.0, 0, 0]), 1.0, 0.8, 3.0)],
                   v_now=np.zeros(3))
    assert sol.status == "soft_fallback" and sol.qp_status == "infeasible"
    assert np.all(np.isfinite(sol.dU))
    U = u_prev + sol.dU.reshape(N, 3).cumsum(0)
    assert np.all(U >= FBOX[0] - [0, 0, 9.81] - 1e-6) and np.all(U <= FBOX[1] - [0, 0, 9.81] + 1e-6)


def _active_blocks(rec, P):
    """Row blocks of the last hard QP with finite lower bounds (obstacles constrained)."""
    lb = rec.last[0]
    return [p for p in range(P) if lb[3 * N + p * N] > -INF]


def test_the_paper_rule_applies_per_obstacle_within_beta():
    """Two boxes either side of a straight leg, both within beta at the start: each one's
    selected face (select_face, Section 3.3) constrains the plan in its own block, and every
    predicted output stays outside both faces; the nearest-only ablation builds one block."""
    from agents.mpc import select_face
    from wpmpc_gym.obstacle import Polytope

    lo = ([1.0, 0.6, 1.5], [1.0, -1.6, 1.5])
    hi = ([2.0, 1.6, 2.5], [2.0, -0.6, 2.5])
    boxes = [{"box_min_m": a, "box_max_m": b} for a, b in zip(lo, hi)]
    env = gym.make("WaypointQuad-v0", config="paper", waypoints=[[0.5, 0, 2], [6, 0, 2]],
                   obstacles=boxes, max_obstacles=2, observed_obstacles=2, reference_speed=2.0)
    obs, _ = env.reset(seed=0)
    rec = _Recorder()
    agent = MPCAgent.from_env(env, backend_factory=rec, perception_radius_m=1.5)
    agent.predict(obs)
    assert _active_blocks(rec, 2) == [0, 1]
    Y = agent.last_plans[0].Y
    r, w = obs[0:3], obs[13:16]
    for a, b in zip(lo, hi):
        poly = Polytope.box(a, b)
        f, _ = select_face(r, w, poly.normals, poly.offsets, poly.distance(r), 1.5)
        assert f >= 0
        assert np.all(Y @ poly.normals[f] >= poly.offsets[f] - 1e-5)
    nearest = MPCAgent.from_env(env, perception_radius_m=1.5, obstacles_used=1)
    nearest.predict(obs)
    assert nearest.qps[0].P == 1
    with pytest.raises(ConfigError, match="obstacles_used"):
        MPCAgent.from_env(env, obstacles_used=0)


def test_the_predictive_mode_keeps_clear_of_a_corridor_of_boxes():
    """The predictive MPC through the 8-box corridor of benchmarks/mpc_obstacles.py: the boxes
    in range get their own blocks (six or more at once at some step); the flight enters none
    and reaches the waypoint."""
    from benchmarks.mpc_obstacles import K, corridor_env

    env = corridor_env()
    rec = _Recorder()
    agent = MPCAgent.from_env(env, backend_factory=rec, avoidance="predictive", solver="daqp")
    obs, _ = env.reset(seed=0)
    most = 0
    while True:
        a, _ = agent.predict(obs)
        most = max(most, len(_active_blocks(rec, K)))
        obs, _, term, trunc, info = env.step(a)
        assert not info["inside_obstacle"]
        if term or trunc:
            break
    assert info["waypoints_reached"] == 2 and most >= 6


def test_plan_activation_keeps_a_climb_out_of_the_box_above():
    """Hard held-out course 900275: the vehicle starts at rest below a box its reference climbs
    through (the detour goes round another obstacle). Without plan activation the box activates
    only once the plan is inside it, the plan points' nearest faces are the far ones, the QP is
    infeasible and the softened plan flies into the box; with it (the default when several
    obstacles are observed) the climb stays clear and every waypoint is reached."""
    from experiments.evaluation.agent_spec import AgentSpec, cached_agent_factory
    from experiments.evaluation.runner import fly
    from experiments.evaluation.scenarios import scenario_set

    ss = scenario_set("course_hard_heldout")
    sc = next(s for s in ss.scenarios if s.seed == 900275)
    runs = {}
    for flag in (False, None):
        factory = cached_agent_factory(AgentSpec.parse("mpc"), "daqp",
                                       {"avoidance": "predictive", "plan_activation": flag})
        runs[flag] = fly(ss.base, sc, factory).metrics
    assert runs[False]["collision"] and runs[False]["qp_fallback_steps"] > 0
    assert not runs[None]["collision"]
    assert runs[None]["waypoints_reached"] == runs[None]["n_waypoints"]


def test_the_intersample_margin_pushes_each_plane_out_by_half_its_longer_step():
    """``intersample_margin``: every per-step plane of the predictive mode moves out by half the
    longer of the two predicted steps next to its point (the previous plan, shifted). Why: the
    distance to a convex obstacle is 1-Lipschitz, so a chord whose ends keep m + L/2 keeps m
    along its length, while one whose ends keep only m may cut the corner."""
    from agents.avoidance import path_distance
    from agents.mpc.agent import _half_steps

    env = gym.make("WaypointQuad-v0", waypoints=[[0, 0, 2], [6, 0.3, 2]], reference_speed=3.0,
                   obstacle={"box_min_m": [2.5, -0.5, 1.4], "box_max_m": [3.5, 0.5, 2.6]})
    agents = {flag: MPCAgent.from_env(env, avoidance="predictive", solver="daqp", intersample_margin=flag)
              for flag in (False, True)}
    obs, _ = env.reset(seed=0)
    for _ in range(60):  # the plain agent flies; both read the same observations
        a, _ = agents[False].predict(obs)
        agents[True].predict(obs)
        obs, *_ = env.step(a)
        o = np.asarray(obs, dtype=float)
        gs = {f: ag._guidance(0, o, o[0:3], np.array([6.0, 0.3, 2.0]), False, 3.0, ag.cfg.horizon)
              for f, ag in agents.items()}
        if gs[False].planes is not None and gs[False].planes[0] is not None:
            break
    else:
        raise AssertionError("the box never became active")
    prev = agents[False]._prev_plan[0]
    (n0, c0), (n1, c1) = gs[False].planes[0], gs[True].planes[0]
    shifted = np.vstack([prev[1:], prev[-1:]])
    # no plane before this step: both planned alike so far, so their planes share points and normals
    assert np.array_equal(agents[True]._prev_plan[0], prev) and np.array_equal(n0, n1)
    np.testing.assert_allclose(c1 - c0, _half_steps(o[0:3], shifted), atol=1e-12)
    assert np.all(c1 - c0 > 0.01)  # under way: every plane moved out by centimetres
    # the Lipschitz argument at a corner of the unit cube: ends t out of two faces
    normals, offsets = np.vstack([np.eye(3), -np.eye(3)]), np.array([1.0, 1, 1, 0, 0, 0])

    def chord(t: float) -> np.ndarray:
        a, b = np.array([1.0 + t, 0.5, 0.5]), np.array([0.5, 1.0 + t, 0.5])
        return a[None] + np.linspace(0, 1, 401)[:, None] * (b - a)[None]

    assert path_distance(chord(0.2), normals, offsets) == 0.0  # ends 0.2 out: the chord cuts in
    t = 1.9  # t >= 0.2 + L / 2 with L = sqrt(2) (0.5 + t): the ends keep the margin plus half the step
    assert t >= 0.2 + np.sqrt(2) * (0.5 + t) / 2
    assert path_distance(chord(t), normals, offsets) >= 0.2


def test_path_within_answers_as_the_path_distance_does():
    """``path_within`` (plan activation's test, which skips the projection of points whose face
    margin already exceeds the limit) gives ``path_distance <= limit`` on random paths round a
    random box and a rotated one, limits at and near the distances themselves included."""
    from agents.avoidance import path_distance, path_within
    from wpmpc_gym.obstacle import Box, TurnedBox

    rng = np.random.default_rng(3)
    boxes = [Box([2.0, -0.5, 1.0], [3.0, 0.5, 2.5]), TurnedBox([0.0, 0.0, 1.0], [1.0, 0.6, 0.8], 30.0)]
    hits = 0
    for trial in range(400):
        box = boxes[trial % 2]
        pts = rng.uniform(-4.0, 6.0, size=(19, 3))
        exact = path_distance(pts, box.normals, box.offsets)
        for limit in (0.0, 0.5, 2.0, exact, np.nextafter(exact, -np.inf), exact + 1e-7):
            want = exact <= limit
            assert path_within(pts, box.normals, box.offsets, limit) == want, (trial, limit)
            hits += want
    assert 0 < hits < 400 * 6  # both answers occur
