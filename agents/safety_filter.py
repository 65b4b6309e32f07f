"""SafetyFilter: any agent's action passed through the predictive MPC's constraint set.

A predictive safety filter (Wabersich & Zeilinger, arXiv 1812.05506): each step the wrapped
agent (a learned policy, the velocity tracker, any ``predict()`` object) proposes u_L, and the
filter asks the predictive MPC's QP (``agents.mpc``, ``avoidance="predictive"``: the design
model with the inner loop's lag, the thrust and position boxes, a separating plane per
predicted step for every obstacle in range, the braking-aware terminal rows) whether u_L
admits a plan that keeps every row:

0. the braking guard: if after u_L for one step the vehicle could not stop short of an active
   obstacle's plane at half the box's braking (after the lag), or the last step was changed
   (for ``handover_steps``), the step's target is the last plan's next input instead of u_L
   (a changed step: the MPC's continuation flies it away from the edge of the set);
1. the QP with u_0 pinned to u_L over the certified set (the rows tightened by a tube: step i's
   obstacle rows by i ``margin_m``): feasible -> u_L is applied unchanged (bit for bit);
2. otherwise min ||u_0 - u_L||^2 + eps J over the same rows, J the MPC's tracking cost of
   eq. (36) (the same QP variables and rows, a different cost: ``CondensedMPC(cost="filter")``;
   then the per-face alternatives) -> the nearest certified input. The small eps J makes the
   rest of the plan the MPC's own continuation (towards the waypoint, round the obstacles):
   the backup plan that certifies u_L, and the plan the next step's separating planes come
   from (an empty certified set: the same cost over the MPC's own, untightened rows);
3. infeasible -> the MPC's softened QP (box, obstacle and terminal rows soft, thrust box hard),
   with slacks weighted ``fallback_slack_weight`` (1e6: the violation is minimized first).

The stall rule (``stall_refusals`` > 0): once the filter has refused that many of the policy's
proposals (the pinned check failed, or the braking guard refused it; with ``stall_speed_m_s``,
only those below that speed; with ``stall_closing_m_s``, only those closing on the waypoint
slower than that) since the current waypoint became the target, the MPC itself
flies (its own step: eq. (36)'s cost over its own rows, ``CondensedMPC.track``) until the
waypoint changes or for ``stall_takeover_steps`` (with ``stall_handback_steps``, or until that
many proposals in a row would pass the filter; with ``stall_hold_handback_steps``, the same once
the last waypoint is reached; with ``stall_handback_clear``, once no obstacle is active). Why: a
policy trained without the filter proposes the refused action again and again beside a face (a
drop, a climb into the box) and the filter holds it there to the time limit, where the MPC alone
flies on (results/safety_filter/README.md).

Units: u is the acceleration command of eq. (7), m/s^2 (u = f / m + g); the deviations the
diagnostics report are of the thrust command, N, frame G.

What it reads: the policy's observation and the paper observation (the MPC's), both from one
env: an rl policy's env is made with ``append_paper_observation=True`` (the paper entries after
the rl entries; :attr:`env_overrides` says so); a policy that reads the paper observation (the
velocity tracker) shares it.

Per-episode diagnostics (``agents.protocol``): ``filter_intervention_steps`` (steps whose
applied action differs from the proposal), ``filter_infeasible_steps`` (steps on the softened
or hold fallback), ``filter_deviation_mean_n`` and ``filter_deviation_max_n`` (||f - f_L|| over
the episode's steps, zeros included, N), ``filter_takeover_steps`` (steps the stall rule gave
to the MPC, among the changed ones), besides the MPC's QP counters; ``decision(i)``
carries ``intervened`` per step (the evaluation's report marks those steps).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from wpmpc_gym import observation as ob
from wpmpc_gym.actions import from_normalized
from wpmpc_gym.config import ConfigError, EnvConfig

from .envinfo import config_path_of, env_config_of
from .mpc.agent import MPCAgent
from .mpc.condensed import CondensedMPC, Guidance, absolute_inputs
from .mpc.config import MPCConfig, layered_config
from .mpc.model import coupling_basis, magnitude_jump


@dataclass
class FilterConfig:
    """The filter's own parameters (the constraint set's are the MPC's, ``MPCConfig``)."""

    #: weight of eq. (36)'s tracking cost in the filter's, against ||u_0 - u_L||^2 (m/s^2)^2
    regularization: float = 1e-3
    #: tightening of the obstacle rows per predicted step for certification (step i: i times
    #: it; the terminal rows: N + 1 times), m. 0.05 with the heavy fallback slacks below: chosen
    #: on the tuning sets, hard courses and one box (results/safety_filter/tuning_final.md)
    margin_m: float = 0.05
    #: the tube's tightening of any row at most this, m (null: no cap; the terminal rows take
    #: (N + 1) margin_m = 1.05 m otherwise, which holds back plans ending near a face)
    margin_cap_m: float | None = None
    #: share of the thrust box's width the certified plan may use after its first input
    authority: float = 1.0
    #: when no plan keeps the rows: "mpc", the MPC's own softened QP (its tracking cost), or
    #: "nearest", the softened QP with the filter's cost (the input nearest the proposal)
    fallback: str = "mpc"
    #: obstacles within this distance have their rows at every step (m); null (the default,
    #: chosen on the tuning set: results/safety_filter/tuning.md): the MPC's own
    #: speed-dependent activation, with plan activation
    activation_radius_m: float | None = None
    #: the most the certified plan's vertical thrust may change per control step, N (0: no
    #: limit); the pinned check counts from the proposal, every other QP from the applied input
    #: (``CondensedMPC.certify``'s ``ramp_m_s2``: why)
    vertical_ramp_n: float = 0.0
    #: after a step the filter changed, this many steps follow the last plan instead of the
    #: proposal (each step's target: the plan's next input, certified as a proposal is): the
    #: MPC's continuation flies the vehicle away from the edge of the certified set (0: off).
    #: 5 with the guard below: chosen on the tuning sets (results/safety_filter/tuning_guard.md)
    handover_steps: int = 5
    #: the braking guard (0: off): a proposal whose next predicted state could not stop short
    #: of an active obstacle's plane at this share of the thrust box's braking along its normal,
    #: after the lag's delay, is not applied: the step follows the last plan (a handover step).
    #: Why: the certificate holds under the design model, which misses the inner loop's
    #: thrust-direction lag; a plan on the set's edge at speed is lost to one step of its error
    #: (results/safety_filter/README.md). 0.5: chosen on the tuning sets (tuning_guard.md)
    guard_braking_fraction: float = 0.5
    #: the design model's thrust-magnitude coupling with the tilt: applying an input shifts the
    #: model's lag state by the jump of the realized horizontal acceleration the inner loop gives
    #: at once (``agents.mpc.model.magnitude_coupling``). "off"; "replacement": a changed step's
    #: QP is solved again at the coupling of the input it chose (kept when certified);
    #: "all": the proposal's check as well, at the proposal's coupling. Why: a vertical thrust
    #: jump while tilted pushes the vehicle sideways, the design model's per-axis lag does not
    #: see it, and that error empties the certified set (results/safety_filter/README.md)
    magnitude_coupling: str = "off"
    #: the slack weights of the softened fallback (per m and per m^2; the MPC's
    #: ``soft_weight_linear`` and ``soft_weight_quadratic``, 1e3 each, when null). Why: with the
    #: MPC's weights its fallback trades a violation of the obstacle rows against its tracking
    #: cost's input smoothness (rho = 20 per (m/s^2)^2), and on hard courses the filter's fallback
    #: planned metres into an obstacle rather than brake (results/safety_filter/README.md);
    #: heavier slacks make the fallback minimize the violation first. 1e6 with the tube above:
    #: chosen on the tuning sets (results/safety_filter/tuning_final.md)
    fallback_slack_weight: float | None = 1e6
    #: the per-step planes pushed out by half the predicted steps' length next to each point
    #: (the MPC's ``intersample_margin``): the path between two predicted points keeps the
    #: margin too, not only the points (a policy at 5-7 m/s cut hull corners between samples
    #: under certified plans on easy courses, results/safety_filter/README.md)
    intersample_margin: bool = False
    #: the stall rule (module docstring; 0: off): after this many refused proposals since the
    #: current waypoint became the target, the MPC flies until the waypoint changes. 8: chosen
    #: on the four tuning sets (results/safety_filter/tuning_stall.md)
    stall_refusals: int = 8
    #: the stall rule's takeover at most this many control steps (then the count starts again)
    stall_takeover_steps: int = 100
    #: the takeover ends early after this many steps in a row whose proposals the filter would
    #: pass (the braking guard and the pinned check, asked each takeover step; 0: never early):
    #: the policy flies again once it proposes what the filter accepts. 0: at 5 it changed half
    #: the steps but failed 33 of the tuning sets' 1,100 missions against 18 and collided in 9
    #: against 6 (results/safety_filter/tuning_stall_handback.md)
    stall_handback_steps: int = 0
    #: the stall rule counts only refusals at a speed below this (m/s; null: at any speed): a
    #: stalled vehicle hovers, and at speed the takeover's MPC flies from states its model
    #: predicts worst. Null: at 1 m/s it changed half the steps but failed more on the tuning
    #: sets (results/safety_filter/tuning_stall_speed.md)
    stall_speed_m_s: float | None = None
    #: the stall rule counts only refusals while the vehicle closes on the current waypoint at
    #: less than this speed (m/s, the velocity's component towards the waypoint, G; null: at any):
    #: a stalled vehicle makes no progress, while a refusal on a fast approach (the guard refusing
    #: a proposal towards a face the policy turns away from in time) is not a stall. Null: at
    #: 0.5 m/s it changed 42 % fewer steps but failed 26 of the tuning sets' 1,100 missions against
    #: 18 (results/safety_filter/tuning_stall_closing.md)
    stall_closing_m_s: float | None = None
    #: the stall rule acts after the last waypoint was reached as well (the hold: the waypoint no
    #: longer changes, so a takeover runs its full length there); false: off once it is reached,
    #: a takeover running then ends (nothing left to stall on). True: false changed 27 % fewer
    #: steps but collided and failed in one more of the tuning sets' 1,100 missions (7 / 19
    #: against 6 / 18, results/safety_filter/tuning_stall_hold.md)
    stall_in_hold: bool = True
    #: after the last waypoint was reached (the hold), the takeover ends early after this many
    #: steps in a row whose proposals the filter would pass (0: as elsewhere,
    #: ``stall_handback_steps``). Why: in the hold the waypoint no longer changes, so a takeover
    #: runs its full length there, and no stall of progress is left to break, only the refusal
    #: loop. 5: on the tuning sets as many collided and failed missions as 0 (6 / 18 of 1,100)
    #: with 25 % fewer changed steps (46,000 against 61,337; 10: 48,002), while the rule off in
    #: the hold collided and failed once more (results/safety_filter/tuning_stall_hold_handback.md)
    stall_hold_handback_steps: int = 5
    #: the takeover ends once no obstacle is active (none has rows in the step's QP: out of the
    #: MPC's activation range, and no plan point near one): what the policy was refused for is
    #: behind it, and the MPC would fly the rest of the leg at its own, lower speed
    stall_handback_clear: bool = False

    def validate(self) -> None:
        if self.fallback not in ("backup", "mpc", "nearest"):
            raise ConfigError(f"filter.fallback must be 'backup', 'mpc' or 'nearest', got {self.fallback!r}")
        for k in ("activation_radius_m", "margin_cap_m", "fallback_slack_weight", "stall_speed_m_s",
                  "stall_closing_m_s"):  # > 0 or null
            v = getattr(self, k)
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                                  or not math.isfinite(v) or v <= 0):
                raise ConfigError(f"filter.{k} must be a finite number > 0 or null, got {v!r}")
        for k in ("regularization", "margin_m", "authority", "vertical_ramp_n", "guard_braking_fraction"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"filter.{k} must be a finite number, got {v!r}")
        if self.regularization <= 0:
            raise ConfigError(f"filter.regularization must be > 0, got {self.regularization!r}")
        if self.margin_m < 0:
            raise ConfigError(f"filter.margin_m must be >= 0, got {self.margin_m!r}")
        for k, least in (("handover_steps", 0), ("stall_refusals", 0), ("stall_takeover_steps", 1),
                         ("stall_handback_steps", 0), ("stall_hold_handback_steps", 0)):
            h = getattr(self, k)
            if isinstance(h, bool) or not isinstance(h, int) or h < least:
                raise ConfigError(f"filter.{k} must be an integer >= {least}, got {h!r}")
        if not 0 <= self.guard_braking_fraction <= 1:
            raise ConfigError(f"filter.guard_braking_fraction must be in [0, 1], got {self.guard_braking_fraction!r}")
        if self.vertical_ramp_n < 0:
            raise ConfigError(f"filter.vertical_ramp_n must be >= 0 N (0: no limit), got {self.vertical_ramp_n!r}")
        if not 0 < self.authority <= 1:
            raise ConfigError(f"filter.authority must be in (0, 1], got {self.authority!r}")
        if not isinstance(self.stall_handback_clear, (bool, np.bool_)):
            raise ConfigError(f"filter.stall_handback_clear must be true or false, got {self.stall_handback_clear!r}")
        if not isinstance(self.stall_in_hold, (bool, np.bool_)):
            raise ConfigError(f"filter.stall_in_hold must be true or false, got {self.stall_in_hold!r}")
        if not isinstance(self.intersample_margin, (bool, np.bool_)):
            raise ConfigError(f"filter.intersample_margin must be true or false, got {self.intersample_margin!r}")
        if self.magnitude_coupling is False:  # YAML reads an unquoted `off` as false
            self.magnitude_coupling = "off"
        if self.magnitude_coupling not in ("off", "replacement", "all"):
            raise ConfigError("filter.magnitude_coupling must be 'off', 'replacement' or 'all', got "
                              f"{self.magnitude_coupling!r}")

    @classmethod
    def from_dict(cls, d: Any) -> FilterConfig:
        if d is None:
            d = {}
        if not isinstance(d, dict):
            raise ConfigError(f"filter must be a mapping of {sorted(cls.__dataclass_fields__)}, got {d!r}")
        bad = sorted(set(d) - set(cls.__dataclass_fields__))
        if bad:
            raise ConfigError(f"filter: unknown keys {bad}; known: {sorted(cls.__dataclass_fields__)}")
        cfg = cls(**d)
        cfg.validate()
        return cfg


def filter_mpc_defaults(fcfg: FilterConfig) -> dict[str, Any]:
    """The MPC keys the filter sets unless asked otherwise (measured: ``results/safety_filter``).

    DAQP (the pinned check is an equality-constrained QP, an active-set solver's case: 0.142 ms
    a step against OSQP's 0.453, ``results/benchmarks_safety_filter.md``); plan activation with
    ``plan_through="beyond"`` (a plan point inside an obstacle, and every later one, takes the
    vehicle's plane: a plan that passed through an obstacle would otherwise hand its far faces
    to the next step, an infeasible QP); with ``activation_radius_m`` set, every obstacle
    within it active at every step.
    """
    d: dict[str, Any] = {"solver": "daqp", "plan_activation": True, "plan_through": "beyond"}
    if fcfg.activation_radius_m is not None:
        d.update(speed_activation=False, perception_radius_m=float(fcfg.activation_radius_m))
    if fcfg.intersample_margin:
        d["intersample_margin"] = True
    if fcfg.fallback_slack_weight is not None:
        w = float(fcfg.fallback_slack_weight)
        d.update(soft_weight_linear=w, soft_weight_quadratic=w)
    return d


class _CertifyingMPC(MPCAgent):
    """The predictive MPC with the filter's cost: its ``_solve`` certifies the proposal of
    the current step (``targets[i]``, m/s^2) instead of tracking the reference."""

    def __init__(self, env_cfg: EnvConfig, mpc_cfg: MPCConfig, fcfg: FilterConfig):
        super().__init__(env_cfg, mpc_cfg)
        if fcfg.magnitude_coupling != "off" and self.lag_s is None:
            raise ConfigError("filter.magnitude_coupling needs the MPC's lag model (mpc.lag_model: "
                              "the coupling shifts its lag state)")
        self.fcfg = fcfg
        self.margin_m, self.authority = fcfg.margin_m, fcfg.authority
        self.margin_cap_m = math.inf if fcfg.margin_cap_m is None else float(fcfg.margin_cap_m)
        self.targets = np.zeros((0, 3))
        self.passed = np.zeros(0, dtype=bool)
        #: per env: steps of handover left, and the last plan's u_{k-1} and Delta U (its inputs:
        #: ``absolute_inputs``, built only for a handover step), or None
        self._handover: list[int] = []
        self._plan_inputs: list[tuple[np.ndarray, np.ndarray] | None] = []
        #: per env, the stall rule's: refusals since the waypoint became the target, takeover
        #: steps left, that waypoint (m, G), proposals in a row the filter would pass during a
        #: takeover; ``took_over`` (n,): the rows the MPC flew this call
        self._refusals: list[int] = []
        self._takeover: list[int] = []
        self._waypoint: list[tuple[float, float, float] | None] = []
        self._passes: list[int] = []
        self.took_over = np.zeros(0, dtype=bool)

    def setup(self, n: int) -> None:
        if len(self.qps) != n:
            self._handover, self._plan_inputs = [0] * n, [None] * n
            self._refusals, self._takeover, self._waypoint = [0] * n, [0] * n, [None] * n
            self._passes = [0] * n
        super().setup(n)

    def reset(self, index: int | None = None) -> None:
        super().reset(index)
        for i in range(len(self._handover)) if index is None else [index]:
            self._handover[i], self._plan_inputs[i] = 0, None
            self._refusals[i], self._takeover[i], self._waypoint[i] = 0, 0, None
            self._passes[i] = 0

    def _qp_options(self) -> dict[str, Any]:
        return {"cost": "filter", "filter_regularization": self.fcfg.regularization,
                "soft_cost": "filter" if self.fcfg.fallback == "nearest" else "tracking"}

    def _solve(self, i: int, qp: CondensedMPC, z: np.ndarray, u_prev: np.ndarray, g: Guidance,
               o: np.ndarray) -> Any:
        stall = self.fcfg.stall_refusals
        if stall > 0 and not self.fcfg.stall_in_hold and bool(o[ob.OBS_LAST_REACHED]):
            stall = self._takeover[i] = self._refusals[i] = 0  # the mission's waypoints are reached
        if stall > 0:
            j = ob.OBS_WAYPOINT.start  # three floats: np.array_equal costs more than the rule
            w = (float(o[j]), float(o[j + 1]), float(o[j + 2]))
            if w != self._waypoint[i]:  # a new target: the count restarts
                self._waypoint[i], self._refusals[i], self._takeover[i] = w, 0, 0
            if self._takeover[i] > 0:  # the stall rule: the MPC's own step
                self._takeover[i] -= 1
                handback = self.fcfg.stall_handback_steps
                if self.fcfg.stall_hold_handback_steps > 0 and bool(o[ob.OBS_LAST_REACHED]):
                    handback = self.fcfg.stall_hold_handback_steps
                if self.fcfg.stall_handback_clear and g.planes is None:  # None: no obstacle has rows
                    self._takeover[i] = 0  # this step the MPC's still; then the policy's
                if handback > 0:  # would the proposal pass? (before track:
                    # admits shares the pinned check's backend, track keeps the backup plan)
                    self._passes[i] = self._passes[i] + 1 if self._admits(i, qp, z, u_prev, g, o) else 0
                    if self._passes[i] >= handback:
                        self._takeover[i] = 0  # this step the MPC's still; then the policy's
                sol = qp.track(z, u_prev, g.ybar, g.planes, g.alternatives, g.terminal, o[ob.OBS_VELOCITY])
                self.passed[i], self.took_over[i] = False, True
                self._handover[i], self._plan_inputs[i] = 0, (u_prev, sol.dU)
                return sol
        plan = self._plan_inputs[i]
        shift = self._coupling(o, z.size)
        by_count = plan is not None and self._handover[i] > 0
        handing_over = by_count or (plan is not None and not self._guard_holds(
            z, u_prev, self.targets[i], o, g, shift if self.fcfg.magnitude_coupling == "all" else None))
        target = absolute_inputs(*plan)[1] if plan is not None and handing_over else self.targets[i]
        sol, passed = qp.certify(z, u_prev, target, g.ybar, g.planes, g.alternatives,
                                 g.terminal, o[ob.OBS_VELOCITY], self.margin_m, self.authority,
                                 self.fcfg.fallback == "backup", self.fcfg.vertical_ramp_n / self.mass,
                                 shift, self.fcfg.magnitude_coupling == "all", self.margin_cap_m)
        # a handover step applies the plan's input, not the proposal: a changed step
        self.passed[i] = passed and not handing_over
        if handing_over:
            self._handover[i] = max(self._handover[i] - 1, 0)
        elif not passed:
            self._handover[i] = self.fcfg.handover_steps
        self._plan_inputs[i] = (u_prev, sol.dU)
        # a refusal: the proposal itself was refused, by the guard or by the pinned check (not a
        # handover's continuation)
        refused = (handing_over and not by_count) or not (handing_over or passed)
        if stall > 0 and refused and self._stalling(o):
            self._refusals[i] += 1
            if self._refusals[i] >= stall:
                self._refusals[i], self._takeover[i] = 0, self.fcfg.stall_takeover_steps
                self._passes[i] = 0
        return sol

    def _admits(self, i: int, qp: CondensedMPC, z: np.ndarray, u_prev: np.ndarray, g: Guidance,
                o: np.ndarray) -> bool:
        """Whether the filter would apply env i's proposal unchanged now: the braking guard
        holds and the pinned check passes (``CondensedMPC.admits``), the same rows as a filtered
        step's."""
        u = self.targets[i]
        shift = self._coupling(o, z.size)
        all_ = self.fcfg.magnitude_coupling == "all"
        if not self._guard_holds(z, u_prev, u, o, g, shift if all_ else None):
            return False
        return qp.admits(z, u_prev, u, g.ybar, g.planes, g.terminal, o[ob.OBS_VELOCITY], self.margin_m,
                         self.authority, self.fcfg.vertical_ramp_n / self.mass,
                         shift(u) if shift is not None and all_ else None, self.margin_cap_m)

    def _stalling(self, o: np.ndarray) -> bool:
        """Whether a refusal at observation ``o`` counts for the stall rule: below
        ``stall_speed_m_s`` (when set) and closing on the waypoint below ``stall_closing_m_s``
        (when set)."""
        f = self.fcfg
        v = o[ob.OBS_VELOCITY]
        if f.stall_speed_m_s is not None and float(np.linalg.norm(v)) >= f.stall_speed_m_s:
            return False
        if f.stall_closing_m_s is not None:
            e = o[ob.OBS_WAYPOINT] - o[ob.OBS_POSITION]
            dist = float(np.linalg.norm(e))
            if dist > 0 and float(e @ v) / dist >= f.stall_closing_m_s:
                return False
        return True

    def _coupling(self, o: np.ndarray, nz: int) -> Callable[[np.ndarray], np.ndarray] | None:
        """u -> the shift of z (nz,) when input u is applied (``magnitude_coupling``: z's Delta a,
        the lag state, jumps by (|u - g_G| - |f_prev| / m) b on the lagged axes), or None."""
        if self.fcfg.magnitude_coupling == "off" or self.lag_s is None:
            return None
        basis, grav = coupling_basis(o, self.mass, self.lag_s), self.g

        def shift(u: np.ndarray) -> np.ndarray:
            dz = np.zeros(nz)
            dz[6:9] = magnitude_jump(basis, u, grav)
            return dz
        return shift

    def _guard_holds(self, z: np.ndarray, u_prev: np.ndarray, u: np.ndarray, o: np.ndarray,
                     g: Guidance, shift: Callable[[np.ndarray], np.ndarray] | None = None) -> bool:
        """The braking guard: after input u (m/s^2) for one step (the design model, with the
        coupling's ``shift`` of its state when on), the
        distance d to each active obstacle's step-1 plane covers the closing speed s over the
        lag plus its stopping distance at ``guard_braking_fraction`` of the box's braking along
        the plane's normal: d >= s tau + s^2 / (2 a)."""
        frac = self.fcfg.guard_braking_fraction
        if frac <= 0 or g.planes is None:
            return True
        z1 = self._At @ (z if shift is None else z + shift(u)) + self._Bt @ (u - u_prev)
        y1, v1 = z1[-3:], o[ob.OBS_VELOCITY] + z1[3:6]
        tau = 0.0 if self.lag_s is None else float(np.max(self.lag_s))
        for block in g.planes:
            if block is None:
                continue
            n, c = block[0][0], float(block[1][0])
            s = max(-float(n @ v1), 0.0)
            a = frac * self._box_braking(n)
            if a <= 0 or float(n @ y1) - c < s * tau + s * s / (2.0 * a):
                return False
        return True


class SafetyFilter:
    """``policy``'s actions through the predictive MPC's constraint set (module docstring).

    Build it with :meth:`for_env`. ``predict(obs)`` takes the env's observation, one (obs_dim,)
    or a batch (n, obs_dim); the policy reads its first ``policy_dim`` entries (all of them when
    the env's observation is the paper layout; fewer for a policy whose ``input_dim`` says so:
    an rl@3 policy reads the rl@3 prefix of rl@4), the constraint set the paper observation
    (the last entries). After each call ``last_proposals`` (n, 3) holds the policy's actions and
    ``last_intervened`` (n,) which rows were changed.
    """

    def __init__(self, policy: Any, env_cfg: EnvConfig, mpc_cfg: MPCConfig | None = None,
                 filter_cfg: FilterConfig | None = None):
        if not callable(getattr(policy, "predict", None)):
            raise ConfigError(f"SafetyFilter: the policy {type(policy).__name__} has no predict()")
        if env_cfg.observation != "paper" and not env_cfg.append_paper_observation:
            raise ConfigError("SafetyFilter: the env's observation is "
                              f"{env_cfg.observation!r} without the paper observation: make it with "
                              "append_paper_observation=True (the filter's env_overrides)")
        fcfg = filter_cfg or FilterConfig()
        fcfg.validate()
        self.filter_cfg = fcfg
        cfg = mpc_cfg or MPCConfig(avoidance="predictive")
        if cfg.avoidance != "predictive":
            raise ConfigError("SafetyFilter: the filter's constraint set is the predictive mode's "
                              f"(avoidance='predictive'), got avoidance={cfg.avoidance!r}")
        paper_cfg = dataclasses.replace(env_cfg, observation="paper", append_paper_observation=False)
        self.policy = policy
        self.env_cfg = env_cfg
        self.mpc = _CertifyingMPC(paper_cfg, cfg, fcfg)
        F, M = env_cfg.max_obstacle_faces, env_cfg.observed_obstacles
        self.paper_dim = ob.obs_dim(F, "paper", M)
        self.obs_dim = self.paper_dim if env_cfg.observation == "paper" else \
            ob.obs_dim(F, env_cfg.observation, M) + self.paper_dim
        self.policy_dim = self.obs_dim if env_cfg.observation == "paper" else self.obs_dim - self.paper_dim
        # a policy that reads fewer entries (an rl@3 policy on rl@4: its prefix) says so
        want = getattr(policy, "input_dim", None)
        if isinstance(want, int) and 0 < want < self.policy_dim and env_cfg.observation != "paper":
            self.policy_dim = want
        self.normalized = env_cfg.normalize_actions
        self.last_proposals = np.zeros((0, 3))
        self.last_intervened = np.zeros(0, dtype=bool)
        self.last_row_times_s = np.zeros(0)
        self._stats: list[dict[str, float]] = []

    #: env conventions a filtered rl policy needs besides its own (``agents.protocol``)
    APPENDED = {"append_paper_observation": True}

    @classmethod
    def for_env(cls, policy: Any, env: Any, config: str | None = None,
                filter: dict | None = None, base_mpc: dict | None = None,
                **mpc_overrides: Any) -> SafetyFilter:
        """A filter for ``env`` (a gym env, wrapper or VecEnv): the MPC's parameters from the
        ``mpc`` section of ``config`` (default: the env's file), then ``base_mpc`` (a scenario's
        ``mpc`` items, written for the MPC agent), then the filter's own MPC keys
        (:func:`filter_mpc_defaults`), then ``mpc_overrides``, with ``avoidance="predictive"``
        (the constraint set is that mode's); the filter's own parameters from ``filter``
        (``FilterConfig`` keys; the defaults otherwise)."""
        path = config if config is not None else config_path_of(env)
        fcfg = FilterConfig.from_dict(filter)
        cfg = layered_config(path, {**(base_mpc or {}), **filter_mpc_defaults(fcfg), **mpc_overrides,
                                    "avoidance": "predictive"})
        return cls(policy, env_config_of(env), cfg, fcfg)

    def _new_stats(self) -> dict[str, float]:
        """Env i's changed steps and thrust changes (steps and fallbacks: the MPC's counters)."""
        return {"interventions": 0, "takeovers": 0, "dev_sum": 0.0, "dev_max": 0.0}

    def reset(self, index: int | None = None) -> None:
        """Forget env ``index``'s (or every env's) memory: the MPC's, the statistics, and the
        policy's (when it keeps any)."""
        if self.mpc.qps:
            self.mpc.reset(index)
        for i in range(len(self._stats)) if index is None else [index]:
            self._stats[i] = self._new_stats()
        f = getattr(self.policy, "reset", None)
        if index is None and callable(f):
            f()

    def predict(self, observation: np.ndarray | dict[str, np.ndarray],
                state: tuple[np.ndarray, ...] | None = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3-style: (filtered action(s) in the env's action space, the policy's state)."""
        t0 = time.perf_counter()
        if isinstance(observation, dict):
            raise ValueError("SafetyFilter takes the env's observation array, not a dict")
        obs = np.asarray(observation)
        single = obs.ndim == 1
        rows = np.atleast_2d(obs)
        if rows.ndim != 2 or rows.shape[1] != self.obs_dim:
            raise ValueError(f"SafetyFilter.predict: observation of shape {np.shape(observation)}; the "
                             f"filter reads {self.obs_dim} entries per vehicle (the policy's "
                             f"{self.policy_dim}, then the paper observation's {self.paper_dim})")
        n = rows.shape[0]
        if len(self._stats) != n:
            self._stats = [self._new_stats() for _ in range(n)]
        if episode_start is not None:
            for j in np.nonzero(np.atleast_1d(np.asarray(episode_start)))[0].tolist():
                if j < n:
                    self._stats[j] = self._new_stats()
        proposal, state = self.policy.predict(rows[:, :self.policy_dim], state, episode_start, deterministic)
        proposal = np.atleast_2d(np.asarray(proposal))
        if proposal.shape != (n, 3):
            raise ValueError(f"SafetyFilter: the policy returned actions of shape {proposal.shape}, "
                             f"expected ({n}, 3)")
        a = np.asarray(proposal, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            raise ValueError("SafetyFilter: the policy proposed a NaN or inf action")
        mpc = self.mpc
        f_l = self.proposal_thrust(a)
        t_policy = time.perf_counter() - t0
        mpc.targets = f_l / mpc.mass + mpc.g  # eq. (7): the proposal as u_L, m/s^2
        mpc.passed = np.zeros(n, dtype=bool)
        mpc.took_over = np.zeros(n, dtype=bool)
        filtered, _ = mpc.predict(rows[:, self.obs_dim - self.paper_dim:].astype(np.float64), None,
                                  episode_start)
        filtered = np.atleast_2d(filtered)
        out = np.array(proposal, copy=True)
        intervened = ~mpc.passed
        for i in np.nonzero(intervened)[0].tolist():
            s = self._stats[i]
            plan = mpc.last_plans[i]
            out[i] = filtered[i]
            dev = float(np.linalg.norm(plan.thrust_n - f_l[i])) if plan is not None else 0.0
            s["interventions"] += 1
            s["takeovers"] += int(mpc.took_over[i])
            s["dev_sum"] += dev
            s["dev_max"] = max(s["dev_max"], dev)
        self.last_proposals = a
        self.last_intervened = intervened
        # the policy's share of the call spread evenly over the rows, plus each row's own QP time
        self.last_row_times_s = mpc.last_row_times_s + t_policy / n
        return (out[0] if single else out), state

    def proposal_thrust(self, a: np.ndarray) -> np.ndarray:
        """The thrust command (N, frame G; (3,) or (n, 3)) of actions in the env's action space,
        inside the thrust box (as the env clips them)."""
        m = self.mpc
        a = np.asarray(a, dtype=np.float64)
        if self.normalized:
            return from_normalized(np.clip(a, -1.0, 1.0), m.f_min, m.f_max, m.f_hover)
        return np.minimum(np.maximum(a, m.f_min), m.f_max)

    def diagnostics(self, i: int = 0) -> dict[str, float]:
        """Env i's per-episode counts (module docstring), with the MPC's QP counters."""
        s = self._stats[i]
        mpc = self.mpc.diagnostics(i)  # its fallback steps are the steps without a certified plan
        steps = max(self.mpc.counters[i]["steps"], 1)
        return {**mpc,
                "filter_intervention_steps": int(s["interventions"]),
                "filter_infeasible_steps": int(mpc["qp_fallback_steps"]),
                "filter_deviation_mean_n": float(s["dev_sum"]) / steps,
                "filter_deviation_max_n": float(s["dev_max"]),
                "filter_takeover_steps": int(s["takeovers"])}

    def decision(self, i: int = 0) -> dict | None:
        """The MPC's decision of the last step for env i, with ``intervened``."""
        d = self.mpc.decision(i)
        if d is None:
            return None
        return {**d, "intervened": bool(self.last_intervened[i]) if i < len(self.last_intervened) else False}
