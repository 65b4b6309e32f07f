algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_courses_curriculum.yaml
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
    course_difficulty: hard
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
  curriculum:
  - until_steps: 2000000
    course_difficulty: easy
  - until_steps: 10000000
    course_difficulty: medium
  wall_clock_budget_min: 30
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
  course_difficulty: hard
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
commit: d3325145997e82d206bd2031a22debafeb72ecee
normalize: true
env_steps: 20000000
wall_time_s: 1802.5
env_steps_per_s: 11095.5
time_split_s:
  rollout: 1296.8
  update: 277.6
  validation: 213.6
best_validation_success: 0.81640625
best_at_steps: 18000128
last_validation_success: 0.75390625
last_validation_collided: 0.12109375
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
    1: 48
    2: 1172
files:
  last_model.zip: sha256:0ba71ff2eb5af298afa660c3661023909f980881f6aa93b9b0e49cde7da415d6
  last_vecnormalize.pkl: sha256:53dfdd59310641f4cedc837711430cdef2ba313350907c0827c1ff71a1bf5da8
  model.zip: sha256:6a5c2a5b3c27fcb3854e8a8a45f9629a50ce3891555eb67ab4e724b4a4d01d7c
  vecnormalize.pkl: sha256:09fa17c1e071c0e28b3c29e851f7e94cf68cb193999ceda464ccab8eb171ad72
