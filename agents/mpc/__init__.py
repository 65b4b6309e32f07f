"""The paper's incremental condensed MPC (Section 3) as a deterministic agent with SB3's predict().

| paper | what | here |
|---|---|---|
| (6)-(10) | design model: u = f_bar / m + g_G, x = [r; r'], A = [[I, T I], [0, I]], B = [[T^2/2 I], [T I]], C = [I, 0] | ``prediction_matrices`` |
| (11)-(13) | velocity form z_k = [Delta x_k; y_k], A~ = [[A, 0], [C A, I]], B~ = [[B], [C B]], C~ = [0, I] | ``prediction_matrices`` |
| (18)-(21) | condensed prediction Y_k = calA z_k + calB Delta U_k | ``prediction_matrices``, ``CondensedMPC.solve`` |
| (3), (22) | position box on every predicted output | ``CondensedMPC`` rows 0:3N |
| (4), (16)-(17) | obstacle: inactive while d*_k > beta; within beta a face i with r and w in its exterior half-space, -Theta_i y <= -theta_i on every predicted output | ``select_face``, rows 3N:4N |
| (5), (15), (27)-(28) | thrust box on every predicted input through U_k = [u_{k-1}]_N + T_N Delta U_k | rows 4N:7N |
| (30), (36) | QP: J = abs(Y_k - Ybar_k)^2 + rho abs(Delta U_k)^2, u*_k = u_{k-1} + Delta u*_k | ``CondensedMPC``, ``MPCAgent._act`` |
| (33)-(34) | reference: a straight line from y_k towards the current waypoint at v_ref T per step, never past it; the last waypoint itself in the hold phase | ``reference`` |
| (35) | waypoint switching | the environment (``wpmpc_gym.mission``) |

``avoidance="paper"`` is Section 3.3 as written (face choice among several, "for some i":
``face_rule``; none qualifying: ``no_face_rule``). ``avoidance="predictive"`` is this project's
addition (per-step planes, speed-dependent activation, safety margin, detour): ``agents.avoidance``.

What the agent reads: the observation (``wpmpc_gym.observation``, paper layout) and its config,
never the env's state. Memory per env: the previous state x_{k-1} (for Delta x_k), the previous
plan and detour point (predictive mode) and the QP warm start; ``reset``/``episode_start`` clear
them all, so a reset agent acts exactly as a freshly built one.
"""

from .agent import MPCAgent
from .condensed import CondensedMPC, Guidance, Plan, Solution
from .config import AVOIDANCE_MODES, FACE_RULES, MAX_HORIZON, NO_FACE_RULES, TERMINAL_SPEED_HEADROOM_M_S, MPCConfig
from .faces import select_face
from .model import design_model, lag_decay, lag_time_constants, prediction_matrices, realized_acceleration
from .reference import reference
from .status import FaceReason, SolveStatus

__all__ = ["AVOIDANCE_MODES", "FACE_RULES", "MAX_HORIZON", "NO_FACE_RULES", "TERMINAL_SPEED_HEADROOM_M_S",
           "CondensedMPC", "FaceReason", "Guidance", "MPCAgent", "MPCConfig", "Plan", "Solution", "SolveStatus",
           "design_model", "lag_decay", "lag_time_constants", "prediction_matrices", "realized_acceleration",
           "reference", "select_face"]
