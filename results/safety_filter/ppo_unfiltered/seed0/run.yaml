algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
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
  adapt_torch_threads: true
  validation_seeds:
    start: 200000
    count: 256
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
  max_action_std: null
  privileged_critic: false
  pipelined: false
  replay_failures: null
  safety_filter: null
env:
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
  config: paper
observation_layout: rl@3
wpmpc_gym_version: 0.5.0
commit: 7a469be7f60aa2bd2635f63cbfc1dae4296525f8
normalize: true
env_steps: 3014656
wall_time_s: 85.3
env_steps_per_s: 35335.5
time_split_s:
  rollout: 42.3
  update: 36.7
  validation: 5.4
best_validation_success: 0.30078125
best_at_steps: 3014656
last_validation_success: 0.30078125
last_validation_collided: 0.015625
first_at_97_percent: null
training_episodes: 9169
training_episodes_collided: 191
validation_seeds:
  start: 200000
  count: 256
train_seed_base: 10000000
machine:
  platform: Linux-6.18.44-fc-v2836-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
  updates_by_torch_threads:
    2: 184
files:
  last_model.zip: sha256:9a80592a08c50edec99264407dc466086f412f5bccc692497aa58dfc99770a9c
  last_vecnormalize.pkl: sha256:604b187e113e0c00b534984c2af88f217b815173088a59f88c9196f9677281ee
  model.zip: sha256:9a80592a08c50edec99264407dc466086f412f5bccc692497aa58dfc99770a9c
  vecnormalize.pkl: sha256:604b187e113e0c00b534984c2af88f217b815173088a59f88c9196f9677281ee
