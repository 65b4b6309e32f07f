# 60 missions of the validation range (seeds 200000-200059; the random family, as the held-out
# set's), on which the training trials of this folder were compared; never an evaluation range.
base_config: ../../configs/paper.yaml
agent: mpc
seeds: {start: 200000, count: 60}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
