algorithm: PPO (stable-baselines3)
seed: 9
config_file: configs/ppo/ppo.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 64
  n_timesteps: 30000000
  n_steps: 128
  batch_size: 4096
  n_epochs: 5
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: true
  normalize_kwargs:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  policy_kwargs:
    net_arch:
      pi:
      - 128
      - 128
      vf:
      - 128
      - 128
    log_std_init: -1.0
wpmpc:
  base_config: ../paper.yaml
  env:
    random_mission: true
    initial_position_noise_m: 0.2
    observation: rl
    normalize_actions: true
    dtype: float32
    terminate_on_collision: true
  curriculum:
  - until: 0.3
    mission_options:
      corner_fraction: 0.5
      leg_offset_m: 0.6
  - until: 1.0
    mission_options: {}
  wall_clock_budget_min: 45
  torch_threads: 2
  validation_seeds: &id001
    start: 200000
    count: 64
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
env:
  random_mission: true
  initial_position_noise_m: 0.2
  observation: rl
  normalize_actions: true
  dtype: float32
  terminate_on_collision: true
normalize: true
env_steps: 2355264
wall_time_s: 180.0
env_steps_per_s: 13084.7
best_validation_success: 0.953125
best_at_steps: 2355264
validation_seeds: *id001
train_seed_base: 100000000
machine:
  platform: Linux-6.18.44-fc-v1607-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
