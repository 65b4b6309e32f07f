# A fresh range of 300 random missions (seeds 800000-800299), fixed before the learned agents of
# wpmpc-gym 0.4 were trained, never used for training, selection or tuning: the random family of
# the held-out sets.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 800000, count: 300}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
  avoidance:
    - {label: "beta=1.0", mpc: {perception_radius_m: 1.0}}
