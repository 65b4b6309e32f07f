"""The safety filter (agents.SafetyFilter): certified actions pass bit for bit, uncertified ones
are replaced by a plan that keeps the rows, the env emits both observations, specs and configs
are checked."""

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import wpmpc_gym  # noqa: F401
from agents import LearnedAgent, MPCConfig, SafetyFilter
from agents.baselines import VelocityTrackingAgent
from agents.mpc import CondensedMPC
from agents.safety_filter import FilterConfig
from experiments.evaluation.agent_spec import AgentSpec, make_agent_factory
from wpmpc_gym import observation as ob
from wpmpc_gym.config import ConfigError

#: A box on the straight leg: the obstacle-blind velocity tracker flies into it.
BLOCKED = dict(waypoints=[[0, 0, 2], [6, 0.3, 2]], reference_speed=3.0, dtype="float64", time_limit_s=12,
               obstacle={"box_min_m": [2.5, -0.5, 1.4], "box_max_m": [3.5, 0.5, 2.6]})


def _fly(env, agent, seed=0):
    """(steps inside the box, per unchanged step whether the action is the proposal's bit for
    bit, steps, whether the last waypoint was reached) of one episode."""
    obs, _ = env.reset(seed=seed)
    agent.reset()
    inside, passed_equal, steps, reached = 0, [], 0, False
    while True:
        a, _ = agent.predict(obs)
        if isinstance(agent, SafetyFilter) and not agent.last_intervened[0]:
            passed_equal.append(np.array_equal(a, agent.last_proposals[0]))
        obs, _, term, trunc, info = env.step(a)
        inside += int(info["inside_obstacle"])
        reached |= bool(info["last_waypoint_reached"])
        steps += 1
        if term or trunc:
            return inside, passed_equal, steps, reached


def test_the_filter_keeps_the_blind_tracker_out_of_the_box_and_passes_certified_actions_bit_for_bit():
    env = gym.make("WaypointQuad-v0", **BLOCKED)
    alone, _, _, _ = _fly(env, VelocityTrackingAgent(env))
    assert alone > 0  # the tracker alone flies into the box
    f = SafetyFilter.for_env(VelocityTrackingAgent(env), env)
    inside, passed_equal, steps, _ = _fly(env, f)
    assert inside == 0
    d = f.diagnostics(0)
    assert 0 < d["filter_intervention_steps"] < steps
    assert len(passed_equal) == steps - d["filter_intervention_steps"] and all(passed_equal)
    assert d["filter_deviation_max_n"] > 0 and d["filter_deviation_mean_n"] > 0
    assert f.decision(0)["intervened"] in (True, False)


def _first_change_and_clearance(env, f):
    """(first changed step, steps inside the box, smallest clearance (m)) of one episode."""
    obs, _ = env.reset(seed=0)
    f.reset()
    first, inside, clearance, k = None, 0, np.inf, 0
    while True:
        a, _ = f.predict(obs)
        if first is None and f.last_intervened[0]:
            first = k
        obs, _, term, trunc, info = env.step(a)
        inside += int(info["inside_obstacle"])
        p = obs[-f.paper_dim:]
        clearance = min(clearance, float(np.linalg.norm(p[ob.OBS_TO_OBSTACLE])))
        k += 1
        if term or trunc:
            return first, inside, clearance


def test_the_braking_guard_intervenes_earlier_and_a_handover_follows_the_plan():
    """``guard_braking_fraction``: a proposal whose next state could not stop short of the
    plane at that share of the braking is not applied, so the filter steps in earlier and keeps
    the blind tracker further from the box; ``handover_steps``: each change is followed by that
    many steps of the plan's own inputs (counted as changed)."""
    env = gym.make("WaypointQuad-v0", **BLOCKED)
    off = {"guard_braking_fraction": 0.0, "handover_steps": 0, "margin_m": 0.0, "stall_refusals": 0}  # the guard alone
    plain = SafetyFilter.for_env(VelocityTrackingAgent(env), env, filter=off)
    guarded = SafetyFilter.for_env(VelocityTrackingAgent(env), env, filter={**off, "guard_braking_fraction": 0.3})
    f0, in0, c0 = _first_change_and_clearance(env, plain)
    f1, in1, c1 = _first_change_and_clearance(env, guarded)
    assert in0 == 0 and in1 == 0
    assert f0 is not None and f1 is not None and f1 < f0
    assert c1 > c0 + 0.05, (c0, c1)
    handed = SafetyFilter.for_env(VelocityTrackingAgent(env), env, filter={**off, "handover_steps": 5})
    _, in2, _ = _first_change_and_clearance(env, handed)
    assert in2 == 0
    assert handed.diagnostics(0)["filter_intervention_steps"] >= plain.diagnostics(0)["filter_intervention_steps"] + 5


def test_the_magnitude_coupling_predicts_the_sideways_push_of_a_thrust_jump_while_tilted():
    """The env tilted by a horizontal command at low thrust, then the vertical thrust raised at
    once: the realized acceleration one step later is predicted by the per-axis lag model with
    the coupling's lag-state jump (``model.magnitude_coupling``) at least twice as well as
    without it; the jump is zero when the magnitude does not change, and on the unlagged axis."""
    from agents.mpc.model import lag_decay, lag_time_constants, magnitude_coupling, realized_acceleration

    env = gym.make("WaypointQuad-v0", waypoints=[[0, 0, 20], [30, 0, 20]], reference_speed=3.0,
                   dtype="float64", time_limit_s=12)
    cfg = env.unwrapped.config
    m, g = cfg.vehicle.mass_kg, np.array([0.0, 0.0, -cfg.vehicle.gravity_m_s2])
    lag = lag_time_constants(cfg)
    e = lag_decay(cfg.control_period_s, lag)
    obs, _ = env.reset(seed=0)
    for _ in range(6):  # tilt: 1 N sideways at 2 N of vertical thrust (about 26 degrees)
        obs, *_ = env.step(np.array([0.7, 0.7, 2.0]))
    a_now = realized_acceleration(obs, m, g)
    f = np.array([-0.3, -0.3, 9.0])  # the vertical thrust raised at once
    u = f / m + g
    jump = magnitude_coupling(obs, m, g, u, lag)
    assert jump[2] == 0.0 and abs(jump[0]) > 0.5 and abs(jump[1]) > 0.5
    obs2, *_ = env.step(f)
    a_next = realized_acceleration(obs2, m, g)
    plain = e * a_now + (1 - e) * u  # the design model: a+ = e a + (1 - e) u, per axis
    err_plain = np.linalg.norm((a_next - plain)[:2])
    err_coupled = np.linalg.norm((a_next - plain - e * jump)[:2])
    assert err_plain > 0.5 and err_coupled < 0.5 * err_plain, (err_plain, err_coupled)
    same = obs[ob.OBS_PREV_THRUST] / m + g  # the previous command again: no magnitude change
    assert np.allclose(magnitude_coupling(obs, m, g, same, lag), 0.0, atol=1e-12)


@pytest.mark.parametrize("mode", ["all", "replacement"])
def test_the_filter_with_the_coupling_passes_certified_actions_bit_for_bit(mode):
    env = gym.make("WaypointQuad-v0", **BLOCKED)
    f = SafetyFilter.for_env(VelocityTrackingAgent(env), env, filter={"magnitude_coupling": mode})
    inside, passed_equal, steps, _ = _fly(env, f)
    assert inside == 0
    d = f.diagnostics(0)
    assert 0 < d["filter_intervention_steps"] < steps
    assert len(passed_equal) == steps - d["filter_intervention_steps"] and all(passed_equal)


def _qp(filter_cost: bool) -> CondensedMPC:
    cfg = MPCConfig(horizon=10, solver="daqp", avoidance="predictive")
    return CondensedMPC(cfg, 0.1, 1.0, 9.81, np.full(3, -50.0), np.full(3, 50.0), np.array([-1.0, -1, 2]),
                        np.array([1.0, 1, 20]), cost="filter" if filter_cost else "tracking")


def test_heavier_fallback_slacks_make_the_softened_plan_violate_the_rows_less():
    """No plan keeps the plane above (3 m/s up towards it, 0.45 m away; cutting the thrust to its
    2 N minimum stops in 0.58 m): the softened fallback under the tracking cost, with the MPC's
    slack weights (1e3) and with the filter's heavier ones (fallback_slack_weight), against a
    reference through the plane. The thrust cut is a large input change, which eq. (36)'s
    rho = 20 weighs against the slacks."""
    N = 10
    violation = {}
    for w in (1e3, 1e6):
        cfg = MPCConfig(horizon=N, solver="daqp", avoidance="predictive", soft_weight_linear=w,
                        soft_weight_quadratic=w)
        qp = CondensedMPC(cfg, 0.1, 1.0, 9.81, np.full(3, -50.0), np.full(3, 50.0), np.array([-1.0, -1, 2]),
                          np.array([1.0, 1, 20]), cost="filter", soft_cost="tracking")
        y, v, u_prev = np.zeros(3), np.array([0.0, 0.0, 3.0]), np.zeros(3)  # hovering thrust
        z = np.r_[v * 0.1, u_prev * 0.1, y]
        c = -0.45  # -z >= c: z <= 0.45 m
        planes = (np.tile([0.0, 0.0, -1.0], (N, 1)), np.full(N, c))
        ybar = np.tile(y + np.array([0.0, 0, 3.0]), (N, 1))
        sol, ok = qp.certify(z, u_prev, np.zeros(3), ybar, planes)
        assert not ok and sol.status.value == "soft_fallback", sol.status.value
        violation[w] = float(np.sum(np.maximum(sol.Y[:, 2] + c, 0.0)))
    assert violation[1e6] < 0.9 * violation[1e3], violation  # the heavy slacks brake harder
    assert FilterConfig(fallback_slack_weight=1e6).fallback_slack_weight == 1e6
    from agents.safety_filter import filter_mpc_defaults
    d = filter_mpc_defaults(FilterConfig(fallback_slack_weight=1e6))
    assert d["soft_weight_linear"] == d["soft_weight_quadratic"] == 1e6
    assert "soft_weight_linear" not in filter_mpc_defaults(FilterConfig(fallback_slack_weight=None))  # the MPC's


def _solver_context(qp: CondensedMPC) -> str:
    """What a failure message needs to tell a solver problem from a filter one."""
    import daqp
    return (f"solver_errors={qp.solver_errors} last={qp.last_solver_error!r} "
            f"daqp={getattr(daqp, '__version__', '?')} numpy={np.__version__}")


def test_certify_passes_every_input_a_feasible_plan_starts_with_and_moves_the_rest_onto_the_rows():
    rng = np.random.default_rng(3)
    track, filt = _qp(False), _qp(True)
    N = track.N
    moved = 0
    for k in range(60):
        y = rng.uniform(-1, 1, 3)
        v = rng.uniform(-2, 2, 3)
        n = np.array([1.0, 0.0, 0.0])  # the plane x >= c, c below the vehicle
        if k % 2 == 0:
            # moving away from the plane: Delta u = 0 is a feasible plan (x only grows, the
            # horizon's 1 s keeps z inside the 50 m box), so the hard QP must solve
            v[0] = abs(v[0])
            c = y[0] - rng.uniform(0.2, 1.5)
        else:
            # 1 m/s towards the plane, 0.52-0.65 m from it: only braking at once keeps it (the
            # full +1 m/s^2 brake drops 0.5 m in the 1 s horizon); a first step at -1 m/s^2 drops
            # 0.69 m, so that proposal is not certified and a replacement exists
            v[0] = -1.0
            c = y[0] - rng.uniform(0.52, 0.65)
        u_prev = np.array([0.0, 0.0, 5.0])  # inside the thrust box
        # velocity form (no lag model): z = [r_k - r_{k-1}; v_k - v_{k-1}; y_k], u_prev acting
        z = np.r_[v * 0.1, u_prev * 0.1, y]
        planes = (np.tile(n, (N, 1)), np.full(N, c))
        ybar = np.tile(y + np.array([-3.0, 0, 0]), (N, 1))  # a reference through the plane
        sol = track.solve(z, u_prev, ybar, planes)
        assert sol.status.value == "optimal", f"state {k}: {sol.status.value}; {_solver_context(track)}"
        u0 = u_prev + sol.dU[:3]  # the first input of a feasible plan: certified
        got, ok = filt.certify(z, u_prev, u0, ybar, planes)
        assert ok, f"state {k}: a feasible plan's first input not certified; {_solver_context(filt)}"
        assert np.array_equal(got.dU[:3], u0 - u_prev)
        # the strongest push through the plane
        bad = np.array([-1.0, 0.0, 5.0])  # the box's full -x thrust
        got, ok = filt.certify(z, u_prev, bad, ybar, planes)
        if k % 2 == 1:
            assert not ok and got.status.value in ("optimal", "inaccurate"), f"state {k}: {got.status.value}"
            assert np.all(got.Y[:, 0] >= c - 1e-6)  # the certified replacement's plan keeps every row
            moved += 1
    assert moved == 30


def test_certify_with_a_coupling_checks_the_proposal_at_its_shift_and_re_solves_at_the_chosen_input():
    """``certify(coupling=c)``: the pinned check is the check at z + c(u_target); a step it
    fails is solved at z + c(u_target), then again at z + c(u_0 of that solution)."""
    filt, ref = _qp(True), _qp(True)
    N = filt.N
    n = np.array([1.0, 0.0, 0.0])
    y, u_prev = np.zeros(3), np.array([0.0, 0.0, 5.0])
    ybar = np.tile(y + np.array([-3.0, 0, 0]), (N, 1))
    planes = (np.tile(n, (N, 1)), np.full(N, -0.6))
    z = np.r_[np.array([-1.0, 0, 0]) * 0.1, u_prev * 0.1, y]  # 1 m/s towards the plane 0.6 m away
    ok_input = np.array([1.0, 0.0, 5.0])  # braking at once: certified without a shift
    assert filt.certify(z, u_prev, ok_input, ybar, planes)[1]
    push = np.zeros(9)
    push[3] = -0.05  # a velocity increment towards the plane: the same input is not certified
    sol, ok = filt.certify(z, u_prev, ok_input, ybar, planes, coupling=lambda u: push)
    want, ok_ref = ref.certify(z + push, u_prev, ok_input, ybar, planes)
    assert not ok and not ok_ref and np.array_equal(sol.dU, want.dU)

    def c(u):  # a shift that depends on the input: the re-solve must use the chosen one's
        dz = np.zeros(9)
        dz[3] = 0.05 * float(u[0])
        return dz
    filt2, ref2 = _qp(True), _qp(True)
    bad = np.array([-1.0, 0.0, 5.0])
    sol, ok = filt2.certify(z, u_prev, bad, ybar, planes, coupling=c)
    first, ok_first = ref2.certify(z + c(bad), u_prev, bad, ybar, planes)
    assert not ok_first
    # the second pass: the nearest certified input at the chosen input's shift (no pinned check)
    q_track, Az, lb, ub, lb_t, ub_t, rows, normals, tight, q, _ = ref2._certify_rows(
        z + c(u_prev + first.dU[:3]), u_prev, ybar, planes, None, None, 0.0, 1.0, d=bad - u_prev)
    second = ref2._nearest(q, u_prev, q_track, Az, lb, ub, lb_t, ub_t, rows, normals,
                           None, tight, False, 0.0)
    assert not ok and np.allclose(sol.dU, second.dU, atol=1e-9)
    assert not np.allclose(first.dU, second.dU, atol=1e-6)  # the re-solve moved the plan


def test_the_backup_fallback_applies_the_last_certified_plans_next_inputs_in_turn():
    """``certify(backup=True)``: where no plan keeps the rows, the next input of the last
    certified plan (its continuation after it, the last input held), one further input per
    such step; a new certified plan replaces it."""
    from agents.mpc.condensed import absolute_inputs

    filt = _qp(True)
    N = filt.N
    n = np.array([1.0, 0.0, 0.0])
    y, u_prev = np.zeros(3), np.array([0.0, 0.0, 5.0])
    ybar = np.tile(y + np.array([-3.0, 0, 0]), (N, 1))
    away = (np.tile(n, (N, 1)), np.full(N, -1.0))  # plane 1 m behind, moving away: feasible
    z_ok = np.r_[np.array([1.0, 0, 0]) * 0.1, u_prev * 0.1, y]
    sol, ok = filt.certify(z_ok, u_prev, u_prev, ybar, away, backup=True)
    assert ok
    U = absolute_inputs(u_prev, sol.dU)
    # 3 m/s towards a plane 0.1 m away: no plan keeps it (the brake drops 0.5 m in 1 s)
    close = (np.tile(n, (N, 1)), np.full(N, -0.1))
    z_bad = np.r_[np.array([-3.0, 0, 0]) * 0.1, u_prev * 0.1, y]
    for j in (1, 2, 3):
        got, ok = filt.certify(z_bad, u_prev, u_prev, ybar, close, backup=True)
        assert not ok and got.status.value == "backup", got.status.value
        assert np.allclose(u_prev + got.dU[:3], U[j])
        assert np.allclose(absolute_inputs(u_prev, got.dU)[-1], U[-1])  # the last input held
    got, ok = filt.certify(z_bad, u_prev, u_prev, ybar, close, backup=False)
    assert got.status.value == "soft_fallback"


def test_the_vertical_ramp_bounds_every_certified_plan_and_leaves_the_other_axes_free():
    """``certify(..., ramp_m_s2=r)``: a pinned plan's vertical input of step k stays within k r of
    the proposal, every other plan's within (k + 1) r of u_{k-1}; off (0), the plans are those
    of the QP without it."""
    rng = np.random.default_rng(5)
    filt, plain = _qp(True), _qp(True)
    N, r = filt.N, 1.5
    checked = {True: 0, False: 0}
    for k in range(40):
        y = rng.uniform(-1, 1, 3)
        v = rng.uniform(-2, 2, 3)
        v[0] = -1.0 if k % 2 else abs(v[0])
        c = y[0] - (rng.uniform(0.52, 0.65) if k % 2 else rng.uniform(0.2, 1.5))
        u_prev = np.array([0.0, 0.0, rng.uniform(-6.0, 8.0)])
        z = np.r_[v * 0.1, u_prev * 0.1, y]
        planes = (np.tile([1.0, 0.0, 0.0], (N, 1)), np.full(N, c))
        ybar = np.tile(y + np.array([-3.0, 0, 6.0]), (N, 1))  # pulls up: the tracking cost wants a jump
        target = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), u_prev[2] + rng.uniform(-3, 3)])
        target[2] = min(max(target[2], -7.81), 10.19)
        got, ok = filt.certify(z, u_prev, target, ybar, planes, ramp_m_s2=r)
        if got.status.value not in ("optimal", "inaccurate"):
            continue
        U = u_prev + np.cumsum(got.dU.reshape(N, 3), axis=0)
        steps = np.arange(N)
        if ok:
            assert np.array_equal(U[0], u_prev + (target - u_prev))
            assert np.all(np.abs(U[:, 2] - U[0, 2]) <= steps * r + 1e-6), f"state {k}"
        else:
            assert np.all(np.abs(U[:, 2] - u_prev[2]) <= (steps + 1) * r + 1e-6), f"state {k}"
        checked[ok] += 1
        off, ok_off = filt.certify(z, u_prev, target, ybar, planes, ramp_m_s2=0.0)
        ref, ok_ref = plain.certify(z, u_prev, target, ybar, planes)
        assert ok_off == ok_ref and np.allclose(off.dU, ref.dU, atol=1e-9)
    assert checked[True] > 5 and checked[False] > 5, checked


def test_the_qp_refuses_a_state_of_the_wrong_size():
    with pytest.raises(ValueError, match="z must be"):
        _qp(False).solve(np.zeros(6), np.zeros(3), np.zeros((10, 3)), None)


def test_the_env_appends_the_paper_observation_to_the_rl_layout():
    kw = dict(random_mission=True, observation="rl", normalize_actions=True)
    both = gym.make("WaypointQuad-v0", **kw, append_paper_observation=True)
    rl = gym.make("WaypointQuad-v0", **kw)
    paper = gym.make("WaypointQuad-v0", **{**kw, "observation": "paper"})
    o_both, _ = both.reset(seed=5)
    o_rl, _ = rl.reset(seed=5)
    o_paper, _ = paper.reset(seed=5)
    n_rl = ob.obs_dim(8, "rl")
    assert both.observation_space.shape == (n_rl + ob.obs_dim(8, "paper"),)
    assert np.array_equal(o_both[:n_rl], o_rl) and np.array_equal(o_both[n_rl:], o_paper)
    a = np.array([0.2, -0.1, 0.3], dtype=np.float32)
    for e in (both, rl, paper):
        e.step(a)
    o_both, *_ = both.step(a)
    o_paper, *_ = paper.step(a)
    assert np.array_equal(o_both[n_rl:], o_paper)
    with pytest.raises(ConfigError, match="already is it"):
        gym.make("WaypointQuad-v0", append_paper_observation=True)
    with pytest.raises(ConfigError, match="append_paper_observation"):
        both.reset(options={"append_paper_observation": False})


def test_a_learned_policy_reads_its_part_only_under_the_filter():
    ppo = LearnedAgent.load("results/ppo/seed3")
    env = gym.make("WaypointQuad-v0", **ppo.env_overrides, append_paper_observation=True, random_mission=True)
    with pytest.raises(ConfigError, match="SafetyFilter"):
        ppo.for_env(env)
    f = SafetyFilter.for_env(ppo.for_env(env, policy_part=True), env)
    obs, _ = env.reset(seed=100000)
    a, _ = f.predict(obs)
    assert a.shape == (3,) and np.all(np.abs(a) <= 1.0)
    with pytest.raises(ValueError, match="entries per vehicle"):
        f.predict(obs[:-1])
    with pytest.raises(ConfigError, match="append_paper_observation=True"):
        SafetyFilter.for_env(ppo, gym.make("WaypointQuad-v0", **ppo.env_overrides))


def test_filter_specs_and_configs_are_checked():
    s = AgentSpec.parse("filtered[margin_m=0.02,fallback=nearest]:velocity")
    assert s.kind == "filtered" and s.inner.kind == "callable" and dict(s.options) == {"margin_m": 0.02,
                                                                                        "fallback": "nearest"}
    assert AgentSpec.parse("filtered:results/ppo/seed3").inner.kind == "learned"
    assert make_agent_factory("filtered:results/ppo/seed3").env_overrides["append_paper_observation"] is True
    assert "append_paper_observation" not in make_agent_factory("filtered:velocity").env_overrides
    with pytest.raises(ConfigError, match="inside a filter"):
        AgentSpec.parse("filtered:filtered:velocity")
    with pytest.raises(ConfigError, match="unknown keys"):
        AgentSpec.parse("filtered[margn=1]:velocity")
    with pytest.raises(ConfigError, match="key=value"):
        AgentSpec.parse("filtered[margin_m]:velocity")
    for bad, msg in (({"authority": 0}, "authority"), ({"margin_m": -1}, "margin_m"),
                     ({"fallback": "hope"}, "fallback"), ({"regularization": float("nan")}, "regularization"),
                     ({"activation_radius_m": 0}, "activation_radius_m"),
                     ({"vertical_ramp_n": -1.0}, "vertical_ramp_n"), ({"vertical_ramp_n": "fast"}, "vertical_ramp_n"),
                     ({"handover_steps": -1}, "handover_steps"), ({"handover_steps": 2.5}, "handover_steps"),
                     ({"stall_refusals": -1}, "stall_refusals"), ({"stall_refusals": True}, "stall_refusals"),
                     ({"stall_takeover_steps": 0}, "stall_takeover_steps"),
                     ({"stall_speed_m_s": 0}, "stall_speed_m_s"),
                     ({"stall_closing_m_s": -1.0}, "stall_closing_m_s"),
                     ({"stall_in_hold": "no"}, "stall_in_hold"),
                     ({"stall_hold_handback_steps": -1}, "stall_hold_handback_steps"),
                     ({"stall_handback_clear": 1}, "stall_handback_clear"),
                     ({"guard_braking_fraction": 1.5}, "guard_braking_fraction"),
                     ({"magnitude_coupling": True}, "magnitude_coupling"),
                     ({"fallback_slack_weight": 0}, "fallback_slack_weight"),
                     ({"margin_cap_m": 0}, "margin_cap_m"), ({"margin_cap_m": "big"}, "margin_cap_m"),
                     ({"fallback_slack_weight": True}, "fallback_slack_weight")):
        with pytest.raises(ConfigError, match=msg):
            FilterConfig.from_dict(bad)
    assert FilterConfig.from_dict({"magnitude_coupling": False}).magnitude_coupling == "off"  # YAML's `off`
    env = gym.make("WaypointQuad-v0", **BLOCKED)
    with pytest.raises(ConfigError, match="predict"):
        SafetyFilter(object(), env.unwrapped.config)
    with pytest.raises(ConfigError, match="lag model"):  # the coupling shifts the lag state
        SafetyFilter.for_env(VelocityTrackingAgent(env), env, filter={"magnitude_coupling": "replacement"},
                             lag_model=False)


def test_the_evaluation_records_the_filter_diagnostics(tmp_path):
    from experiments.evaluation.runner import evaluate

    sf = tmp_path / "s.yaml"
    sf.write_text("base_config: null\nagent: mpc\nseeds: [0]\naxes:\n  m:\n    - label: blocked\n      env: "
                  + repr({k: v for k, v in BLOCKED.items() if k != "dtype"}).replace("'", '"') + "\n")
    filtered = evaluate(str(sf), "filtered:velocity", progress=False)
    plain = evaluate(str(sf), "velocity", progress=False)
    m = filtered[0].metrics
    assert m["filter_intervention_steps"] > 0 and not m["collision"]
    assert filtered[0].marked is not None and filtered[0].marked.sum() == m["filter_intervention_steps"]
    assert np.isnan(plain[0].metrics["filter_intervention_steps"]) and plain[0].marked is None


def test_training_with_the_filter_stores_the_applied_action_and_its_log_probability():
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from experiments.training.filtered import FilteredVecEnv, StoreFilteredActions
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    kw = {k: v for k, v in BLOCKED.items() if k != "dtype"}
    venv = FilteredVecEnv(WaypointQuadSB3VecEnv(4, observation="rl", normalize_actions=True,
                                                append_paper_observation=True, **kw))
    assert venv.observation_space.shape == (ob.obs_dim(8, "rl"),)
    seen: list = []

    class Record(BaseCallback):  # after StoreFilteredActions: what the buffer will receive
        def _on_step(self) -> bool:
            n = self.model.rollout_buffer.pos
            for i, info in enumerate(self.locals["infos"]):
                if info["filter_intervened"]:  # the applied action's log-probability, sampling policy
                    a = torch.as_tensor(info["filtered_action"][None], dtype=torch.float32)
                    with torch.no_grad():
                        _, lp, _ = self.model.policy.evaluate_actions(self.locals["obs_tensor"][i:i + 1], a)
                    seen.append((n, i, info["filtered_action"].copy(), lp.item()))
                if "terminal_observation" in info:
                    assert info["terminal_observation"].shape == venv.observation_space.shape
            return True

    torch.manual_seed(0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(64 * 4, callback=CallbackList([StoreFilteredActions(), Record()]))
    assert venv.interventions > 0 and seen  # the blind start flies at the box: the filter acts
    buf = model.rollout_buffer  # the one rollout of 4 x 64 steps, flattened env-major by the update
    assert buf.actions.shape == (4 * 64, 3)
    for n, i, applied, lp in seen:
        k = i * 64 + n
        assert np.allclose(buf.actions[k], applied)
        assert np.isclose(lp, np.asarray(buf.log_probs[k]).item(), atol=1e-5)


def test_a_filtered_rl3_policy_reads_the_rl3_prefix_while_the_filter_sees_every_observed_obstacle():
    from experiments.evaluation.scenarios import Scenario

    factory = make_agent_factory("filtered:results/courses/ppo/seed0")
    assert "observed_obstacles" not in factory.env_overrides  # the scenario's slots stay
    course = dict(course_difficulty="hard", max_obstacles=16, initial_position_noise_m=0.2)
    env8 = gym.make("WaypointQuad-v0", config="paper", **course, observed_obstacles=8, **factory.env_overrides)
    f = factory(env8, Scenario(labels={"mission": "hard"}, seed=900200))
    assert isinstance(f, SafetyFilter) and f.mpc.slots == 8
    assert f.policy_dim == ob.obs_dim(8, "rl", 1)  # rl@3's entries, the prefix of rl@4
    ppo = LearnedAgent.load("results/courses/ppo/seed0")
    env1 = gym.make("WaypointQuad-v0", config="paper", **course, **ppo.env_overrides)
    o8, _ = env8.reset(seed=900200)
    o1, _ = env1.reset(seed=900200)
    assert np.array_equal(o8[:f.policy_dim], o1)
    f.reset()
    f.predict(o8)
    assert np.array_equal(f.last_proposals[0], ppo.for_env(env1).predict(o1)[0])


def test_training_collisions_are_counted_from_the_training_envs_infos():
    from experiments.training.filtered import TrainingCollisions
    from experiments.training.train import _training_env

    kw = {k: v for k, v in BLOCKED.items() if k != "dtype"}
    venv = _training_env(None, False, {**kw, "terminate_on_collision": True, "normalize_actions": True},
                         2, 0, None, 0.99)
    venv.reset()
    counter = TrainingCollisions()
    for _ in range(60):  # full +x thrust: straight into the box
        _, _, dones, infos = venv.step(np.tile([1.0, 0.0, 0.0], (2, 1)))
        counter.locals = {"dones": dones, "infos": infos}
        counter._on_step()
    assert counter.episodes >= 2 and counter.collided == counter.episodes


def test_the_trace_prints_every_step_with_the_models_error_and_the_checks_of_infeasible_steps(tmp_path):
    """experiments.studies.filter_trace on a box across the leg with the obstacle-blind tracker
    under the filter: a row per step, changed steps marked, the design model's one-step error
    finite, and the rows of no certified plan carry the two checks (the QP itself is left
    unchanged: the wrapped certify is restored afterwards)."""
    import yaml

    from experiments.studies.filter_trace import trace

    f = tmp_path / "blocked.yaml"
    f.write_text(yaml.safe_dump({"base_config": str(Path("configs/paper.yaml").resolve()), "axes": {"leg": [
        {"label": "blocked", "env": {"waypoints_m": BLOCKED["waypoints"], "reference_speed_m_s": 3.0,
                                     "time_limit_s": 12, "obstacle": BLOCKED["obstacle"]}}]}}))
    before = CondensedMPC.certify
    lines = trace(str(f), "blocked", 0, "filtered:velocity", 0, 60)
    assert CondensedMPC.certify is before
    rows = [line.split(" | ") for line in lines if line.startswith("| ") and line[2].isdigit()]
    assert [int(r[0][2:]) for r in rows] == list(range(len(rows))) and len(rows) == 61
    for r in rows:
        for col in (9, 10):  # the design model's error, then with the magnitude coupling
            err = np.array(r[col].strip("[]").split(), dtype=float)
            assert err.shape == (3,) and np.all(np.isfinite(err))
        if r[8] in ("soft_fallback", "hold_fallback"):
            assert "feasible without obstacle rows" in r[11]
            # the last plan, shifted, breaks rows here (else its own shift would have been certified)
            assert "last plan breaks: obstacle 0 steps" in r[11] or int(r[0][2:]) == 0
        else:
            assert r[11].strip(" |") == ""
    assert any(r[7] == "yes" for r in rows)  # the filter changed the blind tracker somewhere
    with pytest.raises(SystemExit, match="not a filtered agent"):
        trace(str(f), "blocked", 0, "velocity")


def test_a_later_tuning_grid_scores_both_sets_and_names_the_chosen_variant(tmp_path, monkeypatch):
    """experiments.studies.safety_filter.later_grid with the evaluation stubbed: every agent on
    both sets, the rule over the two sets' missions together, the file it writes."""
    from experiments.evaluation.runner import Episode
    from experiments.studies import safety_filter as study

    def fake(path, spec, **kw):
        # variant "b" collides once on the stress set; "a" (the defaults) never
        hit = "vertical_ramp_n=1" in spec and "stress" in path
        m = {"collision": False, "waypoints_reached": 3, "n_waypoints": 3, "steps": 10,
             "filter_intervention_steps": 1, "filter_infeasible_steps": 0, "compute_median_ms": 0.1,
             "position_box_violations": 0, "held_last_waypoint": True}
        eps = [Episode(None, dict(m), np.zeros((1, 3)), np.zeros(0, bool), None) for _ in range(3)]
        if hit:
            eps[0].metrics["collision"] = True
        return eps

    monkeypatch.setattr(study, "evaluate", fake)
    monkeypatch.setitem(study.GRIDS, "t", ("test grid", [("a", {"vertical_ramp_n": 0.0}),
                                                         ("b", {"vertical_ramp_n": 1.0})]))
    assert study.later_grid("t", tmp_path, "results/ppo/seed3", 3, 1) == 0
    text = (tmp_path / "tuning_t.md").read_text()
    assert "# The safety filter's test grid" in text and "--grid t" in text
    assert "**a** (0 collided" in text and "the filter defaults to it" in text
    assert "| b | 1 | 1 | 6 |" in text  # 1 collided, 1 failed, 6 changed steps over both sets
    assert text.count("stress set (200)") == 4 and text.count("tuning set (300)") == 4


def test_a_grid_on_the_course_tuning_set_flies_its_own_set_and_policy(tmp_path, monkeypatch):
    """``--grid courses`` (GRID_SETS): one set, the course policy, the rule over that set."""
    from experiments.evaluation.runner import Episode
    from experiments.studies import safety_filter as study

    flown = []

    def fake(path, spec, **kw):
        flown.append((path, spec))
        m = {"collision": "margin_m=0.02" not in spec and spec.startswith("filtered"),
             "waypoints_reached": 3, "n_waypoints": 3, "steps": 10, "filter_intervention_steps": 1,
             "filter_infeasible_steps": 0, "compute_median_ms": 0.1, "position_box_violations": 0,
             "held_last_waypoint": True}
        return [Episode(None, dict(m), np.zeros((1, 3)), np.zeros(0, bool), None)]

    monkeypatch.setattr(study, "evaluate", fake)
    monkeypatch.setitem(study.GRIDS, "t", ("test grid", [("a", {}), ("b", {"margin_m": 0.02})]))
    monkeypatch.setitem(study.GRID_SETS, "t", study.GRID_SETS["courses"])
    assert study.later_grid("t", tmp_path, "results/courses/ppo_rl4/seed0", 0, 1) == 0
    assert {p for p, _ in flown} == {study.COURSES}
    assert (study.COURSES, "filtered[margin_m=0.02]:results/courses/ppo_rl4/seed0") in flown
    text = (tmp_path / "tuning_t.md").read_text()
    assert "over the set" in text and "**b** (0 collided" in text and "of 200 missions" in text
    assert "NOT the default" in text  # b changes the tube (0.05 m)
    # a set with a runs folder of its own flies that folder's chosen run there, the others the run given
    flown.clear()
    monkeypatch.setitem(study.GRID_SETS, "t", study.GRID_SETS["final"])
    assert study.later_grid("t", tmp_path, "results/ppo/seed3", 3, 1) == 0
    assert ("filtered[margin_m=0.02]:results/courses/ppo_rl4/seed0" in {sp for p, sp in flown if p == study.COURSES})
    assert {sp for p, sp in flown if p == study.TUNE} == {"results/ppo/seed3", "mpc", "filtered[]:results/ppo/seed3",
                                                          "filtered[margin_m=0.02]:results/ppo/seed3"}
    assert "over all 3 sets" in (tmp_path / "tuning_t.md").read_text()


def test_the_collision_tally_traces_each_collided_mission_and_reads_its_onset(tmp_path, monkeypatch):
    """filter_trace.collisions: a row per collided mission of an episodes.csv, flown again (a
    mission that does not collide again says so); the onset of the last run of fallback steps
    before the entry, and whether the last plan broke rows from the measured state only (the
    one-step error) or from the predicted state too (rows that changed)."""
    import yaml

    from experiments.studies import filter_trace

    f = tmp_path / "blocked.yaml"
    f.write_text(yaml.safe_dump({"base_config": str(Path("configs/paper.yaml").resolve()),
                                 "seeds": {"start": 0, "count": 2}, "axes": {"leg": [
        {"label": "blocked", "env": {"waypoints_m": BLOCKED["waypoints"], "reference_speed_m_s": 3.0,
                                     "time_limit_s": 12, "obstacle": BLOCKED["obstacle"]}}]}}))
    csv = tmp_path / "episodes.csv"
    csv.write_text("leg,seed,collision\nblocked,0,yes\nblocked,1,no\n")
    safe = filter_trace.collisions(str(f), str(csv), "filtered:velocity")  # flown: it keeps out
    assert len([r for r in safe if r.startswith("| blocked")]) == 1
    assert "no collision when flown again" in safe[-1]

    def row(k, status, checks=""):
        return (f"| {k} | 0.{9 - k} | 2.0 | 1.0 | 3 | [0 0 9] | [0 0 9] | yes | {status} | [0 0 0] | [0 0 0] "
                f"| {checks} |")

    def fake(scenarios, label, seed, spec, first=0, last=10**9):
        broke = ("last plan breaks: obstacle 0 steps 2-2 (0.12) (from the predicted state: "
                 + ("none)" if seed == 0 else "obstacle 0 steps 1-1 (0.05))"))
        return [row(0, "soft_fallback", "x"), row(1, "optimal"), row(2, "soft_fallback", broke),
                row(3, "soft_fallback", "y"), "\nInside an obstacle after step 3."]

    monkeypatch.setattr(filter_trace, "trace", fake)
    csv.write_text("leg,seed,collision\nblocked,0,yes\nblocked,1,yes\n")
    rows = [r for r in filter_trace.collisions(str(f), str(csv), "filtered:velocity") if r.startswith("| blocked")]
    assert rows[0].startswith("| blocked | 0 | 2 | 1 | 0.7 | 2.0 |") and rows[0].endswith("| the one-step error |")
    assert rows[1].startswith("| blocked | 1 | 2 | 1 |") and rows[1].endswith("| rows that changed |")


def test_the_tube_tightens_step_i_by_i_margins_up_to_its_cap():
    """``certify``'s tube: the obstacle rows of step i = 1..N tightened by i margin_m, the
    terminal rows by (N + 1) margin_m, each at most ``margin_cap_m``; -inf bounds stay."""
    qp = CondensedMPC(MPCConfig(horizon=10, solver="daqp", avoidance="predictive"), 0.1, 1.0, 9.81,
                      np.full(3, -50.0), np.full(3, 50.0), np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]),
                      cost="filter", terminal=True)
    N = qp.N
    z, u_prev, ybar = np.r_[np.zeros(6), np.zeros(3)], np.zeros(3), np.zeros((N, 3))
    planes = (np.tile([1.0, 0.0, 0.0], (N, 1)), np.full(N, -2.0))
    term = (np.array([1.0, 0.0, 0.0]), -2.0, 1.0, 3.0)
    for cap, want_obs, want_term in ((np.inf, 0.05 * np.arange(1, N + 1), 0.05 * (N + 1)),
                                     (0.3, np.minimum(0.05 * np.arange(1, N + 1), 0.3), 0.3)):
        out = qp._certify_rows(z, u_prev, ybar, planes, term, np.zeros(3), 0.05, 1.0, cap)
        lb, lb_t = out[2], out[4]
        o0, i0, t0 = qp._obs0, qp._inp0, qp._term0
        np.testing.assert_allclose(lb_t[o0:i0] - lb[o0:i0], want_obs, atol=1e-12)
        np.testing.assert_allclose(lb_t[t0:] - lb[t0:], want_term, atol=1e-12)
        assert np.array_equal(lb_t[:o0], lb[:o0])  # the position box untouched


@pytest.mark.parametrize("margin_m, authority", [(0.0, 1.0), (0.05, 1.0), (0.05, 0.8), (0.0, 0.6)])
def test_the_compiled_certify_vectors_repeat_the_numpy_arithmetic_bit_for_bit(margin_m, authority):
    """``_certify_vectors`` (one compiled pass) against the numpy it replaced, element by element:
    the tube, the authority's narrowing, the pinned bounds and cost, the inside test; on bounds
    holding infinities, -0.0 and values on the input rows' edges."""
    from agents.mpc.condensed import _EMPTY, _certify_vectors
    rng = np.random.default_rng(7)
    qp = CondensedMPC(MPCConfig(horizon=10, solver="daqp", avoidance="predictive"), 0.1, 1.0, 9.81,
                      np.full(3, -50.0), np.full(3, 50.0), np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]),
                      terminal=True, n_obstacles=2, cost="filter")
    i0, o0, t0 = qp._inp0, qp._obs0, qp._term0
    assert t0 < qp.A_hard.shape[0]  # terminal rows present
    n, nq = qp.A_hard.shape[0], 3 * qp.N
    for trial in range(40):
        lb, ub = rng.normal(size=n), rng.normal(size=n) + 3.0
        lb[rng.random(n) < 0.2] = -1e30
        ub[rng.random(n) < 0.2] = 1e30
        lb[rng.random(n) < 0.1] = -0.0
        q_track, w = rng.normal(size=nq), float(rng.random())
        d = rng.normal(size=3)
        if trial % 4 == 1:
            d = lb[i0:i0 + 3].copy()  # on the edge
        elif trial % 4 == 2:
            d = ub[i0:i0 + 3] + 1.0  # outside
        # the numpy of before
        tube, term = qp._tube(margin_m, np.inf) if margin_m > 0 else (_EMPTY, 0.0)
        lb_r, ub_r = lb.copy(), ub.copy()
        if margin_m > 0:
            lb_r[o0:i0] += tube
            lb_r[t0:] += term
        du = _EMPTY
        if authority < 1.0:
            du = 0.5 * (1.0 - authority) * (qp.umax_N[3:] - qp.umin_N[3:])
            lb_r[i0 + 3:i0 + nq] += du
            ub_r[i0 + 3:i0 + nq] -= du
        lo, hi = lb_r[i0:i0 + 3], ub_r[i0:i0 + 3]
        inside_r = bool(np.all(d >= lo - 1e-12) and np.all(d <= hi + 1e-12))
        q_r = w * q_track
        q_r[:3] -= 2.0 * d
        lb_pr, ub_pr = lb_r.copy(), ub_r.copy()
        lb_pr[i0:i0 + 3] = ub_pr[i0:i0 + 3] = np.minimum(np.maximum(d, lo), hi)
        out = [np.empty(n) for _ in range(4)] + [np.empty(nq)]
        inside = _certify_vectors(lb, ub, q_track, w, d, tube, term, du, o0, i0, t0, *out)
        assert inside == inside_r
        for got, want in zip(out, (lb_r, ub_r, lb_pr, ub_pr, q_r)):
            assert got.tobytes() == want.tobytes()  # to the bit, the sign of zero included


class _Push:
    """A policy that pushes along +x at hover thrust whatever it sees (N, frame G): past the
    box of ``BLOCKED`` and past its last waypoint (1 m/s^2 for the whole episode)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile([1.0, 0.0, 9.81], (np.atleast_2d(obs).shape[0], 1)), state


def _fly_push(env, options):
    f = SafetyFilter.for_env(_Push(), env, filter=options)
    inside, _, _, reached = _fly(env, f)
    return inside, reached, f.diagnostics(0)


def test_the_stall_rule_hands_the_steps_to_the_mpc_after_repeated_refusals():
    """``stall_refusals``: after that many refused proposals on one waypoint the MPC's own step
    flies (``filter_takeover_steps``) until the waypoint changes or for ``stall_takeover_steps``;
    the pushing policy alone (under the filter) passes the box and overshoots the last waypoint,
    the MPC's takeover reaches it."""
    env = gym.make("WaypointQuad-v0", **BLOCKED)
    assert not env.unwrapped.config.normalize_actions  # _Push proposes thrust in N
    inside, reached, d = _fly_push(env, {"stall_refusals": 0})
    assert inside == 0 and not reached and d["filter_takeover_steps"] == 0
    assert d["filter_intervention_steps"] >= 3  # refusals the rule below counts
    R = {"stall_refusals": 3, "stall_hold_handback_steps": 0}  # the rule without the hold's hand-back
    inside, reached, d = _fly_push(env, R)
    assert inside == 0 and reached
    # the last waypoint never changes: one takeover, to its cap, all of it changed steps
    assert d["filter_takeover_steps"] == 100 <= d["filter_intervention_steps"]
    _, _, d = _fly_push(env, {**R, "stall_takeover_steps": 10})
    assert d["filter_takeover_steps"] > 10 and d["filter_takeover_steps"] % 10 == 0  # the count restarts
    # refusals counted only below a speed: none at 0.05 m/s (the push starts from rest, but
    # the first refusal comes at speed), as many as without the condition at 100 m/s
    assert _fly_push(env, {**R, "stall_speed_m_s": 0.05})[2]["filter_takeover_steps"] == 0
    assert _fly_push(env, {**R, "stall_speed_m_s": 100.0})[2]["filter_takeover_steps"] == 100
    # refusals counted only while closing on the waypoint below a speed: the push's refusals all
    # come while it closes on the waypoint faster than 0.5 m/s, so none counts; at 100 m/s all do
    assert _fly_push(env, {**R, "stall_closing_m_s": 0.5})[2]["filter_takeover_steps"] == 0
    assert _fly_push(env, {**R, "stall_closing_m_s": 100.0})[2]["filter_takeover_steps"] == 100
    # the hand-back: the takeover ends once 3 proposals in a row would pass; the push, handed back,
    # overshoots again (never: as without)
    inside, reached, d = _fly_push(env, {**R, "stall_handback_steps": 3})
    assert inside == 0 and not reached and 3 <= d["filter_takeover_steps"] < 100
    assert _fly_push(env, {**R, "stall_handback_steps": 1000})[2]["filter_takeover_steps"] == 100
    # off once the last waypoint is reached: the takeover that reached it ends there
    inside, reached, off = _fly_push(env, {**R, "stall_in_hold": False})
    assert inside == 0 and reached and 0 < off["filter_takeover_steps"] < 100
    # handed back in the hold only: the takeover that reached the waypoint runs on until 3
    # proposals in a row would pass (so at least 3 steps past the hold's start), not to its cap;
    # never handed back (1000): to the cap, as without
    inside, reached, d = _fly_push(env, {**R, "stall_hold_handback_steps": 3})
    assert inside == 0 and reached
    assert off["filter_takeover_steps"] + 3 <= d["filter_takeover_steps"] < 100
    assert _fly_push(env, {**R, "stall_hold_handback_steps": 1000}
                     )[2]["filter_takeover_steps"] == 100
    # handed back once no obstacle is active: the takeover ends short of its cap, the waypoint reached
    inside, reached, d = _fly_push(env, {**R, "stall_handback_clear": True})
    assert inside == 0 and reached and 0 < d["filter_takeover_steps"] < 100
    # the default hands back in the hold (after 5 passing proposals): short of the cap, reached
    inside, reached, d = _fly_push(env, {"stall_refusals": 3})
    assert inside == 0 and reached and off["filter_takeover_steps"] + 5 <= d["filter_takeover_steps"] < 100


def test_admits_is_certifys_pinned_check_alone():
    """``CondensedMPC.admits``: whether ``certify`` would pass the proposal, on states near and far
    from a plane, with the tube (the stall rule's hand-back asks it during a takeover)."""
    cfg = MPCConfig(horizon=10, solver="daqp", avoidance="predictive")
    args = (cfg, 0.1, 1.0, 9.81, np.full(3, -50.0), np.full(3, 50.0), np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]))
    ask, cert = CondensedMPC(*args, cost="filter"), CondensedMPC(*args, cost="filter")
    rng = np.random.default_rng(11)
    N, seen = ask.N, set()
    for k in range(60):
        y, v = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        v[0] = -abs(v[0]) - 0.5
        c = y[0] - rng.uniform(0.1, 2.0)
        u_prev = np.array([0.0, 0.0, 5.0])
        z = np.r_[v * 0.1, u_prev * 0.1, y]
        planes = (np.tile([1.0, 0.0, 0.0], (N, 1)), np.full(N, c))
        ybar = np.tile(y + np.array([-3.0, 0, 0]), (N, 1))
        u = u_prev + rng.uniform(-2, 2, 3)
        got = ask.admits(z, u_prev, u, ybar, planes, margin_m=0.05)
        assert got == cert.certify(z, u_prev, u, ybar, planes, margin_m=0.05)[1], k
        seen.add(got)
    assert seen == {True, False}


def test_track_on_a_filter_qp_solves_the_mpcs_own_qp():
    """``CondensedMPC.track``: eq. (36)'s QP over the MPC's rows on a filter-cost QP, the same
    plan as the tracking QP's ``solve`` (hard, alternatives and softened steps alike)."""
    cfg = MPCConfig(horizon=10, solver="daqp", avoidance="predictive")
    args = (cfg, 0.1, 1.0, 9.81, np.full(3, -50.0), np.full(3, 50.0), np.array([-1.0, -1, 2]), np.array([1.0, 1, 20]))
    track = CondensedMPC(*args, cost="tracking")
    filt = CondensedMPC(*args, cost="filter", soft_cost="tracking")
    rng = np.random.default_rng(5)
    N, statuses = track.N, set()
    for k in range(40):
        y, v = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        v[0] = -abs(v[0]) - 1.0  # towards the plane x >= c, some states too close to keep it
        c = y[0] - rng.uniform(0.1, 1.5)
        u_prev = np.array([0.0, 0.0, 5.0])
        z = np.r_[v * 0.1, u_prev * 0.1, y]
        planes = (np.tile([1.0, 0.0, 0.0], (N, 1)), np.full(N, c))
        ybar = np.tile(y + np.array([-3.0, 0, 0]), (N, 1))
        before = filt._backup
        a, b = track.solve(z, u_prev, ybar, planes), filt.track(z, u_prev, ybar, planes)
        assert a.status == b.status and np.allclose(a.dU, b.dU, atol=1e-9, rtol=0), k
        statuses.add(a.status.value)
        # a plan that keeps the rows is the backup from now on; a softened one leaves it
        if b.status.value == "optimal":
            assert filt._backup is not None and filt._backup[1] is b.dU and filt._backup[2] == 0
        else:
            assert filt._backup is before
    assert {"optimal", "soft_fallback"} <= statuses, statuses
    # a filter QP whose own softened step has the filter's cost (fallback "nearest") tracks the same
    near = CondensedMPC(*args, cost="filter", soft_cost="filter")
    track = CondensedMPC(*args, cost="tracking")
    rng = np.random.default_rng(5)
    for k in range(40):
        y, v = rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
        v[0] = -abs(v[0]) - 1.0
        c = y[0] - rng.uniform(0.1, 1.5)
        z = np.r_[v * 0.1, u_prev * 0.1, y]
        planes = (np.tile([1.0, 0.0, 0.0], (N, 1)), np.full(N, c))
        ybar = np.tile(y + np.array([-3.0, 0, 0]), (N, 1))
        a, b = track.solve(z, u_prev, ybar, planes), near.track(z, u_prev, ybar, planes)
        assert a.status == b.status and np.allclose(a.dU, b.dU, atol=1e-9, rtol=0), k


def test_a_grid_reads_the_defaults_rows_from_the_grid_that_flew_them(tmp_path):
    """``DEFAULT_IN``: the shipped ``tuning_stall_closing.md`` gives the defaults' per-set rows and
    rule key, which the rule then ranks with the grid's own variants; a missing or foreign file
    is an error that names it."""
    from experiments.studies.safety_filter import AFTER_STALL, DEFAULT_IN, _default_rows, chosen

    src = Path(__file__).resolve().parents[1] / "results/safety_filter" / f"tuning_{DEFAULT_IN['stall_hold']}.md"
    rows, key, label = _default_rows(src)
    assert len(rows) == 4 and all(r.startswith("| PPO under the filter: the defaults") for r in rows)
    assert label.startswith("the defaults") and all(isinstance(k, int) for k in key)
    worse = ((key[0] + 1, key[1], key[2] - 1), "a variant", {"stall_in_hold": False})
    assert chosen([(key, label, dict(AFTER_STALL)), worse])[0][1] == label  # fewer collided wins
    with pytest.raises(SystemExit, match="missing"):
        _default_rows(tmp_path / "tuning_none.md")
    (tmp_path / "other.md").write_text("| variant | collided |\n")
    with pytest.raises(SystemExit, match="no rows of the defaults"):
        _default_rows(tmp_path / "other.md")


def test_the_filter_penalty_charges_each_step_the_squared_change_of_its_action():
    from experiments.training.filtered import FilteredVecEnv
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    kw = {k: v for k, v in BLOCKED.items() if k != "dtype"}

    def make(penalty):
        env = FilteredVecEnv(WaypointQuadSB3VecEnv(2, observation="rl", normalize_actions=True,
                                                   append_paper_observation=True, **kw), penalty=penalty)
        env.seed(3)
        env.reset()
        return env

    plain, charged = make(0.0), make(0.7)
    seen_changed = seen_passed = 0
    for k in range(40):  # full +x thrust, then hover: straight at the box, the filter refuses
        act = np.tile([1.0, 0.0, 0.0] if k < 30 else [0.0, 0.0, 0.0], (2, 1)).astype(np.float32)
        _, r0, _, i0 = plain.step(act)
        _, r1, _, i1 = charged.step(act)
        for a, b in zip(i0, i1):
            assert np.array_equal(a["filtered_action"], b["filtered_action"])  # the same flight
        change = np.array([((b["filtered_action"] - act[j]) ** 2).sum() for j, b in enumerate(i1)])
        assert np.allclose(r0 - r1, 0.7 * change, rtol=1e-5, atol=1e-5)
        changed = np.array([b["filter_intervened"] for b in i1])
        assert np.all(change[~changed] == 0.0)
        seen_changed += int(changed.sum())
        seen_passed += int((~changed).sum())
    assert seen_changed > 0 and seen_passed > 0


def test_validation_under_the_filter_keeps_a_blind_policy_out_of_the_box_and_counts_its_changes():
    from experiments.training.train import validate_policy
    from wpmpc_gym.sb3 import WaypointQuadSB3VecEnv

    kw = {k: v for k, v in BLOCKED.items() if k != "dtype"}

    class Blind:  # full +x thrust: into the box on BLOCKED's leg
        def predict(self, obs, deterministic=True):
            return np.tile([1.0, 0.0, 0.0], (len(obs), 1)).astype(np.float32), None

    def make_env(n, **extra):
        return WaypointQuadSB3VecEnv(n, observation="rl", normalize_actions=True, **{**kw, **extra})

    alone = validate_policy(Blind(), None, make_env, 0, 2)
    under = validate_policy(Blind(), None, make_env, 0, 2, safety_filter={})
    assert alone["collided"] == 1.0 and "changed" not in alone
    assert under["collided"] == 0.0 and 0.0 < under["changed"] <= 1.0


def test_a_run_started_from_a_trained_run_holds_its_policy_and_normalization():
    import pickle

    from stable_baselines3 import PPO

    from experiments.training.options import TrainingOptions
    from experiments.training.train import _training_env, start_from
    from wpmpc_gym.config import env_config

    env_kw = dict(random_mission=True, observation="rl", normalize_actions=True, dtype="float32")
    norm = {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0, "clip_reward": 1000.0}
    arch = {"net_arch": {"pi": [64, 64], "vf": [128, 128]}}

    def new(arch=arch, n=norm, **over):
        venv = _training_env("paper", False, {**env_kw, **over}, 2, 0, n, 0.995)
        return PPO("MlpPolicy", venv, n_steps=8, batch_size=8, seed=0, device="cpu", policy_kwargs=arch), venv

    model, venv = new()
    rec = start_from(model, venv, "results/ppo/seed3", "PPO", env_config("paper", **env_kw))
    assert rec["run"] == "results/ppo/seed3" and rec["env_steps"] > 0
    src = PPO.load("results/ppo/seed3/model.zip", device="cpu")
    for k, v in src.policy.state_dict().items():
        assert np.array_equal(model.policy.state_dict()[k].numpy(), v.numpy()), k
    with open("results/ppo/seed3/vecnormalize.pkl", "rb") as fh:
        saved = pickle.load(fh)
    assert np.array_equal(venv.obs_rms.mean, saved.obs_rms.mean) and venv.ret_rms.var == saved.ret_rms.var
    with pytest.raises(ConfigError, match="network"):
        m2, v2 = new(arch={"net_arch": {"pi": [32, 32], "vf": [128, 128]}})
        start_from(m2, v2, "results/ppo/seed3", "PPO", env_config("paper", **env_kw))
    with pytest.raises(ConfigError, match="VecNormalize"):
        m3, v3 = new(n=None)
        start_from(m3, v3, "results/ppo/seed3", "PPO", env_config("paper", **env_kw))
    with pytest.raises(ConfigError, match="SAC run"):
        start_from(model, venv, "results/sac/seed0", "PPO", env_config("paper", **env_kw))
    with pytest.raises(ConfigError, match="observation layout 'rl@4' is not this run's 'rl@3'"):
        start_from(model, venv, "results/courses/ppo_rl4/seed0", "PPO", env_config("paper", **env_kw))
    with pytest.raises(ConfigError, match="'rl@3' is not this run's 'rl@4'"):  # 8 observed obstacles
        m4, v4 = new(observed_obstacles=8)
        start_from(m4, v4, "results/ppo/seed3", "PPO", env_config("paper", **env_kw, observed_obstacles=8))
    with pytest.raises(ConfigError, match="not a run folder"):
        start_from(model, venv, "results/ppo", "PPO", env_config("paper", **env_kw))
    for bad, msg in (({"filter_penalty": 0.5}, "needs wpmpc.safety_filter"),
                     ({"safety_filter": {}, "filter_penalty": -1}, "filter_penalty must be >= 0"),
                     ({"validate_filtered": True}, "needs wpmpc.safety_filter"),
                     ({"safety_filter": {}, "validate_filtered": "yes"}, "validate_filtered"),
                     ({"init_from": 3}, "init_from must be a run folder")):
        with pytest.raises(ConfigError, match=msg):
            TrainingOptions.from_dict(bad, "t")


def test_the_finetune_study_reads_its_rows_from_the_episodes_and_names_a_missing_run(tmp_path, capsys):
    from types import SimpleNamespace

    from experiments.studies.filter_finetune import finetune, row_of

    def ep(reached, collision, steps, t, changed, takeover):
        return SimpleNamespace(metrics={"waypoints_reached": reached, "n_waypoints": 3, "collision": collision,
                                        "steps": steps, "time_to_last_waypoint_s": t,
                                        "filter_intervention_steps": changed, "filter_takeover_steps": takeover})

    r = row_of([ep(3, False, 100, 10.0, 10, 4), ep(2, False, 300, float("nan"), 30, 0),
                ep(3, True, 100, 12.0, 0, 0), ep(3, False, 500, 11.0, 0, 0)])
    assert (r["success"], r["collided"], r["time"]) == (50.0, 25.0, 11.0)  # the median of the finite times
    assert r["changed"] == 100.0 * 40 / 1000 and r["takeover"] == 100.0 * 4 / 1000
    alone = row_of([ep(3, False, 100, 9.0, float("nan"), float("nan"))])
    assert "changed" not in alone and alone["success"] == 100.0
    assert finetune(tmp_path, 1) == 2
    assert "ppo_finetune_filtered/seed0, " in capsys.readouterr().err  # every missing run, named
