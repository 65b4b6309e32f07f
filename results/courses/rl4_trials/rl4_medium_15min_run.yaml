algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: runs/rl4_15min.yaml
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
    course_difficulty: medium
    max_obstacles: 16
    observed_obstacles: 4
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
  curriculum: []
  wall_clock_budget_min: 15
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds:
    start: 910000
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
  course_difficulty: medium
  max_obstacles: 16
  observed_obstacles: 4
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
observation_layout: rl@4
wpmpc_gym_version: 0.5.0
commit: c2e85ea95962d05abbb16d5e8a2456bda91d809d
normalize: true
env_steps: 14139904
wall_time_s: 900.0
env_steps_per_s: 15711.0
time_split_s:
  rollout: 596.5
  update: 212.7
  validation: 85.8
best_validation_success: 0.01171875
best_at_steps: 14139904
last_validation_success: 0.01171875
last_validation_collided: 0.01171875
first_at_97_percent: null
training_episodes: 37858
training_episodes_collided: 796
validation_seeds:
  start: 910000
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
    1: 214
    2: 649
files:
  last_model.zip: sha256:677a9f8d3aa7166b83eec0c17a8e58cabbd5b38fda8a355385f4448b79c8c9cc
  last_vecnormalize.pkl: sha256:82f37b0fd447a16a705ded791e3d6c7b9a724ba287b455fb33ec11653fca452b
  model.zip: sha256:677a9f8d3aa7166b83eec0c17a8e58cabbd5b38fda8a355385f4448b79c8c9cc
  vecnormalize.pkl: sha256:82f37b0fd447a16a705ded791e3d6c7b9a724ba287b455fb33ec11653fca452b
