# results/sac_tuning/best.yaml with n_steps: 5 (n-step returns), one torch thread (two trials side by side)
WaypointQuad-v0:
  policy: MlpPolicy
  n_envs: 8
  n_timesteps: 3000000
  learning_rate: 0.0003
  buffer_size: 1000000
  learning_starts: 30000
  batch_size: 256
  tau: 0.005
  gamma: 0.98
  train_freq: 1
  gradient_steps: 8
  ent_coef: auto
  normalize:
    norm_obs: true
    norm_reward: false
    clip_obs: 10.0
  policy_kwargs:
    net_arch:
    - 128
    - 128
  env_kwargs:
    config: paper
    random_mission: true
    mission_options:
      p_paper_like: 0.5
      speed_m_s:
      - 1.0
      - 6.0
      max_disturbance_n: 0.7
    initial_position_noise_m: 0.2
    observation: rl
    normalize_actions: true
    dtype: float32
    terminate_on_collision: true
    hold_time_s: 5.0
    reward:
      cross_track: 1.0
      hold: 1.0
      termination_discount: 0.98
      scale: 0.1
  n_steps: 5
wpmpc:
  algorithm: SAC
  curriculum:
  - until_steps: 200000
    mission_options:
      p_paper_like: 0.5
      corner_fraction: 0.5
      leg_offset_m: 0.6
      speed_m_s:
      - 1.0
      - 5.0
      max_disturbance_n: 0.5
  wall_clock_budget_min: 60
  torch_threads: 1
  adapt_torch_threads: false
  validation_seeds:
    start: 200000
    count: 256
  eval_freq_steps: 50000
  checkpoint_freq_steps: 200000
  tensorboard: false
