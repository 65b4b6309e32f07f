algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_finetune_filtered.yaml
hyperparameters:
  policy: MlpPolicy
  n_envs: 256
  n_timesteps: 2000000
  n_steps: 64
  batch_size: 2048
  n_epochs: 4
  learning_rate: lin_1e-4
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
  curriculum: []
  wall_clock_budget_min: 45
  torch_threads: 2
  adapt_torch_threads: true
  validation_seeds:
    start: 200000
    count: 256
  eval_freq_steps: 500000
  checkpoint_freq_steps: 5000000
  tensorboard: false
  max_action_std: null
  privileged_critic: false
  pipelined: false
  replay_failures: null
  safety_filter: {}
  filter_penalty: 0.5
  validate_filtered: true
  init_from: results/ppo/seed3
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
commit: 1b78e3441285819caa902e5c838a1697ba792553
normalize: true
env_steps: 2015232
wall_time_s: 1143.5
env_steps_per_s: 1762.3
time_split_s:
  rollout: 903.1
  update: 55.9
  validation: 171.6
best_validation_success: 0.99609375
best_at_steps: 2015232
last_validation_success: 0.99609375
last_validation_collided: 0.0
first_at_97_percent:
  env_steps: 256
  wall_min: 0.69
training_episodes: 11059
training_episodes_collided: 15
validation_seeds:
  start: 200000
  count: 256
train_seed_base: 10000000
machine:
  platform: Linux-7.3.0-fc-v793-x86_64-with-glibc2.36
  processor: x86_64
  cpus: 2
  python: 3.11.7
  torch: 2.13.0+cpu
  torch_threads: 2
  updates_by_torch_threads:
    1: 25
    2: 98
started_from:
  run: results/ppo/seed3
  env_steps: 25469184
  commit: a8c361942bb34c97c7113c598ec6eb11805bd478
safety_filter:
  steps: 2015232
  interventions: 304005
files:
  last_model.zip: sha256:ed5a8e4f011073dd200e207a26013d281a8584cae209565640fe45c4a9cded06
  last_vecnormalize.pkl: sha256:868186c3d25dc43632c75d8c764055670bebc45a1ddda454579f86513b7a8017
  model.zip: sha256:ed5a8e4f011073dd200e207a26013d281a8584cae209565640fe45c4a9cded06
  vecnormalize.pkl: sha256:868186c3d25dc43632c75d8c764055670bebc45a1ddda454579f86513b7a8017
