algorithm: PPO
library: stable-baselines3 2.9.2
seed: 0
config_file: configs/ppo/ppo_finetune_filtered_w5.yaml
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
  max_action_std: 0.3
  privileged_critic: false
  pipelined: false
  replay_failures: null
  safety_filter: {}
  filter_penalty: 5.0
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
commit: be66982074e1505c981e6e3b2db9a945caba8559
normalize: true
env_steps: 2015232
wall_time_s: 1005.1
env_steps_per_s: 2005.1
time_split_s:
  rollout: 803.9
  update: 39.8
  validation: 150.2
best_validation_success: 1.0
best_at_steps: 2000128
last_validation_success: 0.99609375
last_validation_collided: 0.0
first_at_97_percent:
  env_steps: 256
  wall_min: 0.54
training_episodes: 11263
training_episodes_collided: 28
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
    2: 123
started_from:
  run: results/ppo/seed3
  env_steps: 25469184
  commit: a8c361942bb34c97c7113c598ec6eb11805bd478
safety_filter:
  steps: 2015232
  interventions: 282533
files:
  last_model.zip: sha256:1945689a4c4482c55685a036ae22622d6827b691c784653c9d93b961458d3b0c
  last_vecnormalize.pkl: sha256:7cea6d5cdae261bc816b1ff48a02dc993fca0f6a0aa47283ad32b291a5a728f7
  model.zip: sha256:5334040c82d266cca53ea043a202b49483898871d2b3747d19d374541422dcb4
  vecnormalize.pkl: sha256:e31899b0fb5da98c96174c3bd50996773d07075f98e27371a28e124c9b9f5fdf
