"""The core's named records: per-vehicle parameters and obstacle sets are local changes.

A batch flies a different vehicle in every slot and each slot equals, bit for bit, a single
env built with that vehicle; a second obstacle per vehicle is caught by the kernel's collision
record exactly as a plain reference over both obstacles says.
"""

import dataclasses

import numpy as np

from wpmpc_gym import dynamics as D
from wpmpc_gym.config import EnvConfig
from wpmpc_gym.core import QuadBatch
from wpmpc_gym.mission import Mission
from wpmpc_gym.obstacle import Polytope
from wpmpc_gym.records import REC_DIM, REC_INSIDE_STEPS, REC_MIN_SIGNED_DIST, World, empty_obstacles
from wpmpc_gym.vehicle import P_JZ, P_MASS, P_TAU, hover_rotor_speed, param_vector


def _mission(cfg: EnvConfig) -> Mission:
    return Mission.from_config(cfg)


def test_each_vehicle_of_a_batch_flies_its_own_parameters_bit_for_bit():
    base = EnvConfig()
    masses = (0.8, 1.0, 1.17, 1.3)
    taus = (0.01, 0.02, 0.01, 0.035)
    n = len(masses)
    batch = QuadBatch(base, n)
    singles = []
    for i, (m, tau) in enumerate(zip(masses, taus)):
        vehicle = dataclasses.replace(base.vehicle, mass_kg=m, motor_time_constant_s=tau)
        cfg = dataclasses.replace(base, vehicle=vehicle)
        row = param_vector(vehicle)
        batch.reset_vehicle(i, _mission(base), np.zeros(3), params=row)
        one = QuadBatch(cfg, 1)
        one.reset_vehicle(0, _mission(cfg), np.zeros(3))
        singles.append(one)
    assert len(set(batch.vehicles.params[:, P_MASS])) == n
    assert np.array_equal(batch.f_hover[:, 2], np.array(masses) * base.vehicle.gravity_m_s2)
    rng = np.random.default_rng(7)
    for _ in range(60):
        f = rng.uniform([-1, -1, 6], [1, 1, 16], (n, 3))
        r, term, trunc, info = batch.step(f)
        for i, one in enumerate(singles):
            r1, t1, tr1, info1 = one.step(f[i:i + 1])
            assert np.array_equal(batch.state[i], one.state[0])
            assert r[i] == r1[0] and term[i] == t1[0] and trunc[i] == tr1[0]
            assert np.array_equal(batch.obs[i], one.obs[0])
            assert np.array_equal(info["thrust_realized_n"][i], info1["thrust_realized_n"][0])
    # the vehicles really differ: the heavier ones have sunk further under the same commands
    z = batch.state[:, 2]
    assert len(set(np.round(z, 9))) == n


def test_a_reset_without_params_flies_the_configs_vehicle_again():
    cfg = EnvConfig()
    batch = QuadBatch(cfg, 2)
    row = param_vector(cfg.vehicle)
    row[P_JZ] *= 2
    batch.reset_vehicle(0, _mission(cfg), np.zeros(3), params=row)
    batch.reset_vehicle(0, _mission(cfg), np.zeros(3))
    assert np.array_equal(batch.vehicles.params[0], param_vector(cfg.vehicle))
    assert np.array_equal(batch.vehicles.params[0], batch.vehicles.params[1])


def test_a_second_obstacle_per_vehicle_is_caught_like_a_plain_reference_says():
    rng = np.random.default_rng(3)
    n = 40  # above PARALLEL_MIN_VEHICLES: the threaded path
    a = Polytope.box([1.0, -0.5, -0.5], [1.4, 0.5, 0.5])
    b = Polytope.box([-1.4, -0.5, -0.5], [-1.0, 0.5, 0.5])
    obstacles = empty_obstacles(n, 2, 8)
    for k, shape in enumerate((a, b)):
        obstacles.normals[:, k], obstacles.offsets[:, k] = shape.padded(8)
        obstacles.n_faces[:, k] = shape.n_faces
    obstacles.n_faces[::3, 1] = 0  # every third vehicle has only the first
    state = D.hover_state(n, np.zeros(3), hover_rotor_speed(EnvConfig().vehicle))
    state[:, 3] = rng.uniform(-3, 3, n)  # drifting along x through one box or the other
    params = param_vector(EnvConfig().vehicle)
    params[P_TAU] = 0.01
    start = state.copy()
    rec = np.zeros((n, REC_DIM))
    D.advance(D.vehicles(state, params), np.tile([0.0, 0.0, 9.81], (n, 1)), np.zeros((n, 3)),
              obstacles, World(1e-3, 500, np.full(3, -1e3), np.full(3, 1e3)), rec)
    # reference: the straight-ish drift sampled densely, signed distance min over real obstacles
    for v in range(n):
        xs = np.linspace(start[v, 0], state[v, 0], 400)
        shapes = [a] if obstacles.n_faces[v, 1] == 0 else [a, b]
        sd = np.min([shape.signed_distance(np.c_[xs, np.zeros((400, 2))]) for shape in shapes], axis=0)
        entered = bool(np.any(sd < -1e-3))
        clear = bool(np.all(sd > 1e-3))
        if entered:
            assert rec[v, REC_INSIDE_STEPS] > 0, v
        if clear:
            assert rec[v, REC_INSIDE_STEPS] == 0, v
        np.testing.assert_allclose(rec[v, REC_MIN_SIGNED_DIST], sd.min(), atol=0.02)
    hit_b = (state[:, 0] < -1.1) & (obstacles.n_faces[:, 1] > 0)
    missed_b = (state[:, 0] < -1.1) & (obstacles.n_faces[:, 1] == 0)
    assert hit_b.any() and missed_b.any()  # the seed exercises both cases
    assert np.all(rec[hit_b, REC_INSIDE_STEPS] > 0) and np.all(rec[missed_b, REC_INSIDE_STEPS] == 0)
