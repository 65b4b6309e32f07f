# 256 missions of the validation range (seeds 200000-200255; the random family, as the held-out
# set's, not the training world the trainer validates on); never an evaluation range.
base_config: ../../configs/paper.yaml
agent: mpc
seeds: {start: 200000, count: 256}
axes:
  mission:
    - {label: random, env: {random_mission: true, initial_position_noise_m: 0.2}}
