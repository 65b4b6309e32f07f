algorithm: SAC
library: stable-baselines3 2.9.2
seed: 1
config_file: configs/sac/sac.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 32
  n_timesteps: 10000000
  learning_rate: 0.0003
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  tau: 0.005
  gamma: 0.995
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
    clip_reward: 1000.0
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      qf:
      - 128
      - 128
    use_sde: false
  env_kwargs:
    config: paper
    random_mission: true
    mission_options: &id001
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
    hold_time_s: 3.0
wpmpc:
  algorithm: SAC
  wall_clock_budget_min: 15
  torch_threads: 2
  validation_seeds: &id002
    start: 200000
    count: 256
  eval_freq_steps: 200000
  checkpoint_freq_steps: 2000000
  tensorboard: false
env:
  random_mission: true
  mission_options: *id001
  initial_position_noise_m: 0.2
  observation: rl
  normalize_actions: true
  dtype: float32
  terminate_on_collision: true
  hold_time_s: 3.0
  config: paper
observation_layout: rl@2
wpmpc_gym_version: 0.4.1
commit: 54f4c5585e0e1ee5a5abb9aafc502ff82d2c2d49
normalize: true
env_steps: 1843488
wall_time_s: 900.0
env_steps_per_s: 2048.3
time_split_s:
  rollout: 68.8
  update: 819.2
  validation: 11.9
best_validation_success: 0.04296875
best_at_steps: 800000
last_validation_success: 0.01171875
last_validation_collided: 0.015625
first_at_97_percent: null
validation_seeds: *id002
train_seed_base: 20000000
machine:
  platform: Linux-6.18.44-fc-v2771-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
