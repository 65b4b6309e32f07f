algorithm: PPO
library: stable-baselines3 2.9.2
seed: 2
config_file: configs/ppo/ppo.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 30000000
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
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
      hold: 1.0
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
  wall_clock_budget_min: 10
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
  config: paper
observation_layout: rl@3
wpmpc_gym_version: 0.5.0
commit: a8c361942bb34c97c7113c598ec6eb11805bd478
normalize: true
env_steps: 25810944
wall_time_s: 600.0
env_steps_per_s: 43018.1
time_split_s:
  rollout: 302.4
  update: 270.3
  validation: 24.6
best_validation_success: 0.984375
best_at_steps: 25810944
last_validation_success: 0.984375
last_validation_collided: 0.0078125
first_at_97_percent:
  env_steps: 19000064
  wall_min: 7.25
validation_seeds: *id003
train_seed_base: 30000000
machine:
  platform: Linux-6.18.44-fc-v2771-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
files:
  last_model.zip: sha256:14cdf433503455e5cc5d769d79bfa9dd5451ca0eec313420a71e474c8ba7e672
  last_vecnormalize.pkl: sha256:0e8c2d195b1b767a91ea10bcaa2c595244973cf0c01fefb48b306d28bc28de3f
  model.zip: sha256:14cdf433503455e5cc5d769d79bfa9dd5451ca0eec313420a71e474c8ba7e672
  vecnormalize.pkl: sha256:0e8c2d195b1b767a91ea10bcaa2c595244973cf0c01fefb48b306d28bc28de3f
