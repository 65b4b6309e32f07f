# 1,000 seeded random missions outside every held-out, validation and training range
# (seeds 500000-500999): the distributed-evaluation benchmark and the MPC reliability sweep.
base_config: ../paper.yaml
agent: mpc
seeds: {start: 500000, count: 1000}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
