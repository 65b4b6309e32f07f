# The 256 validation missions of training (seeds 200000-200255) drawn from the training world as
# the trainer draws them (configs/ppo/ppo.yaml env_kwargs after the curriculum); never an evaluation range.
base_config: ../../configs/paper.yaml
agent: mpc
seeds: {start: 200000, count: 256}
axes:
  mission:
    - {label: train, env: {random_mission: true, initial_position_noise_m: 0.2, mission_options: {p_paper_like: 0.5, speed_m_s: [1.0, 6.0], max_disturbance_n: 0.7}}}
