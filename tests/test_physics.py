"""Physics: hover, free fall, thrust tracking, quaternion norm, angular momentum, mixer, collisions."""

import math

import numpy as np
import pytest

from wpmpc_gym import dynamics as D
from wpmpc_gym.config import VehicleConfig
from wpmpc_gym.obstacle import Polytope
from wpmpc_gym.records import REC_DIM, ObstacleSet, World, empty_obstacles
from wpmpc_gym.vehicle import hover_rotor_speed, mix, param_vector, rotor_wrench

V = VehicleConfig()
P = param_vector(V)
DT = 1e-3


def _world(n_sub, dt=DT):
    return World(dt, n_sub, np.full(3, -1e3), np.full(3, 1e3))


def _advance(state, cmd, n_sub, obstacle=None, dist=(0, 0, 0)):
    n = state.shape[0]
    obstacles = empty_obstacles(n, 1, 8)
    if obstacle is not None:
        obstacles.normals[:, 0], obstacles.offsets[:, 0] = obstacle.padded(8)
        obstacles.n_faces[:, 0] = obstacle.n_faces
    rec = np.zeros((n, REC_DIM))
    D.advance(D.vehicles(state, P), np.atleast_2d(np.asarray(cmd, float)),
              np.tile(dist, (n, 1)).astype(float), obstacles, _world(n_sub), rec)
    return rec


def _open_loop(state, cmd, n_sub, dt=DT, params=P):
    D.advance_open_loop(D.vehicles(state, params), cmd, np.zeros((state.shape[0], 3)), n_sub, dt)


def test_hover_speed_balances_weight():
    w = hover_rotor_speed(V)
    assert w * 60 / (2 * math.pi) == pytest.approx(2673, abs=1)  # hover: sqrt(m g / (4 kf)), about 2673 rpm
    s = D.hover_state(1, np.zeros(3), w)
    _open_loop(s, np.full((1, 4), w), 2000)
    assert np.abs(s[0, 0:6]).max() < 1e-9  # 2 s of hover: no drift


def test_free_fall_with_rotors_stopped():
    s = D.hover_state(1, np.zeros(3), 0.0)
    _open_loop(s, np.zeros((1, 4)), 1000)
    assert s[0, 2] == pytest.approx(-0.5 * V.gravity_m_s2, rel=1e-9)
    assert s[0, 5] == pytest.approx(-V.gravity_m_s2, rel=1e-9)


def test_motor_lag_is_first_order_with_tau():
    s = D.hover_state(1, np.zeros(3), 0.0)
    _open_loop(s, np.full((1, 4), 500.0), 10)  # t = tau
    assert s[0, 13] == pytest.approx(500.0 * (1 - math.exp(-1)), rel=1e-12)


def test_constant_thrust_vector_is_realized_after_settling():
    cmd = np.array([0.8, -0.6, 12.0])
    s = D.hover_state(1, np.zeros(3), hover_rotor_speed(V))
    _advance(s, cmd, 3000)  # 3 s: the J-scaled PD loop (poles -4 +- 2j) has settled
    out = np.zeros((1, 3))
    D.realized_thrust(D.vehicles(s, P), out)
    assert np.abs(out[0] - cmd).max() < 1e-3  # stated tolerance: 1 mN


def test_mixer_inverts_the_rotor_wrench():
    w = np.empty(4)
    mix(10.0, 0.05, -0.03, 0.002, P, w)
    t, tx, ty, tz = rotor_wrench(w, P)
    assert np.allclose([t, tx, ty, tz], [10.0, 0.05, -0.03, 0.002], atol=1e-12)


def test_quaternion_norm_stays_one_during_aggressive_flight():
    s = D.hover_state(1, np.zeros(3), hover_rotor_speed(V))
    rng = np.random.default_rng(0)
    for _ in range(50):
        _advance(s, rng.uniform([-1, -1, 2], [1, 1, 20]), 100)
        assert abs(np.linalg.norm(s[0, 6:10]) - 1.0) < 1e-12


def test_torque_free_rotation_conserves_angular_momentum():
    s = D.hover_state(1, np.zeros(3), 0.0)
    s[0, 10:13] = [3.0, -2.0, 5.0]  # rad/s, tumbling, rotors stopped: no torque
    J = np.array(V.inertia_kg_m2)

    def h_ground(st):
        qw, qx, qy, qz = st[6:10]
        R = np.array([[1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
                      [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
                      [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])
        return R @ (J * st[10:13])

    h0 = h_ground(s[0])
    _open_loop(s, np.zeros((1, 4)), 5000)
    assert np.linalg.norm(h_ground(s[0]) - h0) / np.linalg.norm(h0) < 1e-8
    assert not np.allclose(s[0, 10:13], [3.0, -2.0, 5.0])  # it did tumble


def test_thin_obstacle_crossed_between_samples_is_detected():
    wall = Polytope.box([0.5, -5, -5], [0.52, 5, 5])  # 2 cm thick
    s = D.hover_state(1, np.zeros(3), hover_rotor_speed(V))
    s[0, 3] = 10.0  # 10 m/s along x: 1 m per control period
    rec = _advance(s, [0.0, 0.0, 9.81], 100, obstacle=wall)
    assert s[0, 0] > 0.52  # started before, ended beyond the wall: both samples outside
    assert not wall.contains(s[0, 0:3]) and not wall.contains(np.zeros(3))
    assert rec[0, D.REC_INSIDE_STEPS] >= 1
    assert 0 < rec[0, D.REC_MAX_PENETRATION] <= 0.01 + 1e-9


def test_nearest_point_matches_a_qp_solve_on_random_polytopes():
    import daqp

    rng = np.random.default_rng(3)
    for _ in range(40):
        # a random rotated box or a random polytope around the origin
        n = rng.normal(size=(int(rng.integers(4, 9)), 3))
        n = np.vstack([n, -n.sum(0, keepdims=True)])  # positively spanning: bounded
        poly = Polytope(n, rng.uniform(0.5, 2.0, size=len(n)))
        r = rng.normal(scale=4.0, size=3)
        x, _, flag, _ = daqp.solve(2 * np.eye(3), -2 * r, poly.normals, poly.offsets,
                                   np.full(len(n), -1e30), primal_tol=1e-12)
        assert flag == 1
        assert np.abs(poly.nearest_point(r) - x).max() < 1e-7


def test_attitude_command_points_z_body_along_the_thrust_with_zero_yaw():
    from wpmpc_gym.attitude import attitude_command

    q = np.empty(4)
    f = np.array([0.7, -0.4, 9.0])
    assert attitude_command(*f, q) == pytest.approx(np.linalg.norm(f))
    w, x, y, z = q
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    assert np.allclose(R[:, 2], f / np.linalg.norm(f))  # b3 along f_bar
    # yaw 0: b1 lies in the plane of x_G and b3 (b2 = b3 x x_G / |.| has no x_G component)
    assert abs(R[0, 1]) < 1e-12 and R[0, 0] > 0
    assert np.allclose(R.T @ R, np.eye(3))


def test_saturated_pd_restores_and_saturates():
    from wpmpc_gym.attitude import attitude_torque

    qd = np.array([1.0, 0, 0, 0])
    small = np.array([np.cos(0.05), np.sin(0.05), 0, 0])  # 0.1 rad roll
    t = attitude_torque(small, np.zeros(3), qd, P)
    assert t[0] == pytest.approx(-V.inertia_kg_m2[0] * V.attitude_kp_1_s2 * 0.1, rel=1e-3)  # J(-Kp e)
    big = np.array([np.cos(0.75), np.sin(0.75), 0, 0])  # 1.5 rad roll: beyond e_max = 0.8
    tb = attitude_torque(big, np.zeros(3), qd, P)
    assert tb[0] == pytest.approx(-V.inertia_kg_m2[0] * V.attitude_kp_1_s2 * V.attitude_error_limit_rad)
    td = attitude_torque(qd, np.array([0, 0, 2.0]), qd, P)
    assert td[2] == pytest.approx(-V.inertia_kg_m2[2] * V.attitude_kd_1_s * 2.0)  # J(-Kd w)


# ---------------------------------------------------------------- integrator and kernel checks
def _open_loop_case(dt, commands, hold_s=0.01):
    """Open-loop rotor commands, each held for hold_s, from hover at the origin."""
    s = D.hover_state(1, np.zeros(3), hover_rotor_speed(V))
    n = int(round(hold_s / dt))
    for c in commands:
        _open_loop(s, c[None, :], n, dt)
    return s[0]


def test_integrator_is_fourth_order_through_motor_transients():
    # rotor commands changing every 10 ms for 0.3 s: the motors never settle (tau = 10 ms)
    rng = np.random.default_rng(0)
    commands = hover_rotor_speed(V) * (1 + rng.uniform(-0.1, 0.1, (30, 4)))
    ref = _open_loop_case(DT / 32, commands)
    err = [np.linalg.norm(_open_loop_case(dt, commands)[:3] - ref[:3]) for dt in (DT, DT / 2, DT / 4)]
    orders = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    assert np.all(orders > 3.5), (err, orders)  # classical RK4: 4 (the 0.2 kernel: 1.0)
    assert err[0] < 1e-6


def test_rotor_commands_and_speeds_are_capped_at_w_max():
    w_max = V.max_rotor_speed_rpm * 2 * math.pi / 60
    s = D.hover_state(1, np.zeros(3), hover_rotor_speed(V))
    s[0, 13] = 2 * w_max  # a state beyond the motor's limit is brought back to it
    _open_loop(s, np.array([[3 * w_max, -50.0, w_max, 0.0]]), 200)
    assert s[0, 13] == pytest.approx(w_max, rel=1e-9) and s[0, 13] <= w_max
    assert 0.0 <= s[0, 14] < 1e-3 * w_max  # negative command -> 0 (rotors do not reverse)
    assert s[0, 15] <= w_max
    c = np.empty(4)
    mix(1e4, 0.0, 0.0, 0.0, P, c)  # far more thrust than the rotors give
    assert np.all(c == w_max)


def _reference_run(seconds, seed):
    from reference_dynamics import ReferenceVehicle

    ref = ReferenceVehicle(V)
    rng = np.random.default_rng(seed)
    s_fast = D.hover_state(1, np.zeros(3), hover_rotor_speed(V))
    s_ref = s_fast[0].copy()
    f_d = np.array([0.3, -0.2, 0.1])
    worst = 0.0
    for _ in range(int(round(seconds / 0.1))):  # a new thrust command every control period
        f_bar = rng.uniform([-1, -1, 2], [1, 1, 20])
        _advance(s_fast, f_bar, 100, dist=f_d)
        for _ in range(100):
            s_ref = ref.closed_loop_step(s_ref, f_bar, f_d, DT)
        worst = max(worst, np.abs(s_fast[0, :13] - s_ref[:13]).max(),
                    np.abs(s_fast[0, 13:] - s_ref[13:]).max() / 1e3)  # rotor speeds relative
    return worst, s_fast[0]


def test_fast_kernel_matches_the_plain_reference_implementation():
    worst, s = _reference_run(2.0, seed=1)
    assert np.linalg.norm(s[3:6]) > 1.0  # it did fly
    assert worst < 1e-9


@pytest.mark.slow
def test_fast_kernel_matches_the_reference_over_an_episode():
    worst, _ = _reference_run(40.0, seed=2)
    assert worst < 1e-9


@pytest.mark.parametrize("with_air", [False, True])
def test_batched_kernel_is_bitwise_independent_of_batch_size_position_and_threads(with_air):
    rng = np.random.default_rng(4)
    n = 3 * D.PARALLEL_MIN_VEHICLES + 5  # parallel path, a partial last block
    s0 = D.hover_state(n, rng.uniform(-1, 1, (n, 3)), hover_rotor_speed(V))
    cmd = rng.uniform([-1, -1, 2], [1, 1, 20], (n, 3))
    fd = rng.uniform(-0.5, 0.5, (n, 3))
    wall = Polytope.box([0.0, -5, -5], [0.3, 5, 5])
    obstacles = empty_obstacles(n, 1, 8)
    obstacles.normals[:, 0], obstacles.offsets[:, 0] = wall.padded(8)
    obstacles.n_faces[:, 0] = np.where(np.arange(n) % 2 == 0, wall.n_faces, 0)
    # the air path (wind and body drag per vehicle) as well as the drag-free one
    air = np.hstack([rng.normal(size=(n, 3)), rng.uniform(0, 0.5, (n, 3))]) if with_air else D.NO_AIR
    big, rec = s0.copy(), np.zeros((n, D.REC_DIM))
    D.advance(D.vehicles(big, P), cmd, fd, obstacles, _world(100), rec, air)
    serial, rec_s = s0.copy(), np.zeros((n, D.REC_DIM))
    D._advance_serial(D.vehicles(serial, P), cmd, fd, air, obstacles, _world(100), rec_s)
    assert np.array_equal(big, serial) and np.array_equal(rec, rec_s)
    for i in (0, 13, n - 1):  # each vehicle alone gives the same bits
        one, rec1 = s0[i:i + 1].copy(), np.zeros((1, D.REC_DIM))
        alone = ObstacleSet(*(a[i:i + 1] for a in obstacles))
        D.advance(D.vehicles(one, P), cmd[i:i + 1], fd[i:i + 1], alone, _world(100), rec1,
                  air[i:i + 1] if with_air else D.NO_AIR)
        assert np.array_equal(one[0], big[i]) and np.array_equal(rec1[0], rec[i])
