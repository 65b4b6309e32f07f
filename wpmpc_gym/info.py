"""The per-step ``info`` of WaypointQuad-v0: every key, in one table.

The single env returns scalars / (3,) arrays; the batched envs return (n,) / (n, 3) arrays
(gymnasium's vector env adds the ``_key`` masks). ``reset`` returns only ``position``,
``velocity`` and ``waypoint_index``, plus what the episode drew for the real-world features that
are on (``wpmpc_gym.realism``): ``vehicle_<field>`` per randomized vehicle field,
``wind_mean_m_s``, ``sensor_bias`` (12: position, velocity, attitude, body rates), ``push_n``
(the push's vector, N). With sensor noise on, ``position`` and ``velocity`` here stay the truth.
The single env adds ``reached_flags``.
"""

from __future__ import annotations

#: key -> (unit, meaning). The core builds exactly these keys (tests/test_env.py checks).
INFO_KEYS: dict[str, tuple[str, str]] = {
    "position": ("m", "r_G after the step"),
    "velocity": ("m/s", "v_G after the step"),
    "speed": ("m/s", "abs(v_G)"),
    "waypoint_index": ("1", "index j of the current waypoint after eq. (35), 0-based"),
    "waypoints_reached": ("1", "waypoints whose ball has been entered so far"),
    "reached_waypoint": ("bool", "a waypoint was reached at this instant"),
    "last_waypoint_reached": ("bool", "the last waypoint has been reached (hold phase)"),
    "inside_obstacle": ("bool", "some physics step of this control step was inside an obstacle"),
    "inside_obstacle_steps": ("1", "physics steps of this control step inside an obstacle"),
    "obstacle_hit": ("1", "index in the mission's obstacles of the deepest penetration in the step (-1: none entered)"),
    "penetration_m": ("m", "deepest penetration during the step (0 outside)"),
    "min_signed_distance_m": ("m", "minimum over the physics steps of the signed distance to the nearest "
                              "obstacle (inf without one; with several, one beyond the step's reach counts "
                              "with its distance at the step's start)"),
    "clearance_m": ("m", "distance to the nearest obstacle at the end of the step (inf without one)"),
    "nearest_obstacle": ("1", "index in the mission's obstacles of the nearest at the end of the step (-1: none)"),
    "cross_track_error_m": ("m", "distance to the polyline w(1)..w(q)"),
    "thrust_commanded_n": ("N", "thrust command applied, after clipping to the box, frame G"),
    "thrust_realized_n": ("N", "thrust vector the rotors produce at the end of the step, frame G"),
    "action_clipped": ("bool", "the action lay outside the thrust box and was clipped"),
    "out_of_bounds": ("bool", "the vehicle left the position box (the episode terminates)"),
    "time_s": ("s", "time since the start of the episode"),
    "wind_m_s": ("m/s", "wind velocity w_G over the step, frame G (0 in still air; ``wpmpc_gym.realism``)"),
}

#: The single env's addition: (q,) bool, waypoint i has been reached.
SINGLE_ENV_KEYS = ("reached_flags",)
