# Held-out random missions (wpmpc_gym.mission.sample_mission) for comparing agents, e.g. the MPC
# against PPO. The seeds 100000-100099 are reserved for evaluation: train on other seeds.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 100000, count: 100}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
  avoidance:
    - {label: "beta=1.0", mpc: {perception_radius_m: 1.0}}
