# The real world's features together (wpmpc_gym.realism), on the paper's vehicle and task:
#   gym.make("WaypointQuad-v0", config="configs/realism.yaml")
# Every value here is a choice for this example, not the paper's (the paper's world is exact).
vehicle:
  # linear body drag diag(D), N s/m in B; the wind acts through it. Chosen against the paper's
  # thrust box, not measured: its +-1 N horizontal authority caps the airspeed at 1 N / D, 10 m/s
  # here, above the fastest reference speed (6 m/s); 0.3, the order of rotor drag reported for
  # real 1 kg quadrotors with far larger tilt authority, would cap it at 3.3 m/s
  drag_coefficients_n_s_m: [0.1, 0.1, 0.05]
env:
  vehicle_randomization:          # factors on the vehicle, drawn per episode
    mass_kg: [0.75, 1.25]
    inertia_kg_m2: [0.8, 1.2]
    motor_time_constant_s: [1.0, 4.0]
  wind:
    mean_speed_m_s: [0.0, 2.0]    # in a random horizontal direction per episode
    turbulence: moderate          # Dryden, MIL-F-8785C low altitude: none, light, moderate, severe
    altitude_m: 5.0
  sensor_noise: nominal           # realism.NOMINAL_NOISE, bias half of it
  action_delay_steps: 1
  observation_delay_steps: 0
