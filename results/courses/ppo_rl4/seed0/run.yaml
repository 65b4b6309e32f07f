algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_courses_rl4.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 24000000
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
  wall_clock_budget_min: 55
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
commit: dee1dbd7eed9382fb4974dad7462d4a9dc9b670a
normalize: true
env_steps: 24002560
wall_time_s: 2602.9
env_steps_per_s: 9221.6
time_split_s:
  rollout: 1888.6
  update: 413.1
  validation: 279.6
best_validation_success: 0.95703125
best_at_steps: 24002560
last_validation_success: 0.95703125
last_validation_collided: 0.01953125
first_at_97_percent: null
training_episodes: 82884
training_episodes_collided: 5211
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
    1: 601
    2: 864
files:
  last_model.zip: sha256:4b2d4ee30d174d7af5c92e33f63d16970a0746bc5119a0ccc2adee6affd036b0
  last_vecnormalize.pkl: sha256:2b19f0b1ee391cc448f3778d14e5f19bd4fd51095608e2e874d577e06848fd47
  model.zip: sha256:4b2d4ee30d174d7af5c92e33f63d16970a0746bc5119a0ccc2adee6affd036b0
  vecnormalize.pkl: sha256:2b19f0b1ee391cc448f3778d14e5f19bd4fd51095608e2e874d577e06848fd47
