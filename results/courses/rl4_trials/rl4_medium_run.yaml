algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: ../../tmp/diag_rl4_medium.yaml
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
  wall_clock_budget_min: 5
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
commit: b95324648cbe72f0150d1daece3f267d05352056
normalize: true
env_steps: 4555008
wall_time_s: 300.1
env_steps_per_s: 15178.2
time_split_s:
  rollout: 204.6
  update: 66.1
  validation: 26.7
best_validation_success: 0.0
best_at_steps: 4555008
last_validation_success: 0.0
last_validation_collided: 0.01953125
first_at_97_percent: null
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
    1: 14
    2: 264
files:
  last_model.zip: sha256:caf2161eda4043f73f3facc681cf521ccf5b2fa8460d7f3ba13a60f8f535b2ad
  last_vecnormalize.pkl: sha256:014c555775585a3ad8a01ca835bcf1bbc9f5454915b8b9ae34298c9a50c6c750
  model.zip: sha256:caf2161eda4043f73f3facc681cf521ccf5b2fa8460d7f3ba13a60f8f535b2ad
  vecnormalize.pkl: sha256:014c555775585a3ad8a01ca835bcf1bbc9f5454915b8b9ae34298c9a50c6c750
