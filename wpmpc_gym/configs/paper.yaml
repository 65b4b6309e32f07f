# The paper's setting (Section 4, Table 1): vehicle, trajectory 1 with its cube, MPC parameters.
# These are also the code's defaults (tests/test_config.py checks they agree), except dtype:
# the env's default spaces are float32 (SB3's convention), the paper evaluation keeps float64.
vehicle:
  mass_kg: 1.0
  inertia_kg_m2: [0.02, 0.02, 0.03]
  arm_length_m: 0.2
  motor_time_constant_s: 0.01
  max_rotor_speed_rpm: 10000.0
  thrust_coefficient_n_s2: 3.13e-5
  torque_coefficient_n_m_s2: 7.5e-7
  attitude_kp_1_s2: 20.0      # saturated PD law tau = J(-Kp sat(e) - Kd w)
  attitude_kd_1_s: 8.0
  attitude_error_limit_rad: 0.8
  gravity_m_s2: 9.81
env:
  waypoints_m: [[0, 0, 0], [8, 1, 5], [8, 5, 5], [25, 5, 5]]   # trajectory 1
  reference_speed_m_s: 3.0
  detection_radius_m: 0.5     # lambda: not given by the paper
  obstacle: {box_min_m: [9.7, 1.8, 4.25], box_max_m: [11.2, 3.3, 5.75]}   # see configs/README.md
  disturbance_force_n: [0.0, 0.0, 0.0]
  position_min_m: [-5, -5, -5]
  position_max_m: [50, 50, 50]
  thrust_min_n: [-1, -1, 2]
  thrust_max_n: [1, 1, 20]
  physics_rate_hz: 1000.0
  control_period_s: 0.1
  time_limit_s: 40.0
  dtype: float64              # the evaluation keeps float64 observations (results byte-identical)
mpc:
  horizon: 20
  control_weight: 20.0
  perception_radius_m: 1.0
  obstacle_avoidance: true
  face_rule: max_margin
  no_face_rule: vehicle_face
  solver: osqp
