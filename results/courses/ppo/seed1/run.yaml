algorithm: PPO
library: stable-baselines3 2.9.2
seed: 1
config_file: configs/ppo/ppo_courses.yaml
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
env:
  course_difficulty: medium
  max_obstacles: 16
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
commit: 6392e85fb4a6a5e797acb70109a2b20ce435b6f9
normalize: true
env_steps: 14534400
wall_time_s: 900.0
env_steps_per_s: 16149.3
time_split_s:
  rollout: 647.3
  update: 171.4
  validation: 75.7
best_validation_success: 0.953125
best_at_steps: 13000192
last_validation_success: 0.9453125
last_validation_collided: 0.046875
first_at_97_percent: null
validation_seeds:
  start: 910000
  count: 256
train_seed_base: 20000000
machine:
  platform: Linux-6.18.44-fc-v2836-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
  updates_by_torch_threads:
    2: 887
files:
  last_model.zip: sha256:becfd0af914078aed95bc448c819020a3296c73b482ea5a3c6e40522baf271a5
  last_vecnormalize.pkl: sha256:34e4580ff596ada71ea28993999af104a5a6d652b2ab5d8399c2c2bee7d545f3
  model.zip: sha256:7882c6ca3cf06cab0a08040ac2a6d6ef9ccf8ceb6805e6ed7753d5e0da4f8cb7
  vecnormalize.pkl: sha256:e738bea4d971e009f114ed31129a3dc08a1dd60882c4744004f3f2d03a417b83
