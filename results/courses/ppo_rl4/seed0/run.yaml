algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_courses_rl4.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 40000000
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
    norm_obs: false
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
    course_difficulty: hard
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
  curriculum:
  - until_steps: 8000000
    course_difficulty: medium
  wall_clock_budget_min: 100
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds:
    start: 910000
    count: 256
  eval_freq_steps: 1000000
  checkpoint_freq_steps: 5000000
  tensorboard: false
  max_action_std: 1.5
  privileged_critic: false
  pipelined: false
  replay_failures: null
  safety_filter: null
env:
  course_difficulty: hard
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
commit: 71311ae284f995de1481cec9a739d277308e1ad6
normalize: true
env_steps: 40009728
wall_time_s: 4894.0
env_steps_per_s: 8175.3
time_split_s:
  rollout: 3771.4
  update: 641.7
  validation: 448.6
best_validation_success: 0.984375
best_at_steps: 38000128
last_validation_success: 0.96875
last_validation_collided: 0.02734375
first_at_97_percent:
  env_steps: 33000192
  wall_min: 65.48
training_episodes: 157479
training_episodes_collided: 6745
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
    1: 804
    2: 1638
files:
  last_model.zip: sha256:33a4eb0e0a8f7fc1701ca312f7139ae9a45da06ac477232fa11ea8976c44a230
  last_vecnormalize.pkl: sha256:8381620b80d652dbf2619e50d273faa30d682c89d1ea8a77aab7b93fb9c94c64
  model.zip: sha256:c999b795112121374dfe6105e02442c14f8cf4c9a2889ddadde51389c7d045a6
  vecnormalize.pkl: sha256:d5a54161ce6ddf663742b02709505b5bb1e60922d5b41a769eb02f22772227ae
