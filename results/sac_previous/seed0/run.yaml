algorithm: SAC
library: stable-baselines3 2.9.2
seed: 0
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
    hold_time_s: 5.0
    reward: &id002
      cross_track: 1.0
      hold: 1.0
wpmpc:
  algorithm: SAC
  wall_clock_budget_min: 10
  torch_threads: 2
  validation_seeds: &id003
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
  hold_time_s: 5.0
  reward: *id002
  config: paper
observation_layout: rl@3
wpmpc_gym_version: 0.5.0
commit: a8c361942bb34c97c7113c598ec6eb11805bd478
normalize: true
env_steps: 1162656
wall_time_s: 600.0
env_steps_per_s: 1937.8
time_split_s:
  rollout: 41.1
  update: 551.5
  validation: 6.9
best_validation_success: 0.01171875
best_at_steps: 1162656
last_validation_success: 0.01171875
last_validation_collided: 0.0078125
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
  last_model.zip: sha256:b9fb319f5b364fb33e7d5ec711c0a80355b1b00872ae7aaad3bfc02fb446743a
  last_vecnormalize.pkl: sha256:c7358859fc4abd45a2852d00d5f17445c4ad892cd31dbcec1d9fc51cb467208a
  model.zip: sha256:b9fb319f5b364fb33e7d5ec711c0a80355b1b00872ae7aaad3bfc02fb446743a
  vecnormalize.pkl: sha256:c7358859fc4abd45a2852d00d5f17445c4ad892cd31dbcec1d9fc51cb467208a
