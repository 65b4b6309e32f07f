# Random missions for learning and held-out evaluation (wpmpc_gym.mission.sample_mission).
env:
  random_mission: true
  initial_position_noise_m: 0.2
