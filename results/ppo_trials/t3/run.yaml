algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: ../../tmp/xt/t3.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 30000000
  n_steps: 64
  batch_size: 2048
  n_epochs: 8
  learning_rate: lin_3.76e-4
  gamma: 0.995
  gae_lambda: 0.9
  clip_range: 0.1
  ent_coef: 0.0099
  target_kl: 0.05
  vf_coef: 0.5
  max_grad_norm: 0.5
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
      vf:
      - 128
      - 128
    log_std_init: -1.0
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
    hold_time_s: 5.0
    reward: &id002
      cross_track: 1.0
      hold: 2.0
    hold_radius_m: 0.5
wpmpc:
  algorithm: PPO
  curriculum:
  - until_steps: 3000000
    mission_options:
      p_paper_like: 0.5
      corner_fraction: 0.5
      leg_offset_m: 0.6
      speed_m_s:
      - 1.0
      - 5.0
      max_disturbance_n: 0.5
  wall_clock_budget_min: 7
  torch_threads: 2
  validation_seeds: &id003
    start: 200000
    count: 256
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
env:
  random_mission: true
  mission_options: *id001
  initial_position_noise_m: 0.2
  observation: rl
  normalize_actions: true
  dtype: float32
  terminate_on_collision: true
  hold_time_s: 5.0
  reward: *id002
  hold_radius_m: 0.5
  config: paper
observation_layout: rl@2
wpmpc_gym_version: 0.4.1
commit: bdfcad35bbbaa541feff6dafc601b88b074758e9
normalize: true
env_steps: 10649856
wall_time_s: 420.1
env_steps_per_s: 25352.9
time_split_s:
  rollout: 136.3
  update: 271.6
  validation: 11.0
best_validation_success: 0.953125
best_at_steps: 10000128
last_validation_success: 0.94140625
last_validation_collided: 0.01953125
first_at_97_percent: null
validation_seeds: *id003
train_seed_base: 10000000
machine:
  platform: Linux-6.18.44-fc-v2771-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
files:
  model.zip: sha256:54c9e9cbaae2bd6e9f4d7f46eb2385c5c0c3783bac6da27dc3ca954ba104155f
  vecnormalize.pkl: sha256:c216339d548e1c5558ed8bd8e0d3aa1d7d9608e23b16596f85376f8bd8f725d1
